// E-STOP (button + Escape key), the latched banner with a two-step Reset, and
// safety-event banners from the telemetry stream.
import * as api from '../api.js';
import { state, update } from '../store.js';
import { showMsg, humanize } from '../format.js';
import { refreshDevice } from './devices.js';

const $ = (id) => document.getElementById(id);
const CONFIRM_WINDOW_S = 5;
const CONFIRM_GUARD_MS = 400; // a double tap on "Reset" must not confirm it

const HOMING_REST_S = 1.0;      // at rest: no measured DoF moved more than HOMING_EPS over this long
const HOMING_EPS = 2e-4;        // m or rad
const HOMING_MAX_MS = 20000;    // give up waiting (the server still refuses a start while unsafe)

let confirmTimer = null;
let homingTimer = null;
let restRef = null;             // {t_s, pos} of the sample the current "at rest" stretch started with
let armedAt = 0;
let estopBusy = false;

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
  clearInterval(confirmTimer);
  confirmTimer = null;
  $('reset-confirm-wrap').hidden = true;
  $('reset-button').hidden = false;
}

function arm() {
  armedAt = performance.now();
  $('reset-button').hidden = true;
  $('reset-confirm-wrap').hidden = false;
  $('reset-countdown').textContent = String(CONFIRM_WINDOW_S);
  showMsg($('reset-error'), '');
  clearInterval(confirmTimer);
  confirmTimer = setInterval(() => {
    const left = CONFIRM_WINDOW_S - (performance.now() - armedAt) / 1000;
    if (left <= 0) disarm();
    else $('reset-countdown').textContent = String(Math.ceil(left));
  }, 200);
}

async function confirmReset(ctx) {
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
// The API reports "idle" while the device drives back to its home pose and answers a start
// with 409 until it is there; the telemetry shows the motion, so wait for it to settle.
export function startHoming() {
  restRef = null;
  clearTimeout(homingTimer);
  homingTimer = setTimeout(endHoming, HOMING_MAX_MS);
  update({ homing: true });
}

export function endHoming() {
  clearTimeout(homingTimer);
  homingTimer = null;
  restRef = null;
  if (state.homing) update({ homing: false });
}

/** Feed live samples: ends the homing phase once the measured positions have settled. */
export function homingSamples(samples) {
  if (!state.homing) return;
  for (const smp of samples) {
    if (!smp || !smp.pos || typeof smp.t_s !== 'number') continue;
    if (!restRef) { restRef = smp; continue; }
    let moved = false;
    for (const [k, v] of Object.entries(smp.pos)) {
      const r = restRef.pos[k];
      if (typeof v === 'number' && typeof r === 'number' && Math.abs(v - r) > HOMING_EPS) { moved = true; break; }
    }
    if (moved || smp.t_s < restRef.t_s) restRef = smp;
    else if (smp.t_s - restRef.t_s >= HOMING_REST_S) { endHoming(); return; }
  }
}

/** Show a safety event from the telemetry stream. */
export function showEvent(msg) {
  // An e-stop already has its own (latched, red) banner; a second one would only cover the screen.
  if (msg.kind === 'estop') return;
  $('event-kind').textContent = humanize(msg.kind || 'event');
  $('event-detail').textContent = msg.detail || '';
  $('event-time').textContent = new Date().toLocaleTimeString();
  $('event-banner').dataset.kind = msg.kind || '';
  $('event-banner').hidden = false;
}

export function initSafety(ctx) {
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
  $('reset-confirm-button').addEventListener('click', () => confirmReset(ctx));
  $('event-dismiss').addEventListener('click', () => { $('event-banner').hidden = true; });
}

export function renderSafety(s) {
  const btn = $('estop-button');
  btn.hidden = !s.canControl;
  btn.disabled = !s.deviceId;
  btn.title = s.deviceId ? 'Emergency stop (Esc)' : 'Select a device first';
  btn.setAttribute('aria-label', s.deviceId ? 'Emergency stop, key Escape' : 'Emergency stop — select a device first');

  const latched = !!s.deviceId && (s.deviceState === 'estop' || s.deviceState === 'fault');
  const banner = $('estop-banner');
  banner.hidden = !latched;
  banner.dataset.state = latched ? s.deviceState : '';
  if (s.deviceState === 'fault') {
    $('estop-banner-title').textContent = 'Device fault.';
    $('estop-banner-text').textContent = 'The device reports a fault and is stopped. Check the patient and the device before resetting.';
  } else {
    $('estop-banner-title').textContent = 'E-STOP latched.';
    $('estop-banner-text').textContent = 'The device is stopped. Check the patient and the device before resetting.';
  }
  if (!latched && confirmTimer) disarm();
}
