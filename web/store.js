// Tiny observable store: views subscribe and re-render from the whole state.

export const SCREENS = ['patients', 'session', 'live', 'summary'];

export const state = {
  user: null,            // {id, username, role}
  canControl: false,     // therapist/admin: device control; clinician: read-only
  screen: 'patients',    // one of SCREENS
  patients: [],
  patientId: '',
  patientQuery: '',
  patientMode: 'view',   // view | create (the right-hand card of the patients screen)
  history: null,         // {patientId, sessions: [...], note}
  devices: [],
  deviceId: '',
  deviceDetail: null,    // GET /devices/{id} of the selected device (geometry, limits, force channels)
  deviceState: null,     // last known device state (idle|running|paused|stopping|estop|fault)
  deviceStateLive: false,// true while it comes from a live telemetry connection
  catalog: null,         // GET /devices/{id}/exercises of the selected device
  conn: { status: 'offline', retryInS: 0 }, // offline|connecting|live|stale|lost
  session: null,         // {id, state, patient_id, device_id, ...}
  exercise: null,        // the current/last exercise {id, type, mode, params, state, ...}
  results: null,         // {sessionId, exercises: [...], safety_events: [...]} from GET /sessions/{id}
  homing: false,         // after a reset: the device returns to its home pose (still "idle" on the API)
  protectiveStop: null,  // the selected device's protective stop: null | {kind, held, resumable, actions}
  phase: null,           // phase of the latest live sample (holding, lowering, homing, ...)
  setup: { type: '', mode: '' },
  dryRun: null,          // {key, status: running|done|error, result, series, tracked, truncated, error}
  summaryUnseen: false,  // an exercise ended since the summary was last shown
};

const listeners = new Set();
let queued = false;

export function subscribe(fn) { listeners.add(fn); return () => listeners.delete(fn); }

/** Shallow-merge `patch` into the state and notify subscribers (batched per microtask). */
export function update(patch) {
  Object.assign(state, patch);
  if (queued) return;
  queued = true;
  queueMicrotask(() => {
    queued = false;
    for (const fn of listeners) {
      try { fn(state); } catch (e) { console.error(e); }
    }
  });
}

export const selectedDevice = () => state.devices.find((d) => String(d.id) === String(state.deviceId)) || null;
export const selectedPatient = () => state.patients.find((p) => String(p.id) === String(state.patientId)) || null;
export const sessionPatient = () => {
  const id = state.session ? state.session.patient_id : state.patientId;
  return state.patients.find((p) => String(p.id) === String(id)) || null;
};

/** Exercise states that mean "still under way" (anything else, or an ended_at, means it ended). */
const ACTIVE = new Set(['pending', 'starting', 'running', 'paused', 'stopping']);
export function exerciseActive(ex) {
  if (!ex) return false;
  if (ex.ended_at) return false;
  return ACTIVE.has(ex.state);
}

/**
 * This therapist has the arm in use on the selected device: an exercise of their session under
 * way, or the arm held after a protective stop (or being lowered). Logging out or leaving the
 * page then stops the heartbeats, and the deadman holds the arm.
 */
export function armInUse(s = state) {
  if (!s.canControl || !s.deviceId) return false;
  if (s.protectiveStop || s.phase === 'lowering') return true;
  return !!s.session && exerciseActive(s.exercise);
}
