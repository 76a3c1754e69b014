// Live view from the telemetry WebSocket (50 samples/s, in batches of about 20 messages/s):
// reference vs actual for each controlled DoF, interaction force with its limit, the GH centre
// over the workspace, the arm, repetitions, time left. Batches are played back sample by sample
// a little behind real time, so the charts move at the sample rate instead of jumping per batch.
// Nothing is drawn from a connection that is not live, and a new connection starts clean.
import * as api from '../api.js';
import { state, exerciseActive, sessionPatient } from '../store.js';
import { LiveChart, autoResize, COLORS, LIMIT_COLOR } from '../plot.js';
import { GhPlane, ArmFigure } from './canvases.js';
import { dofLabel, dofUnit, displayUnit, fmtClock, fmtNum, typeLabel, modeLabel, humanize } from '../format.js';
import { trackedDofs, expectedDuration, expectedRepetitions } from './exercise.js';
import { forceLimit } from './dryrun.js';

const $ = (id) => document.getElementById(id);
const PLAYBACK_DELAY_S = 0.08;   // behind the newest sample: one batch interval and a margin
const TARE_TAU_S = 1.0;          // as the device's own tare: follows the sensor while idle
const VALUES_EVERY_MS = 100;

const PHASES = {
  idle: 'Idle', ramp_in: 'Ramp in', steady: 'Full amplitude', ramp_out: 'Ramp out',
  paused: 'Paused', stopping: 'Stopping', holding: 'Holding', homing: 'Going home',
};

/** Redraw counters, read by the browser test to measure the frame rate. */
export const liveStats = { redraws: 0, samples: 0 };
window.exoarmLive = liveStats;

let live = false;
let queue = [];
let offset = null;        // wall clock − device clock, s (smallest seen lately: the least delayed batch)
let offsetAt = 0;
let last = null;          // last sample shown
let tracked = [];
let trackedKey = '';
let tracking = [];        // LiveChart per tracked DoF
let forceChart = null;
let forceKey = '';
let tare = null;          // [fx, fz]
let ghPlane = null;
let arm = null;
let hasGh = false;
let lastValuesAt = 0;
let visible = false;
let wsKey = '';

export function initLive() {
  ghPlane = new GhPlane($('gh-canvas'));
  arm = new ArmFigure($('arm-canvas'));
  $('gh-zoom').addEventListener('click', () => {
    ghPlane.zoom = ghPlane.zoom === 'gh' ? 'ws' : 'gh';
    $('gh-zoom').textContent = ghPlane.zoom === 'gh' ? 'Workspace' : 'GH range';
    ghPlane.draw(true);
  });
  $('gh-clear').addEventListener('click', () => { ghPlane.clear(); ghPlane.draw(true); });
  autoResize($('tracking-charts'), () => tracking);
  autoResize($('force-chart'), () => (forceChart ? [forceChart] : []));
  if ('ResizeObserver' in window) {
    const ro = new ResizeObserver(() => { ghPlane.draw(true); arm.draw(true); });
    ro.observe($('gh-canvas'));
    ro.observe($('arm-canvas'));
  }
  requestAnimationFrame(frame);
}

/** The live screen is shown or hidden (hidden: keep the data, skip the drawing). */
export function setVisible(v) {
  visible = v;
  if (v) {
    for (const c of tracking) c.resize($('tracking-charts').clientWidth);
    if (forceChart) forceChart.resize($('force-chart').clientWidth);
    for (const c of tracking) c.dirty = true;
    if (forceChart) forceChart.dirty = true;
    ghPlane.draw(true);
    arm.draw(true);
  }
}

function dofNames() {
  const d = state.deviceDetail || state.devices.find((x) => String(x.id) === String(state.deviceId));
  return d && Array.isArray(d.dofs) ? d.dofs.map((x) => x.name) : [];
}

/** Which DoFs to chart: the running (or last) exercise's, else the exercise being set up. */
export function configureTracking(exercise, metrics) {
  const names = dofNames();
  if (!names.length) return;
  const ex = exercise || state.exercise;
  const type = ex ? ex.type : state.setup.type;
  const params = ex ? ex.params : null;
  const dr = state.dryRun;
  const m = metrics || (ex && ex.metrics && Object.keys(ex.metrics).length ? ex.metrics : null)
    || (dr && dr.status === 'done' && dr.body && dr.body.type === type ? dr.result.metrics : null);
  const list = trackedDofs(type, params, names, m, state.catalog);
  const key = JSON.stringify([state.deviceId, list]);
  if (key === trackedKey) return;
  trackedKey = key;
  tracked = list;
  for (const c of tracking) c.destroy();
  const box = $('tracking-charts');
  tracking = list.map((d, i) => {
    const { unit } = displayUnit(dofUnit(d));
    const color = COLORS[i % COLORS.length];
    return new LiveChart(box, {
      label: dofLabel(d), unit, height: [150, 150, 112, 76, 62][list.length], minSpan: 2,
      series: [{ label: 'reference', color, dash: [8, 6] }, { label: 'actual', color, width: 2.5 }],
    });
  });
}

/** The device changed (or its details arrived): force chart, GH view, workspace, arm lengths. */
export function configureDevice() {
  const d = state.deviceDetail;
  const names = dofNames();
  hasGh = names.includes('gh_x_m') && names.includes('gh_z_m');
  $('gh-view').hidden = !hasGh;
  const forces = d && Array.isArray(d.force_channels) ? d.force_channels.map((f) => f.name) : [];
  const hasForce = forces.includes('ee_fx_n') && forces.includes('ee_fz_n');
  const ex = state.exercise;
  const limit = forceLimit(d, exerciseActive(ex) ? ex.params : null);
  const fk = JSON.stringify([state.deviceId, !!d, hasForce, limit]);
  if (fk !== forceKey) {
    forceKey = fk;
    if (forceChart) { forceChart.destroy(); forceChart = null; }
    $('force-none').hidden = hasForce || !d;
    if (hasForce) {
      const series = [{ label: '|F|', color: '#111', width: 2.5 }];
      if (typeof limit === 'number') series.push({ label: 'limit', color: LIMIT_COLOR, width: 2, dash: [4, 4] });
      forceChart = new LiveChart($('force-chart'), {
        label: typeof limit === 'number' ? `|F| (limit ${fmtNum(limit)} N)` : '|F|', unit: 'N', height: 84, zeroBased: true,
        minSpan: typeof limit === 'number' ? limit * 1.08 : 10, series,
      });
      forceChart.limit = limit;
    }
  }
  if (d && hasGh) {
    const lim = (n) => { const x = d.dofs.find((y) => y.name === n); return x ? [x.min, x.max] : null; };
    const rrp3 = d.geometry && d.geometry.rrp3;
    ghPlane.configure({ radius: rrp3 && rrp3.workspace_radius_m, limits: { x: lim('gh_x_m'), z: lim('gh_z_m') } });
    const key = JSON.stringify([state.deviceId, rrp3]);
    if (key !== wsKey) {
      wsKey = key;
      api.rrp3Workspace(rrp3 ? { arm_lengths_m: rrp3.arm_lengths_m } : null, 41).then((w) => {
        const lMax = Math.max(...((rrp3 && rrp3.arm_lengths_m) || [0.2]));
        ghPlane.configure({ workspace: { points: w.points || [], gridN: w.grid_n || 41, lMax } });
        ghPlane.draw(true);
      }).catch(() => { wsKey = ''; });
    }
  }
  const p = sessionPatient();
  arm.setLengths(p && p.upper_arm_length_m, p && p.forearm_length_m);
  configureTracking();
}

function clearAll() {
  queue = [];
  offset = null;
  last = null;
  tare = null;
  for (const c of tracking) c.clear();
  if (forceChart) forceChart.clear();
  ghPlane.clear();
  arm.clear();
}

export function pushSamples(samples) {
  if (!live) return; // never mix data into a view marked "not live"
  const now = performance.now() / 1000;
  for (const s of samples) if (s && typeof s.t_s === 'number' && Number.isFinite(s.t_s)) queue.push(s);
  const newest = queue[queue.length - 1];
  if (!newest) return;
  const lag = now - newest.t_s;
  // Track the least delayed batch; the estimate relaxes by 20 ms a second (clock drift), and a
  // clock step (a restarted device) is taken at once.
  if (offset === null || Math.abs(lag - offset) > 1) offset = lag;
  else offset = Math.min(lag, offset + 0.02 * (now - offsetAt));
  offsetAt = now;
}

export function telemetryGap() {
  for (const c of tracking) c.gap();
  if (forceChart) forceChart.gap();
}

/** Connection status → live or not; on every new connection the old trace is dropped. */
export function setConnStatus(status) {
  const nowLive = status === 'live';
  if (nowLive && !live) clearAll();
  if (!nowLive) { queue = []; last = null; }
  live = nowLive;
  $('live-wrap').dataset.live = String(live);
  const ov = $('live-overlay');
  ov.hidden = live;
  ov.textContent = {
    offline: 'No device selected',
    connecting: 'Connecting…',
    stale: 'No data — NOT LIVE',
    lost: 'Connection lost — NOT LIVE',
  }[status] || 'Not live';
  renderValues(true);
}

function showSample(s) {
  const ref = s.ref || {};
  const pos = s.pos || {};
  tracked.forEach((d, i) => {
    const f = displayUnit(dofUnit(d)).factor;
    const r = ref[d]; const p = pos[d];
    tracking[i].push(s.t_s, [typeof r === 'number' ? r * f : null, typeof p === 'number' ? p * f : null]);
  });
  const fo = s.force || {};
  if (typeof fo.ee_fx_n === 'number' && typeof fo.ee_fz_n === 'number') {
    const resting = s.state === 'idle' && s.phase !== 'homing';
    if (!tare) tare = [fo.ee_fx_n, fo.ee_fz_n];
    else if (resting) {
      const a = Math.min(1, (last ? Math.max(0, s.t_s - last.t_s) : 0) / TARE_TAU_S);
      tare[0] += a * (fo.ee_fx_n - tare[0]);
      tare[1] += a * (fo.ee_fz_n - tare[1]);
    }
    s.forceN = Math.hypot(fo.ee_fx_n - tare[0], fo.ee_fz_n - tare[1]);
    if (forceChart) forceChart.push(s.t_s, typeof forceChart.limit === 'number' ? [s.forceN, forceChart.limit] : [s.forceN]);
  }
  if (hasGh) ghPlane.push(s.t_s, pos.gh_x_m, pos.gh_z_m, ref.gh_x_m, ref.gh_z_m);
  last = s;
  liveStats.samples += 1;
}

function frame() {
  requestAnimationFrame(frame);
  if (!live || offset === null) { if (visible) renderValues(false); return; }
  const now = performance.now() / 1000;
  const showUntil = now - offset - PLAYBACK_DELAY_S;
  let n = 0;
  // Far behind (a hidden tab, a stall): catch up at once rather than replaying the past.
  if (queue.length && queue[0].t_s < showUntil - 1) { for (const s of queue) showSample(s); n = queue.length; queue = []; }
  while (queue.length && queue[0].t_s <= showUntil) { showSample(queue.shift()); n++; }
  if (n && last) arm.set(last.pos, last.ref);
  if (!visible) return;
  let drew = false;
  for (const c of tracking) drew = c.redraw() || drew;
  if (forceChart) drew = forceChart.redraw() || drew;
  drew = ghPlane.draw() || drew;
  drew = arm.draw() || drew;
  if (drew) liveStats.redraws += 1;
  renderValues(false);
}

function renderValues(forceNow) {
  const t = performance.now();
  if (!forceNow && t - lastValuesAt < VALUES_EVERY_MS) return;
  lastValuesAt = t;
  const s = live ? last : null;
  const ex = state.exercise;
  const active = exerciseActive(ex);
  const params = ex && ex.params ? ex.params : {};
  const spec = catalogSpecs(ex);
  const total = ex ? expectedRepetitions(params, spec) : NaN;
  const dur = ex ? expectedDuration(params, spec) : NaN;
  const text = (id, v) => { const el = $(id); if (el.textContent !== v) el.textContent = v; };
  text('live-exercise', ex ? `${typeLabel(ex.type)} · ${modeLabel(ex.mode)}${active ? '' : ` · ${ex.state}`}` : 'No exercise');
  text('live-phase', s && s.phase ? (PHASES[s.phase] || humanize(s.phase)) : '—');
  const inExercise = s && active && s.phase !== 'idle' && s.phase !== 'homing';
  text('live-rep', inExercise && typeof s.rep === 'number' ? `${s.rep} of ${Number.isFinite(total) ? total : '?'}` : '—');
  text('live-left', inExercise && typeof s.exercise_t_s === 'number' && Number.isFinite(dur) ? fmtClock(dur - s.exercise_t_s) : '—');
  text('live-force', s && typeof s.forceN === 'number' ? `${s.forceN.toFixed(1)} N` : '—');
  const m = ex && !active && ex.metrics ? ex.metrics : null;
  const liveAssist = inExercise && typeof s.assistance === 'number';
  const assist = liveAssist
    ? `${Math.round(s.assistance * 100)} %`
    : m && typeof m.final_assistance === 'number'
      ? `${Math.round(m.final_assistance * 100)} % (end)`
      : (active ? 'at the end ¹' : '—');
  text('live-assist', assist);
  $('live-assist-note').hidden = !active || liveAssist;
}

function catalogSpecs(ex) {
  const c = state.catalog;
  if (!ex || !c || !Array.isArray(c.exercises)) return [];
  const t = c.exercises.find((e) => e.type === ex.type);
  const m = t && t.modes.find((x) => x.mode === ex.mode);
  return (m && m.parameters) || [];
}
