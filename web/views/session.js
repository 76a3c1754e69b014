// Therapy session: start (patient + device), close, and keeping the session's exercises (and
// their metrics) up to date. The open session survives a reload (sessionStorage); an exercise
// under way or an arm held after a protective stop brings the live view back after a reload.
import * as api from '../api.js';
import { state, update, exerciseActive, sessionPatient, selectedDevice } from '../store.js';
import { showMsg, h } from '../format.js';
import { modelName, loadCatalog } from './devices.js';
import { rememberSession, loadHistory } from './patients.js';

const $ = (id) => document.getElementById(id);
const STORE_KEY = 'exoarm.current';
const STARTED_KEY = 'exoarm.started';      // exercises this browser's therapists started
const DEVICE_KEY = 'exoarm.lastDevice';    // the device each therapist used last on this tablet
const STARTED_KEPT = 20;

// localStorage, not sessionStorage: a new tab of the same browser shares the login cookie, and so
// the right to resume (the server binds an exercise to the login that started it).
function readLocal(key, dflt) {
  try { return JSON.parse(localStorage.getItem(key) || 'null') ?? dflt; } catch { return dflt; }
}
function writeLocal(key, value) {
  try { localStorage.setItem(key, JSON.stringify(value)); } catch { /* storage unavailable */ }
}

/** This therapist started exercise `exerciseId` here (so may resume it after a deadman stop). */
export function rememberStarted(exerciseId) {
  if (!state.user || exerciseId == null) return;
  const list = readLocal(STARTED_KEY, []).filter((x) => x && x.e !== String(exerciseId));
  list.push({ e: String(exerciseId), u: String(state.user.id) });
  writeLocal(STARTED_KEY, list.slice(-STARTED_KEPT));
}

export function startedHere(exerciseId, userId) {
  return readLocal(STARTED_KEY, []).some((x) => x && x.e === String(exerciseId) && x.u === String(userId));
}

export function rememberDevice(deviceId) {
  if (!state.user || !state.canControl || !deviceId) return;
  const all = readLocal(DEVICE_KEY, {});
  all[String(state.user.id)] = String(deviceId);
  writeLocal(DEVICE_KEY, all);
}

const lastDevice = (userId) => readLocal(DEVICE_KEY, {})[String(userId)] || '';

/** Remember the open session across a page reload (tablets reload/sleep). */
export function persist() {
  try {
    if (state.session) {
      sessionStorage.setItem(STORE_KEY, JSON.stringify({
        sessionId: state.session.id, deviceId: state.deviceId, patientId: state.session.patient_id,
        exerciseId: state.exercise ? state.exercise.id : null,
      }));
    } else {
      sessionStorage.removeItem(STORE_KEY);
    }
  } catch { /* storage unavailable */ }
}

export function forget() {
  try { sessionStorage.removeItem(STORE_KEY); } catch { /* ignore */ }
}

/** After login: re-attach to a session that was open before a reload. */
export async function restoreSession(ctx) {
  let saved = null;
  try { saved = JSON.parse(sessionStorage.getItem(STORE_KEY) || 'null'); } catch { saved = null; }
  if (!saved || !saved.sessionId) return;
  try {
    const s = await api.getSession(saved.sessionId);
    if (!s || (s.state && s.state !== 'open')) { forget(); return; }
    const exs = Array.isArray(s.exercises) ? s.exercises : [];
    const deviceId = String(s.device_id ?? saved.deviceId ?? '');
    const exercise = exs.find((e) => String(e.id) === String(saved.exerciseId)) || exs[exs.length - 1] || null;
    update({ session: s, patientId: String(s.patient_id ?? ''), results: { sessionId: s.id, exercises: exs, safety_events: s.safety_events || [] }, exercise });
    if (deviceId) ctx.selectDevice(deviceId, { force: true });
    if (exerciseActive(exercise)) ctx.watchExercise();
  } catch (e) {
    if (e.status === 404) forget();
  }
}

/**
 * After the session is restored (or without one): if this therapist's device has an exercise under
 * way or the arm held after a protective stop, show it live, with that exercise, and keep following
 * it; the protective-stop panel offers its actions. Nothing is resumed here. True if it did.
 */
export async function reattach(ctx) {
  if (!state.canControl || !state.user) return false;
  let id = state.deviceId || lastDevice(state.user.id);
  if (!id || !state.devices.some((d) => String(d.id) === String(id))) return false;
  let d;
  try { d = await api.getDevice(id); } catch { return false; }
  if (!d || (!d.exercise_id && !d.protective_stop)) return false;
  const sid = d.session_id && d.session_id !== '(opening)' ? String(d.session_id) : '';
  if (!state.session && sid) {
    // Another tab's or browser's session of this therapist (this tab's own was restored above).
    try {
      const s = await api.getSession(sid);
      const mine = !!s && (String(s.created_by) === String(state.user.id) || (d.exercise_id && startedHere(d.exercise_id, state.user.id)));
      if (mine && (!s.state || s.state === 'open')) {
        const exs = Array.isArray(s.exercises) ? s.exercises : [];
        update({ session: s, patientId: String(s.patient_id ?? ''), results: { sessionId: s.id, exercises: exs, safety_events: s.safety_events || [] } });
      }
    } catch { /* not readable: the device alone is shown */ }
  }
  const ours = !!sid && !!state.session && String(state.session.id) === sid;
  // A colleague's exercise on what was this therapist's device is not theirs to follow; a held
  // arm outside any session is everybody's business.
  if (!ours && !(d.protective_stop && !sid)) return false;
  if (ours && d.exercise_id) {
    const exs = state.results && Array.isArray(state.results.exercises) ? state.results.exercises : [];
    const ex = exs.find((e) => String(e.id) === String(d.exercise_id));
    if (ex) update({ exercise: ex });
  }
  if (String(state.deviceId) !== String(id)) ctx.selectDevice(String(id), { force: true });
  update({ protectiveStop: d.protective_stop || null });
  persist();
  ctx.go('live');
  if (exerciseActive(state.exercise)) ctx.watchExercise();
  return true;
}

/**
 * A read-only user (clinician) watching a device that is in a session sees that session: its
 * running exercise live, its summary. `detail` is the device's GET /devices/{id}.
 */
let observed = '';
export async function observeDeviceSession(detail, ctx) {
  if (state.canControl || !detail) return;
  const sid = detail.session_id && detail.session_id !== '(opening)' ? detail.session_id : '';
  const key = `${sid}|${detail.exercise_id || ''}`;
  if (key === observed) return;
  observed = key;
  if (!sid) return;
  try {
    const s = await api.getSession(sid);
    const exs = Array.isArray(s.exercises) ? s.exercises : [];
    const exercise = exs.find((e) => String(e.id) === String(detail.exercise_id)) || exs[exs.length - 1] || null;
    update({ session: s, patientId: String(s.patient_id ?? state.patientId), exercise, results: { sessionId: s.id, exercises: exs, safety_events: s.safety_events || [] } });
    if (exerciseActive(exercise)) ctx.watchExercise();
  } catch { observed = ''; }
}

/** GET the session; update the current exercise and the results. Returns the session or null. */
export async function refreshSession() {
  const cur = state.session;
  if (!cur) return null;
  const full = await api.getSession(cur.id);
  if (!state.session || String(state.session.id) !== String(cur.id)) return full;
  const exs = Array.isArray(full.exercises) ? full.exercises : [];
  const patch = {
    session: { ...cur, ...full },
    results: { sessionId: cur.id, exercises: exs, safety_events: full.safety_events || [], state: full.state, started_at: full.started_at },
  };
  if (state.exercise) {
    const e = exs.find((x) => String(x.id) === String(state.exercise.id));
    if (e) patch.exercise = { ...state.exercise, ...e };
  }
  if (full.state && full.state !== 'open') {
    patch.session = null;
    patch.exercise = null;
  }
  update(patch);
  persist();
  return full;
}

export function initSession(ctx) {
  $('session-start').addEventListener('click', async () => {
    const err = $('session-error');
    if (!state.patientId) { showMsg(err, 'Choose a patient first (Patients screen).'); return; }
    if (!state.deviceId) { showMsg(err, 'Choose a device first.'); return; }
    const btn = $('session-start');
    btn.disabled = true;
    showMsg(err, '');
    try {
      const s = await api.createSession(state.patientId, state.deviceId);
      update({ session: s, exercise: null, results: { sessionId: s.id, exercises: [], safety_events: [] } });
      loadCatalog(String(s.device_id)); // narrowed to this patient's prescription
      rememberSession(s);
      persist();
      loadHistory(String(s.patient_id));
      ctx.refreshDevices();
    } catch (e) {
      showMsg(err, e.message); // 409: device in use — the problem's detail says by what
    } finally {
      btn.disabled = false;
    }
  });

  $('session-close').addEventListener('click', async () => {
    const err = $('session-error');
    if (!state.session) return;
    const btn = $('session-close');
    btn.disabled = true;
    showMsg(err, '');
    try {
      const pid = state.session.patient_id;
      await api.closeSession(state.session.id);
      update({ session: null, exercise: null, results: state.results ? { ...state.results, state: 'closed' } : null });
      loadHistory(String(pid));
      persist();
      ctx.refreshDevices();
    } catch (e) {
      showMsg(err, e.message);
    } finally {
      btn.disabled = false;
    }
  });
}

export function renderSession(s) {
  const st = $('session-status');
  const dev = selectedDevice();
  const p = sessionPatient();
  if (s.session) {
    st.replaceChildren(h('strong', { text: p ? p.display_name : 'Patient' }),
      ` on ${dev ? modelName(dev.model) : 'device'} ${s.deviceId}`,
      h('span', { class: 'session-id', text: `session ${s.session.id} · open` }));
    st.dataset.sessionId = String(s.session.id);
  } else {
    st.replaceChildren(p ? h('strong', { text: p.display_name }) : 'No patient chosen',
      ' — ', dev ? `${modelName(dev.model)} ${dev.id}` : 'choose a device below',
      h('span', { class: 'session-id', text: 'No session open.' }));
    delete st.dataset.sessionId;
  }
  $('session-start').hidden = !!s.session;
  $('session-start').disabled = !s.patientId || !s.deviceId;
  $('session-close').hidden = !s.session;
  $('session-close').disabled = exerciseActive(s.exercise);
}
