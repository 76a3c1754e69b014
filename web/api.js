// HTTP client for the exoarm v1 API: JSON in/out, RFC 9457 problem+json errors,
// and a single hook for "not authenticated any more" (401).

export const API = '/api/v1';

/** An HTTP error (status 0 = the server could not be reached). */
export class ApiError extends Error {
  constructor(status, problem) {
    const p = problem && typeof problem === 'object' ? problem : {};
    super(p.detail || p.title || (status ? `Request failed (HTTP ${status})` : 'Cannot reach the server'));
    this.name = 'ApiError';
    this.status = status;
    this.problem = p;
  }
  /** `[{field, message}]` from a validation problem (422), else []. */
  get fieldErrors() {
    return Array.isArray(this.problem.errors) ? this.problem.errors : [];
  }
}

let unauthorizedHandler = null;
/** Called (once per failing request) whenever an API call answers 401. */
export function onUnauthorized(fn) { unauthorizedHandler = fn; }

/**
 * @param {string} method
 * @param {string} path   below /api/v1, e.g. "/patients"
 * @param {object} [body] JSON body
 * @param {{allow401?: boolean, timeoutMs?: number}} [opts]
 *        allow401: do not call the 401 hook (login, the initial /auth/me probe)
 */
export async function request(method, path, body, opts = {}) {
  const { allow401 = false, timeoutMs = 10000 } = opts;
  const headers = { Accept: 'application/json, application/problem+json' };
  const init = { method, headers, credentials: 'same-origin', cache: 'no-store' };
  if (body !== undefined) {
    headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const ctrl = new AbortController();
  const timer = setTimeout(() => ctrl.abort(), timeoutMs);
  init.signal = ctrl.signal;
  let res;
  try {
    res = await fetch(API + path, init);
  } catch {
    throw new ApiError(0, { detail: ctrl.signal.aborted ? 'The server did not answer in time' : 'Cannot reach the server' });
  } finally {
    clearTimeout(timer);
  }
  let data = null;
  if (res.status !== 204) {
    const text = await res.text().catch(() => '');
    if (text) {
      const ct = res.headers.get('content-type') || '';
      if (ct.includes('json')) {
        try { data = JSON.parse(text); } catch { data = null; }
      } else if (!res.ok) {
        data = { detail: text.slice(0, 300) };
      }
    }
  }
  if (!res.ok) {
    const err = new ApiError(res.status, data);
    if (res.status === 401 && !allow401 && unauthorizedHandler) unauthorizedHandler(err);
    throw err;
  }
  return data;
}

const enc = encodeURIComponent;

// ---- auth ----
export const login = (username, password) =>
  request('POST', '/auth/login', { username, password }, { allow401: true });
export const logout = () => request('POST', '/auth/logout', undefined, { allow401: true });
/** The contract says "200 user"; accept both a bare user and `{"user": {...}}`. */
export const me = async (opts = { allow401: true }) => {
  const d = await request('GET', '/auth/me', undefined, opts);
  return d && d.user && typeof d.user === 'object' ? d.user : d;
};

// ---- patients ----
export const listPatients = () => request('GET', '/patients');
export const getPatient = (id) => request('GET', `/patients/${enc(id)}`);
export const createPatient = (p) => request('POST', '/patients', p);
/** Partial update (PATCH): absent fields are kept, null clears, `prescription` replaces the whole object. */
export const updatePatient = (id, p) => request('PATCH', `/patients/${enc(id)}`, p);
/** The patient's sessions, newest first, with exercise count, types and minutes. */
export const patientSessions = (id) => request('GET', `/patients/${enc(id)}/sessions`);

// ---- devices ----
export const listDevices = () => request('GET', '/devices');
export const getDevice = (id) => request('GET', `/devices/${enc(id)}`);
/** The device's exercise catalogue; with a patient, joint ranges narrowed to their prescription. */
export const deviceExercises = (id, patientId) =>
  request('GET', `/devices/${enc(id)}/exercises${patientId ? `?patient_id=${enc(patientId)}` : ''}`);
export const estop = (id) => request('POST', `/devices/${enc(id)}/estop`, undefined, { timeoutMs: 4000 });
export const resetDevice = (id) => request('POST', `/devices/${enc(id)}/reset`);
/** After a protective stop, the arm held: move it slowly (≤ 10°/s, ≤ 10 mm/s) to rest, then idle. */
export const lowerToRest = (id) => request('POST', `/devices/${enc(id)}/lower_to_rest`);
/** After a protective stop: drives off, the brakes hold the arm (a reset is needed after). */
export const releaseArm = (id) => request('POST', `/devices/${enc(id)}/release`);
export const rrp3Workspace = (geometry, gridN = 41) =>
  request('POST', '/kinematics/rrp3/workspace', { theta_rad: 0, grid_n: gridN, ...(geometry ? { geometry } : {}) });

// ---- sessions and exercises ----
export const createSession = (patientId, deviceId) =>
  request('POST', '/sessions', { patient_id: patientId, device_id: deviceId });
export const getSession = (id) => request('GET', `/sessions/${enc(id)}`);
export const closeSession = (id) => request('POST', `/sessions/${enc(id)}/close`);
export const startExercise = (sid, ex) => request('POST', `/sessions/${enc(sid)}/exercises`, ex);
export const exerciseAction = (sid, eid, action) =>
  request('POST', `/sessions/${enc(sid)}/exercises/${enc(eid)}/${action}`);
export const telemetryCsvUrl = (sid, eid) =>
  `${API}/sessions/${enc(sid)}/exercises/${enc(eid)}/telemetry.csv`;

// ---- headless simulation (dry run) ----
export const simulate = (body) => request('POST', '/simulations', body, { timeoutMs: 60000 });

/**
 * Streams a simulation's telemetry CSV and keeps one row every `everyS` seconds:
 * `{columns: [...], rows: [[t_s, ...numbers]]}` (text columns such as `phase` become NaN).
 */
export async function simulationSeries(id, everyS = 0.02) {
  const res = await fetch(`${API}/simulations/${enc(id)}/telemetry.csv`, { credentials: 'same-origin', cache: 'no-store' });
  if (!res.ok) {
    if (res.status === 401 && unauthorizedHandler) unauthorizedHandler(new ApiError(401, null));
    throw new ApiError(res.status, { detail: `Could not read the dry run's telemetry (HTTP ${res.status})` });
  }
  const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
  let columns = null;
  const rows = [];
  let rest = '';
  let next = -Infinity;
  const take = (line) => {
    if (!line) return;
    if (!columns) { columns = line.split(','); return; }
    const comma = line.indexOf(',');
    const t = Number(comma < 0 ? line : line.slice(0, comma));
    if (!(t + 1e-9 >= next)) return;
    next = t + everyS;
    rows.push(line.split(',').map(Number));
  };
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    const text = rest + value;
    const lines = text.split('\n');
    rest = lines.pop();
    for (const l of lines) take(l.trim());
  }
  take(rest.trim());
  return { columns: columns || [], rows };
}

/** Same-origin WebSocket URL (ws: or wss: from the page's own scheme). */
export function telemetryWsUrl(deviceId, rateHz = 50) {
  const scheme = location.protocol === 'https:' ? 'wss:' : 'ws:';
  return `${scheme}//${location.host}${API}/devices/${enc(deviceId)}/telemetry?rate_hz=${rateHz}`;
}
