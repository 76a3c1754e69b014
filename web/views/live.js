// Live GH-centre plot and current phase / repetition / position.
import { GhPlot } from '../plot.js';

const $ = (id) => document.getElementById(id);

let plot = null;
let last = null;        // last sample received
let live = false;
let pending = false;

export function initLive() {
  plot = new GhPlot($('plot-container'));
}

/** Create the chart (call once the app view is visible). */
export function ensurePlot() { plot.ensure(); }

export function pushSamples(samples) {
  if (!live) return; // never mix data into a chart marked "not live"
  plot.push(samples);
  last = samples[samples.length - 1];
  if (!pending) {
    pending = true;
    requestAnimationFrame(() => { pending = false; renderValues(); });
  }
}

export function telemetryGap() { plot.gap(); }

/** Connection status → live or not; on every new connection the old trace is dropped. */
export function setConnStatus(status) {
  const nowLive = status === 'live';
  if (nowLive && !live) { plot.clear(); last = null; }
  live = nowLive;
  $('plot-container').dataset.live = String(live);
  const ov = $('plot-overlay');
  ov.hidden = live;
  ov.textContent = {
    offline: 'No device selected',
    connecting: 'Connecting…',
    stale: 'No data — NOT LIVE',
    lost: 'Connection lost — NOT LIVE',
  }[status] || 'Not live';
  renderValues();
}

function renderValues() {
  const s = live ? last : null;
  // 0.1 mm resolution, fixed width (no "5.65e-19" or sensor noise in the last digits; no "-0.0").
  const mm = (v) => (typeof v === 'number' && Number.isFinite(v) ? (Math.round(v * 10000) / 10 || 0).toFixed(1) : '—');
  $('live-phase').textContent = s && s.phase ? String(s.phase) : '—';
  $('live-rep').textContent = s && typeof s.rep === 'number' ? String(s.rep) : '—';
  $('live-x').textContent = s && s.pos ? mm(s.pos.gh_x_m) : '—';
  $('live-z').textContent = s && s.pos ? mm(s.pos.gh_z_m) : '—';
}
