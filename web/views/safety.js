// E-STOP (button + Escape key), the latched banner with a deliberate two-step reset, and one
// banner per safety event from the telemetry stream.
import * as api from '../api.js';
import { state, update } from '../store.js';
import { showMsg, h, eventLabel } from '../format.js';
import { refreshDevice } from './devices.js';

const $ = (id) => document.getElementById(id);
const CONFIRM_WINDOW_S = 5;
const CONFIRM_GUARD_MS = 600; // a double tap on "Reset" must not confirm it
const HOMING_MAX_MS = 30000;  // give up waiting (the server still refuses a start while unsafe)
const MAX_EVENTS = 4;

let confirmTimer = null;
let guardTimer = null;
let homingTimer = null;
let homingSeen = false;
let homingT0 = null;    // device time of the first sample after the reset
let idleSince = null;   // device time the samples went back to phase "idle"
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

/** Show a safety event from the telemetry stream as a banner of its own. */
export function showEvent(msg) {
  // An e-stop has its own latched, red banner; a second one would only cover the screen.
  if (msg.kind === 'estop') return;
  const list = $('event-list');
  const item = h('div', { class: 'banner warn', role: 'alert', dataset: { kind: msg.kind || '', testid: 'event-banner' } },
    h('div', { class: 'banner-text' },
      h('strong', { text: eventLabel(msg.kind) }), ' ',
      h('span', { text: msg.detail || '' }), ' ',
      h('span', { class: 'muted', text: new Date().toLocaleTimeString() })),
    h('div', { class: 'banner-actions' }, h('button', { type: 'button', class: 'btn', dataset: { dismiss: '1' }, text: 'Dismiss' })));
  list.prepend(item);
  while (list.children.length > MAX_EVENTS) list.lastElementChild.remove();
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
  $('reset-confirm-button').addEventListener('click', () => confirmReset());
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
  if (s.deviceState === 'fault') {
    $('estop-banner-title').textContent = 'Device fault.';
    $('estop-banner-text').textContent = 'The device reports a fault and is stopped. Check the patient and the device before resetting.';
  } else {
    $('estop-banner-title').textContent = 'E-STOP latched.';
    $('estop-banner-text').textContent = 'The device is stopped. Check the patient and the device before resetting.';
  }
  if (!latched && confirmTimer) disarm();
}
