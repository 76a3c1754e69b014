// Therapy session: start (patient + device), close, and keeping the session's
// exercises (and their metrics) up to date.
import * as api from '../api.js';
import { state, update, exerciseActive, selectedPatient } from '../store.js';
import { showMsg } from '../format.js';
import { modelName } from './devices.js';

const $ = (id) => document.getElementById(id);
const STORE_KEY = 'exoarm.current';

/** Remember the open session across a page reload (tablets reload/sleep). */
export function persist() {
  try {
    if (state.session) {
      sessionStorage.setItem(STORE_KEY, JSON.stringify({
        sessionId: state.session.id, deviceId: state.deviceId, patientId: state.patientId,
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
    const patientId = String(s.patient_id ?? saved.patientId ?? '');
    let exercise = exs.find((e) => String(e.id) === String(saved.exerciseId)) || exs[exs.length - 1] || null;
    update({ session: s, patientId, results: { sessionId: s.id, exercises: exs }, exercise });
    if (deviceId) ctx.selectDevice(deviceId, { force: true });
    if (exerciseActive(exercise)) ctx.watchExercise();
  } catch (e) {
    if (e.status === 404) forget();
  }
}

/** GET the session; update the current exercise and the results. Returns the session or null. */
export async function refreshSession() {
  const cur = state.session;
  if (!cur) return null;
  const full = await api.getSession(cur.id);
  if (!state.session || String(state.session.id) !== String(cur.id)) return full;
  const exs = Array.isArray(full.exercises) ? full.exercises : [];
  const patch = { session: { ...cur, ...full }, results: { sessionId: cur.id, exercises: exs } };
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
    if (!state.patientId) { showMsg(err, 'Choose a patient first.'); return; }
    if (!state.deviceId) { showMsg(err, 'Choose a device first.'); return; }
    const btn = $('session-start');
    btn.disabled = true;
    showMsg(err, '');
    try {
      const s = await api.createSession(state.patientId, state.deviceId);
      update({ session: s, exercise: null, results: { sessionId: s.id, exercises: [] } });
      persist();
    } catch (e) {
      // 409: device in use — the problem's detail says by what.
      showMsg(err, e.message);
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
      await api.closeSession(state.session.id);
      update({ session: null, exercise: null });
      persist();
    } catch (e) {
      showMsg(err, e.message);
    } finally {
      btn.disabled = false;
    }
  });
}

export function renderSession(s) {
  const st = $('session-status');
  const dev = s.devices.find((d) => String(d.id) === String(s.deviceId));
  const p = selectedPatient();
  if (s.session) {
    // Patient and device panels are hidden while the session is open: name them here.
    const who = document.createElement('strong');
    who.textContent = p ? p.display_name : 'patient';
    const id = document.createElement('span');
    id.className = 'session-id';
    id.textContent = `session ${s.session.id}`;
    st.replaceChildren(who, ` on ${dev ? modelName(dev.model) : 'device'} ${s.deviceId}`, id);
    st.dataset.sessionId = String(s.session.id);
  } else {
    st.textContent = 'No session open. Choose a patient and a device, then start a session.';
    delete st.dataset.sessionId;
  }
  $('session-start').hidden = !!s.session;
  $('session-start').disabled = !s.patientId || !s.deviceId;
  $('session-close').hidden = !s.session;
  $('session-close').disabled = exerciseActive(s.exercise);
}
