// exoarm therapist dashboard — entry module: login gating, screens, telemetry wiring, rendering.
import * as api from './api.js';
import { state, update, subscribe, exerciseActive, armInUse, SCREENS } from './store.js';
import { TelemetryClient } from './telemetry.js';
import { showMsg } from './format.js';
import { initLogin, resetLogin } from './views/login.js';
import { renderTopbar } from './views/topbar.js';
import { initPatients, loadPatients, loadHistory, renderPatients } from './views/patients.js';
import { initDevices, loadDevices, loadCatalog, refreshDevice, renderDevices } from './views/devices.js';
import {
  initSession, renderSession, restoreSession, refreshSession, forget, observeDeviceSession, reattach, rememberDevice,
} from './views/session.js';
import { initExercise, renderExercise, watchExercise, stopWatching, onDeviceState, onExerciseMessage } from './views/exercise.js';
import { initDryRun, renderDryRun } from './views/dryrun.js';
import { initSafety, renderSafety, showEvent, homingSamples, startHoming, endHoming } from './views/safety.js';
import { initLive, pushSamples, setConnStatus, telemetryGap, configureDevice, configureTracking, setVisible } from './views/live.js';
import { renderSummary } from './views/summary.js';

const $ = (id) => document.getElementById(id);
const CONTROL_ROLES = new Set(['therapist', 'admin']);
const AUTH_CHECK_MS = 60000;
const LOGOUT_CONFIRM_S = 10;
const CONFIRM_GUARD_MS = 600; // as the reset: a double tap on "Log out" does not confirm it

let authCheckPending = false;
let expiredUser = null; // the user whose login expired: the same user logging in again resumes

const telemetry = new TelemetryClient({
  onStatus: ({ status, retryInS }) => {
    const wasLive = state.conn.status === 'live';
    update({ conn: { status, retryInS }, deviceStateLive: status === 'live' });
    setConnStatus(status);
    // (Re)connected: changes may have been missed while away — re-read the device and session.
    if (status === 'live' && !wasLive && state.deviceId) {
      refreshDevice(state.deviceId);
      if (state.session) refreshSession().catch(() => {});
    }
  },
  onSamples: (samples) => {
    pushSamples(samples);
    homingSamples(samples);
    // The phase tells holding / lowering / homing; the store only hears of changes (50 samples/s).
    const last = samples[samples.length - 1];
    const phase = last && typeof last.phase === 'string' ? last.phase : null;
    if (phase !== state.phase) update({ phase });
  },
  onGap: () => telemetryGap(),
  onState: (devState) => {
    // Reset (by anyone): the device now drives back to its home pose while reported "idle".
    if (devState === 'idle' && (state.deviceState === 'estop' || state.deviceState === 'fault')) startHoming();
    const devices = state.devices.map((d) => (String(d.id) === String(state.deviceId) ? { ...d, state: devState } : d));
    update({ deviceState: devState, devices });
    onDeviceState(devState);
    if (!state.canControl && state.deviceId) refreshDevice(state.deviceId); // which session / exercise now
  },
  onEvent: (msg) => showEvent(msg),
  onExercise: (msg) => onExerciseMessage(msg),
  onProtectiveStop: (stop) => {
    update({ protectiveStop: stop });
    // Which exercise is held (kept during a deadman hold) and its session: from the device.
    if (state.deviceId) refreshDevice(state.deviceId);
  },
  onDisconnect: () => checkAuth(),
  beats: () => state.canControl, // only an operator's heartbeats feed the deadman
});

/** Find out whether the login has expired (a WebSocket upgrade cannot report a 401). */
async function checkAuth() {
  if (authCheckPending || !state.user || document.body.dataset.view !== 'app') return;
  authCheckPending = true;
  try { await api.me({ allow401: false }); } catch { /* 401 → onUnauthorized */ } finally { authCheckPending = false; }
}

function go(screen) {
  if (!SCREENS.includes(screen)) screen = 'patients';
  const patch = { screen };
  if (screen === 'summary') patch.summaryUnseen = false;
  update(patch);
  if (location.hash !== `#${screen}`) history.replaceState(null, '', `#${screen}`);
  window.scrollTo(0, 0);
}

const ctx = {
  showError(msg) {
    $('global-error-text').textContent = msg;
    $('global-error').hidden = false;
  },
  go,
  selectDevice(id, { force = false } = {}) {
    id = id ? String(id) : '';
    if (state.session && !force && state.canControl) return; // the session's device is fixed
    if (state.session && !state.canControl) update({ session: null, exercise: null, results: null }); // stop watching it
    if (id === state.deviceId && !force && telemetry.deviceId != null) return;
    const dev = state.devices.find((d) => String(d.id) === id);
    update({
      deviceId: id, deviceState: dev ? dev.state : null, deviceStateLive: false, deviceDetail: null, catalog: null, dryRun: null,
      protectiveStop: dev ? dev.protective_stop || null : null, phase: null,
    });
    rememberDevice(id);
    if (id) {
      telemetry.connect(id, 50);
      refreshDevice(id);
      loadCatalog(id);
    } else {
      telemetry.stop();
    }
  },
  refreshDevices: () => loadDevices(ctx),
  onDeviceState: (s) => onDeviceState(s),
  watchExercise,
  onSetupChanged() {
    if (!exerciseActive(state.exercise)) configureTracking(null);
    update({});
  },
  onExerciseStarted(exercise) {
    configureTracking(exercise);
    configureDevice();
    go('live');
  },
  onExerciseEnded(ex, hasMetrics) {
    if (hasMetrics) configureTracking(ex, ex.metrics);
    configureDevice();
    if (!hasMetrics) return;
    if (state.screen === 'live' && (ex.state === 'completed' || ex.state === 'stopped')) go('summary');
    else if (state.screen !== 'summary') update({ summaryUnseen: true });
  },
  async showSessionSummary(id) {
    try {
      const s = await api.getSession(id);
      update({ results: { sessionId: s.id, exercises: s.exercises || [], safety_events: s.safety_events || [], state: s.state, started_at: s.started_at } });
      go('summary');
    } catch (e) {
      if (e.status !== 401) ctx.showError(`Could not load session ${id}: ${e.message}`);
    }
  },
  /** A held exercise resumed (protective-stop panel): follow it live again. */
  onResumed() {
    go('live');
    watchExercise();
  },
  onLoggedIn: (user) => {
    if (expiredUser && user && String(user.id) === String(expiredUser.id)) resumeApp(user);
    else { teardown(); enterApp(user); }
  },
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
  expiredUser = null;
  update({
    user: null, canControl: false, patients: [], patientId: '', history: null, devices: [], deviceId: '',
    deviceDetail: null, catalog: null, deviceState: null, deviceStateLive: false, session: null, exercise: null,
    results: null, dryRun: null, summaryUnseen: false, protectiveStop: null, phase: null,
  });
}

function setUser(user) {
  const canControl = !!user && CONTROL_ROLES.has(user.role);
  document.body.dataset.readonly = String(!canControl);
  document.body.dataset.role = user && user.role ? user.role : '';
  update({ user, canControl });
}

async function enterApp(user) {
  setUser(user);
  const fromHash = location.hash.replace('#', '');
  update({ screen: SCREENS.includes(fromHash) ? fromHash : 'patients' });
  showView('app');
  await Promise.all([loadPatients(ctx), loadDevices(ctx)]);
  if (state.user) await restoreSession(ctx);
  // A reload during an exercise (or with the arm held): straight back to it, live.
  if (state.user) await reattach(ctx);
  if (!state.deviceId && state.devices.length === 1) ctx.selectDevice(String(state.devices[0].id));
  if (state.patientId) loadHistory(state.patientId);
}

/** The same user logged in again after an expiry: everything on the page is as it was. */
async function resumeApp(user) {
  expiredUser = null;
  setUser(user);
  showView('app');
  if (state.deviceId) telemetry.connect(state.deviceId, 50);
  await Promise.all([loadPatients(ctx), loadDevices(ctx)]);
  if (state.session) { refreshSession().catch(() => {}); if (exerciseActive(state.exercise)) watchExercise(); }
}

/** Login expired: the login screen over the page, which keeps its state for the same user. */
function expired() {
  if (document.body.dataset.view !== 'app') return;
  expiredUser = state.user;
  const moving = exerciseActive(state.exercise) || ['running', 'paused', 'stopping'].includes(state.deviceState);
  telemetry.stop();
  stopWatching();
  showView('login');
  if (state.user) $('login-username').value = state.user.username;
  resetLogin('Your login has expired. Log in again to carry on where you were.' +
    (moving ? ' The device may still be moving: use the hardware emergency stop if needed.' : ''));
}

let deviceKey = '';
let lastScreen = '';

// ---- log out: a deliberate second step while the arm is in use ----
let logoutArmedAt = 0;
let logoutTimer = null;

function logoutWarning() {
  if (state.phase === 'lowering') return 'The arm is being lowered to rest; that carries on after you log out.';
  if (state.protectiveStop) {
    return 'The arm is held after a protective stop. It stays held with power on after you log out, until someone lowers it to rest or releases it.';
  }
  return "An exercise is running. Logging out ends this tablet's heartbeat: within half a second the device stops the exercise " +
    'and holds the arm with power on (the deadman). After logging in again it cannot be resumed, only lowered to rest or released.';
}

function disarmLogout() {
  clearTimeout(logoutTimer);
  logoutTimer = null;
  $('logout-confirm').hidden = true;
}

function armLogout() {
  logoutArmedAt = performance.now();
  $('logout-confirm-text').textContent = logoutWarning();
  $('logout-confirm').hidden = false;
  $('logout-confirm-button').disabled = true;
  setTimeout(() => { $('logout-confirm-button').disabled = false; }, CONFIRM_GUARD_MS);
  clearTimeout(logoutTimer);
  logoutTimer = setTimeout(disarmLogout, LOGOUT_CONFIRM_S * 1000);
  $('logout-cancel-button').focus();
}

async function logout() {
  disarmLogout();
  $('logout-button').disabled = true;
  try { await api.logout(); } catch { /* leave anyway */ }
  $('logout-button').disabled = false;
  forget();
  teardown();
  showView('login');
  resetLogin('');
}

/** Leaving the page while an exercise runs stops the heartbeats: the deadman holds the arm. */
function warnBeforeUnload(ev) {
  if (document.body.dataset.view !== 'app' || !state.canControl || !state.session) return;
  if (!exerciseActive(state.exercise) || state.protectiveStop) return; // held already: nothing changes
  ev.preventDefault();
  ev.returnValue = ''; // older Chromium needs it set
}

function render(s) {
  if (document.body.dataset.view !== 'app') return;
  document.body.dataset.session = s.session ? 'open' : 'none';
  document.body.dataset.screen = s.screen;
  for (const name of SCREENS) $(`screen-${name}`).hidden = name !== s.screen;
  if (s.screen !== lastScreen) { lastScreen = s.screen; setVisible(s.screen === 'live'); }
  const dk = JSON.stringify([s.deviceId, s.deviceDetail && s.deviceDetail.id, s.session && s.session.patient_id]);
  if (dk !== deviceKey) { deviceKey = dk; configureDevice(); } else configureTracking();
  if (!s.canControl && s.deviceDetail) observeDeviceSession(s.deviceDetail, ctx);
  renderTopbar(s);
  renderPatients(s);
  renderDevices(s);
  renderSession(s);
  renderExercise(s);
  renderDryRun(s);
  renderSafety(s);
  renderSummary(s);
}

async function boot() {
  initLogin(ctx);
  initPatients(ctx);
  initDevices(ctx);
  initSession(ctx);
  initExercise(ctx);
  initDryRun(ctx);
  initSafety(ctx);
  initLive();
  subscribe(render);
  for (const b of document.querySelectorAll('.tab')) b.addEventListener('click', () => go(b.dataset.screen));
  window.addEventListener('hashchange', () => { if (state.user) go(location.hash.replace('#', '')); });
  $('global-error-dismiss').addEventListener('click', () => { $('global-error').hidden = true; });
  $('logout-button').addEventListener('click', () => {
    if (!armInUse()) { logout(); return; }
    if ($('logout-confirm').hidden) armLogout();
  });
  $('logout-confirm-button').addEventListener('click', () => {
    if (performance.now() - logoutArmedAt >= CONFIRM_GUARD_MS) logout();
  });
  $('logout-cancel-button').addEventListener('click', disarmLogout);
  window.addEventListener('beforeunload', warnBeforeUnload);
  api.onUnauthorized(expired);
  setInterval(checkAuth, AUTH_CHECK_MS);
  document.addEventListener('visibilitychange', () => { if (document.visibilityState === 'visible') checkAuth(); });

  try {
    const user = await api.me();
    await enterApp(user);
  } catch (e) {
    showView('login');
    resetLogin(e.status === 401 ? '' : `Cannot check the login: ${e.message}`);
  }
}

boot().catch((e) => {
  console.error(e);
  showMsg($('boot-view'), `The dashboard failed to start: ${e.message}`);
});
