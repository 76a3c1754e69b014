// GH-mobilisation form (mm and Hz on screen, SI to the API), start / pause /
// resume / stop, and following the exercise until its metrics are stored.
import * as api from '../api.js';
import { state, update, exerciseActive, selectedDevice } from '../store.js';
import { mmToM, showMsg, fmtNum } from '../format.js';
import { refreshSession, persist } from './session.js';

const $ = (id) => document.getElementById(id);

/** Human range of the scapular translations (device-facts, Table 4.1) — a hint; the server enforces it. */
export const AMPLITUDE_MAX_MM = { elevation: 30, protraction: 25, circle: 25, figure_eight: 25 };
export const FREQ_MIN_HZ = 0.05;
export const FREQ_MAX_HZ = 1.0;
const FIELDS = ['pattern', 'amplitude_mm', 'frequency_hz', 'mode', 'repetitions', 'duration_s'];
/** API field (without "params.") → input key on screen. */
const API_TO_INPUT = { amplitude_m: 'amplitude_mm', frequency_hz: 'frequency_hz', pattern: 'pattern',
  mode: 'mode', repetitions: 'repetitions', duration_s: 'duration_s' };

let submitting = false;
let busyAction = false;
let pollTimer = null;
let pollsAfterEnd = 0;

function limitKind() {
  return $('param-limit-duration').checked ? 'duration_s' : 'repetitions';
}

function setFieldError(key, msg) {
  const el = $(`error-${key}`);
  const input = $(`param-${key}`);
  showMsg(el, msg);
  if (input) {
    if (msg) input.setAttribute('aria-invalid', 'true');
    else input.removeAttribute('aria-invalid');
  }
}

function clearErrors() {
  for (const f of FIELDS) setFieldError(f, '');
  showMsg($('exercise-error'), '');
}

/** Parse a number input; '' → NaN. */
const num = (id) => {
  const v = $(id).value.trim();
  return v === '' ? NaN : Number(v);
};

/** Client-side checks (a convenience: the server decides). Returns {body, errors}. */
export function readForm() {
  const errors = {};
  const pattern = $('param-pattern').value;
  const mode = $('param-mode').value;
  const amp = num('param-amplitude_mm');
  const freq = num('param-frequency_hz');
  // Ranges are the server's to enforce (its 422 message names the limit and why, and is
  // shown beside the field); here only what cannot be sent at all is caught.
  if (!AMPLITUDE_MAX_MM[pattern]) errors.pattern = 'Choose a pattern.';
  if (!Number.isFinite(amp) || amp <= 0) errors.amplitude_mm = 'Enter an amplitude in mm (more than 0).';
  if (!Number.isFinite(freq) || freq <= 0) errors.frequency_hz = 'Enter a frequency in Hz (more than 0).';
  if (!['passive', 'active_assisted', 'active', 'resistive'].includes(mode)) errors.mode = 'Choose a mode.';
  const params = { pattern, amplitude_m: mmToM(amp), frequency_hz: freq };
  if (limitKind() === 'repetitions') {
    const reps = num('param-repetitions');
    if (!Number.isInteger(reps) || reps < 1) errors.repetitions = 'Repetitions must be a whole number, at least 1.';
    params.repetitions = reps;
  } else {
    const dur = num('param-duration_s');
    if (!Number.isFinite(dur) || dur <= 0) errors.duration_s = 'Duration must be more than 0 s.';
    params.duration_s = dur;
  }
  return { body: { type: 'gh_mobilisation', mode, params }, errors };
}

function updateLimitFields() {
  const kind = limitKind();
  $('field-repetitions').hidden = kind !== 'repetitions';
  $('param-repetitions').disabled = kind !== 'repetitions';
  $('field-duration_s').hidden = kind !== 'duration_s';
  $('param-duration_s').disabled = kind !== 'duration_s';
  setFieldError(kind === 'repetitions' ? 'duration_s' : 'repetitions', '');
}

function updateHints() {
  const pattern = $('param-pattern').value;
  const max = AMPLITUDE_MAX_MM[pattern] ?? 25;
  $('param-amplitude_mm').max = String(max);
  $('amplitude-range').textContent = `up to ${max} mm`;
  const f = num('param-frequency_hz');
  let txt = '';
  if (Number.isFinite(f) && f > 0) {
    txt = `One cycle every ${fmtNum(1 / f)} s`;
    const reps = num('param-repetitions');
    if (limitKind() === 'repetitions' && Number.isInteger(reps) && reps > 0) txt += ` · about ${fmtNum(reps / f)} s for ${reps} repetitions`;
  }
  $('exercise-derived').textContent = txt;
}

/** Put the server's 422 field errors beside their inputs; the rest (and `detail`) above Start. */
function showServerErrors(e) {
  const general = [];
  let placed = 0;
  for (const fe of e.fieldErrors) {
    const f = String(fe.field || '').replace(/^params\./, '');
    const key = API_TO_INPUT[f] || (FIELDS.includes(f) ? f : null);
    const input = key && $(`param-${key}`);
    if (input && !input.disabled) { setFieldError(key, fe.message || 'Invalid value.'); placed += 1; }
    else general.push(fe.field ? `${fe.field}: ${fe.message}` : fe.message);
  }
  if (!placed) general.unshift(e.message);
  showMsg($('exercise-error'), general.filter(Boolean).join(' · '));
  const focusKey = FIELDS.find((k) => !$(`error-${k}`).hidden);
  if (focusKey) setTimeout(() => $(`param-${focusKey}`).focus(), 0);
}

// ---- following a running exercise ----

/** Poll the session while the exercise runs, and until its metrics arrive. */
export function watchExercise() {
  pollsAfterEnd = 0;
  schedulePoll(1500);
}

function schedulePoll(ms) {
  clearTimeout(pollTimer);
  pollTimer = setTimeout(poll, ms);
}

export function stopWatching() {
  clearTimeout(pollTimer);
  pollTimer = null;
}

async function poll() {
  pollTimer = null;
  const ex = state.exercise;
  if (!state.session || !ex) return;
  try {
    await refreshSession();
  } catch (e) {
    if (e.status === 401) return;
  }
  const now = state.exercise;
  if (!now) return;
  if (exerciseActive(now)) { schedulePoll(2000); return; }
  const hasMetrics = now.metrics && typeof now.metrics === 'object' && Object.keys(now.metrics).length > 0;
  if (!hasMetrics && pollsAfterEnd < 10) { pollsAfterEnd += 1; schedulePoll(1000); }
}

/** Called on live device-state changes; ends of exercises are picked up at once. */
export function onDeviceState(devState) {
  const ex = state.exercise;
  if (!exerciseActive(ex)) return;
  if (devState === 'running' || devState === 'paused' || devState === 'stopping') {
    if (ex.state !== devState) update({ exercise: { ...ex, state: devState } });
  } else {
    // idle, estop or fault: the exercise has ended (or been aborted)
    pollsAfterEnd = 0;
    schedulePoll(150);
  }
}

/** Telemetry `{"type":"exercise","exercise_id","state"}`: the exercise ended — show it and fetch the metrics. */
export function onExerciseMessage(msg) {
  const ex = state.exercise;
  if (!ex || String(msg.exercise_id) !== String(ex.id) || typeof msg.state !== 'string') return;
  if (ex.state !== msg.state) update({ exercise: { ...ex, state: msg.state } });
  pollsAfterEnd = 0;
  schedulePoll(150);
}

async function action(name) {
  const ex = state.exercise;
  const err = $('exercise-control-error');
  if (!state.session || !ex) return;
  busyAction = true;
  update({});
  showMsg(err, '');
  try {
    const res = await api.exerciseAction(state.session.id, ex.id, name);
    const inferred = { pause: 'paused', resume: 'running', stop: 'stopping' }[name];
    const next = res && typeof res === 'object' && res.state ? { ...ex, ...res } : { ...ex, state: inferred };
    update({ exercise: next });
    persist();
    pollsAfterEnd = 0;
    schedulePoll(name === 'stop' ? 300 : 1000);
  } catch (e) {
    showMsg(err, e.message);
    schedulePoll(300);
  } finally {
    busyAction = false;
    update({});
  }
}

export function initExercise(ctx) {
  $('param-pattern').addEventListener('change', () => { updateHints(); setFieldError('amplitude_mm', ''); });
  for (const id of ['param-limit-repetitions', 'param-limit-duration']) {
    $(id).addEventListener('change', () => { updateLimitFields(); updateHints(); });
  }
  for (const k of FIELDS) {
    const el = $(`param-${k}`);
    el.addEventListener('input', () => { setFieldError(k, ''); updateHints(); });
  }
  updateLimitFields();
  updateHints();

  $('exercise-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    if (submitting || !state.session) return;
    clearErrors();
    const { body, errors } = readForm();
    const keys = Object.keys(errors);
    if (keys.length) {
      for (const k of keys) setFieldError(k, errors[k]);
      $(`param-${keys[0]}`).focus();
      return;
    }
    submitting = true;
    update({});
    try {
      const ex = await api.startExercise(state.session.id, body);
      update({ exercise: { type: body.type, mode: body.mode, params: body.params, state: 'running', ...ex } });
      persist();
      ctx.onExerciseStarted?.();
      // Keep the live plot and Pause / Stop in view (the form may have been scrolled to reach Start).
      $('live-panel').scrollIntoView({ block: 'nearest' });
      watchExercise();
    } catch (e) {
      if (e.status === 422 || e.fieldErrors.length) showServerErrors(e);
      else showMsg($('exercise-error'), e.message); // 409 etc.
    } finally {
      submitting = false;
      update({});
    }
  });

  $('exercise-pause').addEventListener('click', () => action('pause'));
  $('exercise-resume').addEventListener('click', () => action('resume'));
  $('exercise-stop').addEventListener('click', () => action('stop'));
}

export function renderExercise(s) {
  const dev = selectedDevice();
  const supported = !dev || dev.model === 'assiston_arm';
  const unsup = $('exercise-unsupported');
  unsup.hidden = supported;
  if (!supported) unsup.textContent = `GH mobilisation needs an AssistOn-Arm (assiston_arm). The selected device is ${dev.model}.`;
  const ex = s.exercise;
  const active = exerciseActive(ex);
  const latched = s.deviceState === 'estop' || s.deviceState === 'fault';
  const live = s.conn.status === 'live'; // no motion without live feedback on screen
  $('exercise-fieldset').disabled = !s.session || active || !supported || submitting;
  const start = $('exercise-start');
  start.disabled = !s.session || active || !supported || submitting || latched || !live || s.homing;
  start.textContent = submitting ? 'Starting…'
    : !s.session ? 'Start a session first'
    : latched ? 'Reset the device first'
    : !live ? 'Waiting for live telemetry…'
    : s.homing ? 'Device returning to home pose…'
    : 'Start exercise';

  $('exercise-pause').disabled = busyAction || !ex || ex.state !== 'running';
  $('exercise-resume').disabled = busyAction || !ex || ex.state !== 'paused';
  $('exercise-stop').disabled = busyAction || !active;

  const es = $('exercise-state');
  es.textContent = ex ? `${ex.state || '—'}` : '—';
  es.dataset.state = ex ? ex.state || '' : '';
  es.dataset.exerciseId = ex ? String(ex.id) : '';
}
