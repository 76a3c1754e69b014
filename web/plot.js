// uPlot charts: a scrolling live chart (last N seconds) and a static one (dry-run preview).

import uPlot from './vendor/uplot/uPlot.esm.js';

export const COLORS = ['#0072b2', '#d55e00', '#009e73', '#cc79a7', '#6a3d9a', '#8a6d00'];
export const LIMIT_COLOR = '#c00000';

/** The smallest of 1, 2, 2.5, 5 × 10^k at least `v` (so the axis has ticks at its ends). */
function niceCeil(v) {
  const p = 10 ** Math.floor(Math.log10(v));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= v - 1e-12) return m * p;
  return 10 * p;
}

function yRange(minSpan) {
  return (u, min, max) => {
    if (min == null || max == null || !Number.isFinite(min) || !Number.isFinite(max)) return [-minSpan / 2, minSpan / 2];
    const half = niceCeil(Math.max(((max - min) / 2) * 1.4, minSpan / 2)); // ≥ the data even with the centre rounded
    const mid = Math.round((min + max) / 2 / (half / 2)) * (half / 2);
    return [mid - half, mid + half];
  };
}

/**
 * @param {{label: string, unit: string, series: {label, color, dash?, width?}[], height?: number,
 *          minSpan?: number, zeroBased?: boolean}} spec
 */
function options(spec, width, xRange) {
  const axisFont = '13px system-ui, sans-serif';
  return {
    width,
    height: spec.height || 120,
    pxAlign: false,
    cursor: { show: false },
    legend: { show: false },
    scales: {
      x: { time: false, range: xRange },
      y: spec.zeroBased
        ? { range: (u, min, max) => [0, Math.max(spec.minSpan || 1, (max || 0) * 1.15)] }
        : { range: yRange(spec.minSpan || 1) },
    },
    axes: [
      { stroke: '#111', font: axisFont, size: 26, space: 50, grid: { stroke: '#e3e3e3' }, ticks: { stroke: '#999' } },
      { stroke: '#111', font: axisFont, size: 54, space: 16, label: spec.unit, labelSize: 16, labelFont: 'bold 13px system-ui, sans-serif', grid: { stroke: '#e3e3e3' }, ticks: { stroke: '#999' } },
    ],
    series: [
      {},
      ...spec.series.map((s) => ({
        label: s.label, stroke: s.color, width: s.width || 2, dash: s.dash, spanGaps: false, points: { show: false },
      })),
    ],
  };
}

function titled(container, spec) {
  const box = document.createElement('div');
  box.className = 'chart';
  const t = document.createElement('div');
  t.className = 'chart-title';
  t.textContent = spec.label;
  const plot = document.createElement('div');
  box.append(t, plot);
  container.append(box);
  return { box, plot };
}

/** A chart of the last `windowS` seconds; `push(t, values)`, then `redraw()` once per frame. */
export class LiveChart {
  constructor(container, spec, windowS = 10) {
    this.spec = spec;
    this.windowS = windowS;
    this.n = spec.series.length;
    this.data = Array.from({ length: this.n + 1 }, () => []);
    const { box, plot } = titled(container, spec);
    this.box = box;
    const width = Math.max(200, container.clientWidth || 480);
    this.u = new uPlot(options(spec, width, () => {
      const t = this.data[0];
      const tmax = t.length ? t[t.length - 1] : this.windowS;
      return [tmax - this.windowS, tmax];
    }), this.data, plot);
    this.dirty = false;
  }

  push(t, values) {
    const prev = this.data[0];
    if (prev.length && t <= prev[prev.length - 1]) {
      if (t < prev[prev.length - 1] - 0.5) this.clear(); // the device clock restarted
      else return; // a duplicate
    }
    this.data[0].push(t);
    for (let i = 0; i < this.n; i++) {
      const v = values[i];
      this.data[i + 1].push(typeof v === 'number' && Number.isFinite(v) ? v : null);
    }
    this.dirty = true;
  }

  /** A break so the line does not bridge missing data. */
  gap() {
    const ts = this.data[0];
    if (!ts.length) return;
    ts.push(ts[ts.length - 1] + 1e-6);
    for (let i = 1; i <= this.n; i++) this.data[i].push(null);
    this.dirty = true;
  }

  clear() {
    this.data = Array.from({ length: this.n + 1 }, () => []);
    this.dirty = true;
  }

  /** Redraw if anything changed; returns whether it drew. */
  redraw() {
    if (!this.dirty) return false;
    this.dirty = false;
    const ts = this.data[0];
    if (ts.length) {
      const cutoff = ts[ts.length - 1] - this.windowS - 1;
      let k = 0;
      while (k < ts.length && ts[k] < cutoff) k++;
      if (k > 0) for (const a of this.data) a.splice(0, k);
    }
    this.u.setData(this.data);
    return true;
  }

  resize(width) {
    if (width > 0 && Math.abs(width - this.u.width) > 2) this.u.setSize({ width, height: this.u.height });
  }

  destroy() { this.u.destroy(); this.box.remove(); }
}

/** A static chart of whole series: `data = [xs, ...ys]`. */
export function staticChart(container, spec, data) {
  const { box, plot } = titled(container, spec);
  const width = Math.max(200, container.clientWidth || 480);
  const u = new uPlot(options(spec, width, (u2, min, max) => [min, max]), data, plot);
  return { u, box, destroy() { u.destroy(); box.remove(); } };
}

/** Keep charts as wide as their container. */
export function autoResize(container, charts) {
  if (!('ResizeObserver' in window)) return;
  const ro = new ResizeObserver(() => {
    const w = container.clientWidth;
    for (const c of charts()) {
      const u = c.u;
      if (u && w > 0 && Math.abs(w - u.width) > 2) u.setSize({ width: w, height: u.height });
    }
  });
  ro.observe(container);
}
