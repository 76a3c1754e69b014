// Tiny observable store: views subscribe and re-render from the whole state.

export const state = {
  user: null,            // {id, username, role}
  canControl: false,     // therapist/admin: device control; clinician: read-only
  patients: [],
  patientId: '',
  devices: [],
  deviceId: '',
  deviceState: null,     // last known device state (idle|running|paused|stopping|estop|fault)
  deviceStateLive: false,// true while it comes from a live telemetry connection
  conn: { status: 'offline', retryInS: 0 }, // offline|connecting|live|stale|lost
  session: null,         // {id, state, patient_id?, device_id?, exercises?}
  exercise: null,        // the current/last exercise {id, state, ...}
  results: null,         // {sessionId, exercises: [...]} from GET /sessions/{id}
  homing: false,         // after a reset: the device returns to its home pose (still "idle" on the API)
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

/** Exercise states that mean "still under way" (anything else, or an ended_at, means it ended). */
const ACTIVE = new Set(['pending', 'starting', 'running', 'paused', 'stopping']);
export function exerciseActive(ex) {
  if (!ex) return false;
  if (ex.ended_at) return false;
  return ACTIVE.has(ex.state);
}
