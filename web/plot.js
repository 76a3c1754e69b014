// Live plot of the GH centre: reference vs measured x and z (mm) over the last 10 s.

import uPlot from './vendor/uplot/uPlot.esm.js';

const WINDOW_S = 10;
const KEEP_S = WINDOW_S + 1;
const COLORS = { x: '#0072b2', z: '#d55e00' };

/** m → mm, or null when absent/null/non-finite (uPlot draws a gap). */
const mm = (v) => (typeof v === 'number' && Number.isFinite(v) ? v * 1000 : null);

export class GhPlot {
  constructor(container) {
    this.el = container;
    this.data = [[], [], [], [], []]; // t_s, ref x, pos x, ref z, pos z
    this.u = null;
    this.pending = false;
    this.ro = null;
  }

  /** Create the chart once the container has a size. */
  ensure() {
    if (this.u) return;
    const width = Math.max(300, this.el.clientWidth || 600);
    const self = this;
    const opts = {
      width,
      height: 280,
      pxAlign: false,
      cursor: { show: false },
      legend: { show: true, live: false },
      scales: {
        x: {
          time: false,
          range: () => {
            const t = self.data[0];
            const tmax = t.length ? t[t.length - 1] : WINDOW_S;
            return [tmax - WINDOW_S, tmax];
          },
        },
        mm: {
          range: (u, min, max) => {
            if (min == null || max == null || !Number.isFinite(min) || !Number.isFinite(max)) return [-10, 10];
            const mid = (min + max) / 2;
            const half = Math.max(((max - min) / 2) * 1.15, 5);
            return [mid - half, mid + half];
          },
        },
      },
      axes: [
        { label: 'time (s)', stroke: '#111', grid: { stroke: '#e0e0e0' }, ticks: { stroke: '#999' } },
        { scale: 'mm', label: 'GH centre (mm)', stroke: '#111', grid: { stroke: '#e0e0e0' }, ticks: { stroke: '#999' } },
      ],
      series: [
        { label: 't (s)' },
        { label: 'x ref', scale: 'mm', stroke: COLORS.x, width: 2, dash: [8, 6], spanGaps: false, points: { show: false } },
        { label: 'x', scale: 'mm', stroke: COLORS.x, width: 2.5, spanGaps: false, points: { show: false } },
        { label: 'z ref', scale: 'mm', stroke: COLORS.z, width: 2, dash: [8, 6], spanGaps: false, points: { show: false } },
        { label: 'z', scale: 'mm', stroke: COLORS.z, width: 2.5, spanGaps: false, points: { show: false } },
      ],
    };
    this.u = new uPlot(opts, this.data, this.el);
    if ('ResizeObserver' in window) {
      this.ro = new ResizeObserver(() => {
        const w = this.el.clientWidth;
        if (this.u && w > 0 && Math.abs(w - this.u.width) > 2) this.u.setSize({ width: w, height: 280 });
      });
      this.ro.observe(this.el);
    }
  }

  /** Append telemetry samples (each `{t_s, ref:{gh_x_m,...}, pos:{...}}`). */
  push(samples) {
    for (const s of samples) {
      if (!s || typeof s.t_s !== 'number' || !Number.isFinite(s.t_s)) continue;
      const t = this.data[0];
      const last = t.length ? t[t.length - 1] : -Infinity;
      if (s.t_s < last - 0.5) this.clear();       // device clock restarted
      else if (s.t_s <= last) continue;           // duplicate / out of order
      const ref = s.ref || {};
      const pos = s.pos || {};
      this.data[0].push(s.t_s);
      this.data[1].push(mm(ref.gh_x_m));
      this.data[2].push(mm(pos.gh_x_m));
      this.data[3].push(mm(ref.gh_z_m));
      this.data[4].push(mm(pos.gh_z_m));
    }
    this._trim();
    this._schedule();
  }

  /** Insert a break so the line does not bridge missing data (e.g. a telemetry gap). */
  gap() {
    const t = this.data[0];
    if (!t.length) return;
    const last = t[t.length - 1];
    t.push(last + 1e-6);
    for (let i = 1; i < 5; i++) this.data[i].push(null);
  }

  clear() {
    this.data = [[], [], [], [], []];
    this._schedule();
  }

  _trim() {
    const t = this.data[0];
    if (!t.length) return;
    const cutoff = t[t.length - 1] - KEEP_S;
    let n = 0;
    while (n < t.length && t[n] < cutoff) n++;
    if (n > 0) for (const a of this.data) a.splice(0, n);
  }

  _schedule() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      if (this.u) this.u.setData(this.data);
    });
  }
}
