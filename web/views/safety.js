// E-STOP (button + Escape key), the latched banner with a deliberate two-step reset, the
// protective-stop panel (the arm held with power on: resume, lower to rest, release), and one
// banner per safety event from the telemetry stream (repeats merged into one line, "×N").
import * as api from '../api.js';
import { state, update } from '../store.js';
import { showMsg, h, eventLabel, humanize } from '../format.js';
import { refreshDevice } from './devices.js';
import { startedHere } from './session.js';

const $ = (id) => document.getElementById(id);
/** Renders run on every store change: write only what changed. */
const setText = (id, text) => { const el = $(id); if (el.textContent !== text) el.textContent = text; };
const CONFIRM_WINDOW_S = 5;
const CONFIRM_GUARD_MS = 600; // a double tap on "Reset" must not confirm it
const HOMING_MAX_MS = 30000;  // give up waiting (the server still refuses a start while unsafe)
const MAX_EVENTS = 4;
const RELEASE_WINDOW_S = 8;
const LOWERING_MAX_MS = 45000;   // the server lowers within 40 s; after that, stop saying so
const AT_REST_SHOWN_MS = 6000;

/** Why the arm was stopped, in the words of the sentence "Reason: …". */
const STOP_REASONS = {
  deadman: "the tablet's connection was lost",
  force_limit: 'force limit',
  velocity_limit: 'speed limit',
  position_limit: 'range limit',
  loop_overrun: 'control loop late',
  sensor_fault: 'sensor fault',
  torque_limit: 'motor torque limit',
  actuator_fault: 'a drive stopped answering',
};
export const stopReason = (kind) => STOP_REASONS[kind] || humanize(kind || 'safety check').toLowerCase();

let confirmTimer = null;
let guardTimer = null;
let homingTimer = null;
let homingSeen = false;
let homingT0 = null;    // device time of the first sample after the reset
let idleSince = null;   // device time the samples went back to phase "idle"
let armedAt = 0;
let estopBusy = false;
let ctxRef = null;
const lastDetail = {};  // event kind → its latest detail text (the panel shows the stop's own)
let stopBusy = false;   // a resume / lower / release request is on its way
let releaseArmedAt = 0;
let releaseTimer = null;
let released = false;   // the fault banner says why the drives are off
let lowering = null;    // {since, done: time it reached rest | 0} while lowering to rest
let loweringTimer = null;

export async function triggerEstop(ctx) {
  if (!state.canControl) return;
  const id = state.deviceId;
  if (!id) { ctx.showError('E-STOP: no device selected. Use the hardware emergency stop.'); return; }
  const btn = $('estop-button');
  btn.dataset.sent = 'true';
  if (estopBusy) return;
  estopBusy = true;
  let lastErr = null;
  try {
    for (let attempt = 0; attempt < 3; attempt++) {
      try {
        await api.estop(id);
        update({ deviceState: 'estop' });
        ctx.onDeviceState?.('estop');
        refreshDevice(id);
        return;
      } catch (e) {
        lastErr = e;
        if (e.status >= 400 && e.status < 500) break; // 401/403/404: retrying will not help
      }
    }
    ctx.showError(`E-STOP request failed (${lastErr ? lastErr.message : 'unknown error'}). Use the hardware emergency stop!`);
  } finally {
    estopBusy = false;
    setTimeout(() => { delete btn.dataset.sent; }, 600);
  }
}

function disarm() {
  clearTimeout(guardTimer);
  clearInterval(confirmTimer);
  confirmTimer = null;
  $('reset-confirm-wrap').hidden = true;
  $('reset-button').hidden = false;
}

function arm() {
  armedAt = performance.now();
  $('reset-button').hidden = true;
  $('reset-confirm-wrap').hidden = false;
  $('reset-confirm-button').disabled = true; // enabled after the guard: no double-tap reset
  clearTimeout(guardTimer);
  guardTimer = setTimeout(() => { $('reset-confirm-button').disabled = false; }, CONFIRM_GUARD_MS);
  $('reset-countdown').textContent = String(CONFIRM_WINDOW_S);
  showMsg($('reset-error'), '');
  clearInterval(confirmTimer);
  confirmTimer = setInterval(() => {
    const left = CONFIRM_WINDOW_S - (performance.now() - armedAt) / 1000;
    if (left <= 0) disarm();
    else $('reset-countdown').textContent = String(Math.ceil(left));
  }, 200);
}

async function confirmReset() {
  if (performance.now() - armedAt < CONFIRM_GUARD_MS) return;
  if (performance.now() - armedAt > CONFIRM_WINDOW_S * 1000) { disarm(); return; }
  disarm();
  const id = state.deviceId;
  if (!id) return;
  const btn = $('reset-button');
  btn.disabled = true;
  try {
    await api.resetDevice(id);
    startHoming();
    update({ deviceState: 'idle' });
    refreshDevice(id);
  } catch (e) {
    showMsg($('reset-error'), `Reset refused: ${e.message}`); // 409: not safe yet
  } finally {
    btn.disabled = false;
  }
}

// ---- homing after a reset ----
// The API reports "idle" while the device drives back to its home pose (the samples' phase is
// "homing") and answers a start with 409 until it is there.
export function startHoming() {
  homingSeen = false;
  homingT0 = null;
  idleSince = null;
  clearTimeout(homingTimer);
  homingTimer = setTimeout(endHoming, HOMING_MAX_MS);
  update({ homing: true });
}

export function endHoming() {
  clearTimeout(homingTimer);
  homingTimer = null;
  if (state.homing) update({ homing: false });
}

/**
 * Feed live samples: homing ends 0.5 s (device time) after the samples leave phase "homing",
 * or 1 s after the reset if they never enter it (the device was already at home).
 */
export function homingSamples(samples) {
  if (!state.homing) return;
  for (const smp of samples) {
    if (!smp || typeof smp.t_s !== 'number' || (smp.state && smp.state !== 'idle')) continue;
    if (homingT0 === null || smp.t_s < homingT0) homingT0 = smp.t_s;
    if (smp.phase === 'homing') { homingSeen = true; idleSince = null; continue; }
    if (smp.phase !== 'idle') { idleSince = null; continue; }
    if (idleSince === null) idleSince = smp.t_s;
    if ((homingSeen && smp.t_s - idleSince >= 0.5) || (!homingSeen && smp.t_s - homingT0 >= 1.0)) { endHoming(); return; }
  }
}

/**
 * The server's detail is already in clinic words ("Speed limit: Elbow flexion/extension moved at
 * 100°/s; the limit is 86°/s"): shown as it is, its headline (up to the first colon) in bold.
 */
function eventText(msg) {
  const detail = typeof msg.detail === 'string' ? msg.detail.trim() : '';
  if (!detail) return [h('strong', { text: eventLabel(msg.kind) })];
  const i = detail.indexOf(': ');
  if (i <= 0 || i > 40) return [h('span', { text: detail })];
  const head = detail.slice(0, i);
  let rest = detail.slice(i + 2);
  // "Protective stop: protective stop: the arm is held…" (the loop's text starts with the headline too)
  if (rest.toLowerCase().startsWith(`${head.toLowerCase()}: `)) rest = rest.slice(head.length + 2);
  return [h('strong', { text: `${head}:` }), ' ', h('span', { text: rest })];
}

/**
 * Show a safety event from the telemetry stream. `count` > 1: the server saw the same event
 * again right after the last one, so that banner is updated ("×N", newest detail and time)
 * rather than a new one pushing the others off the screen.
 */
export function showEvent(msg) {
  if (typeof msg.detail === 'string' && msg.kind) lastDetail[msg.kind] = msg.detail;
  if (state.protectiveStop) update({}); // the panel shows the stop's detail
  // An e-stop has its own latched, red banner; a second one would only cover the screen. So has
  // a protective stop: "the arm is held" (while its panel is up) is what the panel says already.
  if (msg.kind === 'estop') return;
  if (msg.kind === 'protective_stop' && state.protectiveStop) return;
  const list = $('event-list');
  const count = Number.isInteger(msg.count) && msg.count > 1 ? msg.count : 1;
  const time = new Date().toLocaleTimeString();
  const text = h('div', { class: 'banner-text' }, ...eventText(msg), ' ',
    h('span', { class: 'event-count', dataset: { testid: 'event-count' }, hidden: count === 1, text: `×${count}` }), ' ',
    h('span', { class: 'muted', text: time }));
  const same = count > 1 ? [...list.children].find((b) => b.dataset.kind === (msg.kind || '')) : null;
  if (same) {
    same.dataset.count = String(count);
    same.querySelector('.banner-text').replaceWith(text);
    if (list.firstElementChild !== same) list.prepend(same);
    return;
  }
  const item = h('div', { class: 'banner warn', role: 'alert', dataset: { kind: msg.kind || '', count: String(count), testid: 'event-banner' } },
    text,
    h('div', { class: 'banner-actions' }, h('button', { type: 'button', class: 'btn', dataset: { dismiss: '1' }, text: 'Dismiss' })));
  list.prepend(item);
  while (list.children.length > MAX_EVENTS) list.lastElementChild.remove();
}

// ---- protective stop: the arm held with power on (IEC 60204-1 stop category 2) ----

/** The stop's own event text: from the stream, else (after a reload) the session's record. */
function stopDetail(s, kind) {
  if (lastDetail[kind]) return lastDetail[kind];
  const evs = s.results && Array.isArray(s.results.safety_events) ? s.results.safety_events : [];
  for (let i = evs.length - 1; i >= 0; i--) if (evs[i].kind === kind && evs[i].detail) return evs[i].detail;
  return '';
}

/** The exercise held on the device, from its JSON (kept during a deadman hold). */
function heldExercise(s) {
  const d = s.deviceDetail && String(s.deviceDetail.id) === String(s.deviceId) ? s.deviceDetail : null;
  return d && d.exercise_id && d.session_id ? { sessionId: String(d.session_id), exerciseId: String(d.exercise_id) } : null;
}

/**
 * Only the login that started a held exercise may resume it (the server answers 409 to anyone
 * else): this browser remembers which exercises its therapist started.
 */
function mayResume(s) {
  const ex = heldExercise(s);
  return !!ex && !!s.user && startedHere(ex.exerciseId, s.user.id);
}

async function stopAction(name, fn) {
  if (stopBusy) return;
  stopBusy = true;
  showMsg($('pstop-error'), '');
  update({});
  try {
    await fn();
  } catch (e) {
    showMsg($('pstop-error'), `${name}: ${e.message}`); // problem+json `detail`, e.g. 409
  } finally {
    stopBusy = false;
    if (state.deviceId) refreshDevice(state.deviceId);
    update({});
  }
}

/** Resume is never automatic: only this button, by the therapist who started the exercise. */
function resumeHeld() {
  const ex = heldExercise(state);
  if (!ex) { showMsg($('pstop-error'), 'The held exercise is not known yet; try again in a moment.'); return; }
  stopAction('Resume refused', async () => {
    const res = await api.exerciseAction(ex.sessionId, ex.exerciseId, 'resume');
    const cur = state.exercise;
    if (cur && String(cur.id) === ex.exerciseId) update({ exercise: { ...cur, ...(res && typeof res === 'object' ? res : {}), state: 'running' } });
    update({ protectiveStop: null });
    ctxRef?.onResumed?.();
  });
}

function lowerHeld() {
  const id = state.deviceId;
  if (!id) return;
  stopAction('Lowering refused', async () => {
    await api.lowerToRest(id);
    startLowering();
    update({ protectiveStop: null });
  });
}

function startLowering() {
  if (lowering && !lowering.done) return;
  lowering = { since: performance.now(), done: 0 };
  clearInterval(loweringTimer);
  loweringTimer = setInterval(tickLowering, 500);
  tickLowering();
}

function tickLowering() {
  if (!lowering) return;
  const now = performance.now();
  const done = lowering.done ? now - lowering.done > AT_REST_SHOWN_MS : now - lowering.since > LOWERING_MAX_MS;
  if (done) { endLowering(); update({}); return; }
  if (!lowering.done) setText('lowering-time', `${Math.floor((now - lowering.since) / 1000)} s`);
}

function endLowering() {
  lowering = null;
  clearInterval(loweringTimer);
  loweringTimer = null;
}

function disarmRelease() {
  clearInterval(releaseTimer);
  releaseTimer = null;
  $('pstop-release-confirm-wrap').hidden = true;
  $('pstop-release').hidden = false;
}

function armRelease() {
  releaseArmedAt = performance.now();
  $('pstop-release').hidden = true;
  $('pstop-release-confirm-wrap').hidden = false;
  $('pstop-release-confirm').disabled = true; // as the reset: a double tap cannot release
  setTimeout(() => { if (releaseTimer) $('pstop-release-confirm').disabled = false; }, CONFIRM_GUARD_MS);
  clearInterval(releaseTimer);
  releaseTimer = setInterval(() => {
    if (performance.now() - releaseArmedAt > RELEASE_WINDOW_S * 1000) disarmRelease();
  }, 250);
}

function confirmRelease() {
  if (performance.now() - releaseArmedAt < CONFIRM_GUARD_MS) return;
  disarmRelease();
  const id = state.deviceId;
  if (!id) return;
  stopAction('Release refused', async () => {
    await api.releaseArm(id);
    released = true;
    update({ deviceState: 'fault', protectiveStop: null });
    ctxRef?.onDeviceState?.('fault');
  });
}

function renderStop(s) {
  const ps = s.deviceId ? s.protectiveStop : null;
  const lowerNow = !!s.deviceId && (s.phase === 'lowering' || (lowering && !lowering.done));
  if (s.phase === 'lowering' && s.deviceState === 'stopping' && !lowering) startLowering(); // e.g. after a reload
  if (lowering && !lowering.done && s.deviceState === 'idle' && s.phase !== 'lowering') { lowering.done = performance.now(); }
  if (lowering && !lowering.done && (s.deviceState === 'estop' || s.deviceState === 'fault' || !s.deviceId)) endLowering();

  const banner = $('pstop-banner');
  banner.hidden = !ps || !!lowerNow;
  if (!banner.hidden) {
    const actions = new Set(Array.isArray(ps.actions) ? ps.actions : []);
    banner.dataset.kind = ps.kind || '';
    banner.dataset.held = String(!!ps.held);
    setText('pstop-reason', `Reason: ${stopReason(ps.kind)}.`);
    setText('pstop-held', ps.held ? 'Held with power on.' : 'Catching the arm…');
    const detail = stopDetail(s, ps.kind);
    showMsg($('pstop-detail'), detail);
    const canResume = actions.has('resume') && mayResume(s);
    $('pstop-resume').hidden = !canResume;
    $('pstop-lower').hidden = !actions.has('lower_to_rest');
    const canRelease = actions.has('release');
    if (!canRelease && releaseTimer) disarmRelease();
    $('pstop-release').hidden = !canRelease || !!releaseTimer;
    for (const id of ['pstop-resume', 'pstop-lower', 'pstop-release', 'pstop-release-confirm']) {
      if (stopBusy) $(id).disabled = true;
      else if (id !== 'pstop-release-confirm') $(id).disabled = false;
    }
    let note = '';
    if (actions.has('resume') && !canResume) note = 'Only the therapist who started the exercise can resume it, from their tablet.';
    else if (ps.kind !== 'deadman' || !ps.resumable) note = 'The exercise has ended.';
    if (!ps.held) note = `${note} Wait until the arm is held to lower it${actions.has('resume') ? ' or resume' : ''}.`.trim();
    if (!s.canControl) note = 'The therapist at the device decides: resume, lower the arm to rest or release it.';
    showMsg($('pstop-note'), note);
  } else if (releaseTimer) {
    disarmRelease();
  }

  const lb = $('lowering-banner');
  const atRest = !!(lowering && lowering.done);
  lb.hidden = !lowerNow && !atRest;
  if (lb.hidden) return;
  lb.dataset.done = String(atRest);
  setText('lowering-title', atRest ? 'The arm is at rest.' : 'Lowering the arm to rest…');
  setText('lowering-text', atRest ? 'The device is idle: a new exercise can start.' : 'Slowly, at most 10°/s (10 mm/s). The E-STOP stays available.');
  $('lowering-progress').hidden = atRest;
  $('lowering-time').hidden = atRest;
}

export function initSafety(ctx) {
  ctxRef = ctx;
  $('estop-button').addEventListener('click', () => triggerEstop(ctx));
  // Escape anywhere = E-STOP (the hint is printed on the button).
  document.addEventListener('keydown', (ev) => {
    if (ev.key === 'Escape' || ev.key === 'Esc') {
      if (document.body.dataset.view !== 'app' || !state.canControl) return;
      ev.preventDefault();
      triggerEstop(ctx);
    }
  }, { capture: true });
  $('reset-button').addEventListener('click', arm);
  $('reset-cancel-button').addEventListener('click', disarm);
  $('reset-confirm-button').addEventListener('click', () => confirmReset());
  $('pstop-resume').addEventListener('click', resumeHeld);
  $('pstop-lower').addEventListener('click', lowerHeld);
  $('pstop-release').addEventListener('click', armRelease);
  $('pstop-release-cancel').addEventListener('click', disarmRelease);
  $('pstop-release-confirm').addEventListener('click', confirmRelease);
  $('event-list').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-dismiss]');
    if (b) b.closest('.banner').remove();
  });
}

export function renderSafety(s) {
  const btn = $('estop-button');
  btn.hidden = !s.canControl;
  $('readonly-box').hidden = s.canControl;
  btn.disabled = !s.deviceId;
  btn.title = s.deviceId ? 'Emergency stop (Esc)' : 'Select a device first';
  btn.setAttribute('aria-label', s.deviceId ? 'Emergency stop, key Escape' : 'Emergency stop — select a device first');

  const latched = !!s.deviceId && (s.deviceState === 'estop' || s.deviceState === 'fault');
  const banner = $('estop-banner');
  banner.hidden = !latched;
  banner.dataset.state = latched ? s.deviceState : '';
  if (!latched) released = false;
  if (s.deviceState === 'fault' && released) {
    $('estop-banner-title').textContent = 'Arm released.';
    $('estop-banner-text').textContent = 'The drives are off and the brakes hold the arm. Check the patient, then reset the device.';
  } else if (s.deviceState === 'fault') {
    $('estop-banner-title').textContent = 'Device fault.';
    $('estop-banner-text').textContent = 'The device reports a fault and is stopped. Check the patient and the device before resetting.';
  } else {
    $('estop-banner-title').textContent = 'E-STOP latched.';
    $('estop-banner-text').textContent = 'The device is stopped. Check the patient and the device before resetting.';
  }
  if (!latched && confirmTimer) disarm();
  renderStop(s);
}
