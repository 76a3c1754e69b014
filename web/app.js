// exoarm therapist dashboard — entry module.
import * as api from './api.js';
import { state, update, subscribe, exerciseActive } from './store.js';
import { TelemetryClient } from './telemetry.js';
import { showMsg } from './format.js';
import { initLogin, resetLogin } from './views/login.js';
import { renderTopbar } from './views/topbar.js';
import { initPatients, loadPatients, renderPatients } from './views/patients.js';
import { initDevices, loadDevices, refreshDevice, renderDevices } from './views/devices.js';
import { initSession, renderSession, restoreSession, forget } from './views/session.js';
import { initExercise, renderExercise, watchExercise, stopWatching, onDeviceState, onExerciseMessage } from './views/exercise.js';
import { initSafety, renderSafety, showEvent, homingSamples, startHoming, endHoming } from './views/safety.js';
import { initLive, ensurePlot, pushSamples, setConnStatus, telemetryGap } from './views/live.js';
import { renderMetrics } from './views/metrics.js';

const $ = (id) => document.getElementById(id);
const CONTROL_ROLES = new Set(['therapist', 'admin']);

let authCheckPending = false;

const telemetry = new TelemetryClient({
  onStatus: ({ status, retryInS }) => {
    const wasLive = state.conn.status === 'live';
    update({ conn: { status, retryInS }, deviceStateLive: status === 'live' });
    setConnStatus(status);
    // (Re)connected: changes may have been missed while away — re-read the device.
    if (status === 'live' && !wasLive && state.deviceId) refreshDevice(state.deviceId);
  },
  onSamples: (samples) => { pushSamples(samples); homingSamples(samples); },
  onGap: () => telemetryGap(),
  onState: (devState) => {
    // Reset (by anyone): the device now drives back to its home pose while reported "idle".
    if (devState === 'idle' && (state.deviceState === 'estop' || state.deviceState === 'fault')) startHoming();
    const devices = state.devices.map((d) => (String(d.id) === String(state.deviceId) ? { ...d, state: devState } : d));
    update({ deviceState: devState, devices });
    onDeviceState(devState);
  },
  onEvent: (msg) => showEvent(msg),
  onExercise: (msg) => onExerciseMessage(msg),
  onDisconnect: () => checkAuth(),
});

/** After a dropped WebSocket, find out whether the login has expired (the upgrade hides a 401). */
async function checkAuth() {
  if (authCheckPending || !state.user) return;
  authCheckPending = true;
  try { await api.me({ allow401: false }); } catch { /* 401 → onUnauthorized */ } finally { authCheckPending = false; }
}

const ctx = {
  showError(msg) {
    $('global-error-text').textContent = msg;
    $('global-error').hidden = false;
  },
  selectDevice(id, { force = false } = {}) {
    id = id ? String(id) : '';
    if (state.session && !force) return; // the session's device is fixed
    if (id === state.deviceId && !force && telemetry.deviceId != null) return;
    const dev = state.devices.find((d) => String(d.id) === id);
    update({ deviceId: id, deviceState: dev ? dev.state : null, deviceStateLive: false });
    if (id) {
      telemetry.connect(id, 50);
      refreshDevice(id);
    } else {
      telemetry.stop();
    }
  },
  onDeviceState: (s) => onDeviceState(s),
  watchExercise,
  onLoggedIn: (user) => enterApp(user),
};

function showView(name) {
  document.body.dataset.view = name;
  $('boot-view').hidden = true;
  $('login-view').hidden = name !== 'login';
  $('app-view').hidden = name !== 'app';
}

function teardown() {
  telemetry.stop();
  endHoming();
  stopWatching();
  update({
    user: null, canControl: false, patients: [], patientId: '', devices: [], deviceId: '',
    deviceState: null, deviceStateLive: false, session: null, exercise: null, results: null,
  });
}

function showLogin(notice) {
  teardown();
  showView('login');
  resetLogin(notice);
}

async function enterApp(user) {
  const canControl = !!user && CONTROL_ROLES.has(user.role);
  document.body.dataset.readonly = String(!canControl);
  document.body.dataset.role = user && user.role ? user.role : '';
  update({ user, canControl });
  showView('app');
  ensurePlot();
  await Promise.all([loadPatients(ctx), loadDevices(ctx)]);
  if (state.user) await restoreSession(ctx);
}

function render(s) {
  if (document.body.dataset.view !== 'app') return;
  document.body.dataset.session = s.session ? 'open' : 'none';
  renderTopbar(s);
  renderPatients(s);
  renderDevices(s);
  renderSession(s);
  renderExercise(s);
  renderSafety(s);
  renderMetrics(s);
}

async function boot() {
  initLogin(ctx);
  initPatients(ctx);
  initDevices(ctx);
  initSession(ctx);
  initExercise(ctx);
  initSafety(ctx);
  initLive();
  subscribe(render);
  $('global-error-dismiss').addEventListener('click', () => { $('global-error').hidden = true; });
  $('logout-button').addEventListener('click', async () => {
    $('logout-button').disabled = true;
    try { await api.logout(); } catch { /* leave anyway */ }
    $('logout-button').disabled = false;
    forget();
    showLogin('');
  });

  // Any 401 after login: back to the login screen.
  api.onUnauthorized(() => {
    if (document.body.dataset.view !== 'app') return;
    const moving = exerciseActive(state.exercise) || ['running', 'paused', 'stopping'].includes(state.deviceState);
    showLogin('Your login has expired. Please log in again.' +
      (moving ? ' The device may still be moving: use the hardware emergency stop if needed.' : ''));
  });

  try {
    const user = await api.me();
    await enterApp(user);
  } catch (e) {
    showLogin(e.status === 401 ? '' : `Cannot check the login: ${e.message}`);
  }
}

boot().catch((e) => {
  console.error(e);
  showMsg($('boot-view'), `The dashboard failed to start: ${e.message}`);
});
