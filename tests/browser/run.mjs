// Browser tests of the exoarm dashboard: headless Chromium (Debian's /usr/bin/chromium) driven by
// playwright-core against a running server.
//
//   node tests/browser/run.mjs --base-url http://127.0.0.1:PORT
//
// Credentials come from the environment: EXOARM_THERAPIST_USER / EXOARM_THERAPIST_PASSWORD and
// EXOARM_CLINICIAN_USER / EXOARM_CLINICIAN_PASSWORD. Screenshots go to EXOARM_SCREENSHOT_DIR
// (default: target/browser-screenshots of the repository). With EXOARM_HARNESS=1 (the Rust test
// `cargo test -p exoarm-tests --test browser`) the script asks its parent to stop the server by
// printing `@@exoarm:stop-server` and waits for a line `stopped` on stdin; without it that test is
// skipped. Exits 0 only if every test passed; the last line is "N passed, N failed[, N skipped]".

import { chromium } from 'playwright-core';
import { mkdirSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import readline from 'node:readline';

const here = path.dirname(fileURLToPath(import.meta.url));
const arg = (name, dflt) => {
  const i = process.argv.indexOf(name);
  return i > 0 && process.argv[i + 1] ? process.argv[i + 1] : dflt;
};
const BASE = arg('--base-url', process.env.EXOARM_BASE_URL || 'http://127.0.0.1:8080').replace(/\/$/, '');
const ORIGIN = new URL(BASE).origin;
const SHOTS = process.env.EXOARM_SCREENSHOT_DIR || path.resolve(here, '../../target/browser-screenshots');
const THERAPIST = [process.env.EXOARM_THERAPIST_USER || 'therapist', process.env.EXOARM_THERAPIST_PASSWORD || ''];
const CLINICIAN = [process.env.EXOARM_CLINICIAN_USER || 'clinician', process.env.EXOARM_CLINICIAN_PASSWORD || ''];
const HARNESS = process.env.EXOARM_HARNESS === '1';
const DEVICE = 'assiston-arm-1';
const PAGE_WEIGHT_LIMIT = 300 * 1024;
const TABLET = { width: 1024, height: 768 };

mkdirSync(SHOTS, { recursive: true });

const results = [];
let blocked = null; // after a failed step of the main flow, the steps that depend on it are not run
const shots = [];
const facts = {};

function log(line) { process.stdout.write(`${line}\n`); }

async function step(name, fn, { flow = true } = {}) {
  if (flow && blocked) {
    results.push({ name, ok: false, skipped: false });
    log(`not ok - ${name}: not run (an earlier step failed: ${blocked})`);
    return;
  }
  const t0 = Date.now();
  try {
    await fn();
    results.push({ name, ok: true });
    log(`ok - ${name} (${Date.now() - t0} ms)`);
  } catch (e) {
    results.push({ name, ok: false });
    log(`not ok - ${name}: ${e && e.stack ? e.stack.split('\n').slice(0, 3).join(' | ') : e}`);
    if (flow) blocked = name;
    for (const p of pages) {
      try { await p.screenshot({ path: path.join(SHOTS, `FAILED-${slug(name)}-${pages.indexOf(p)}.png`) }); } catch { /* closed */ }
    }
  }
}

function skip(name, why) {
  results.push({ name, ok: true, skipped: true });
  log(`skip - ${name}: ${why}`);
}

const slug = (s) => s.toLowerCase().replace(/[^a-z0-9]+/g, '-').replace(/^-|-$/g, '').slice(0, 60);
function assert(cond, msg) { if (!cond) throw new Error(msg); }
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function shot(page, name, opts = {}) {
  const file = `${name}.png`;
  await page.screenshot({ path: path.join(SHOTS, file), ...opts });
  shots.push(file);
}

/** Poll `fn` until it returns a truthy value (returned) or time runs out. */
async function until(fn, timeoutMs, what) {
  const end = Date.now() + timeoutMs;
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out after ${timeoutMs} ms waiting for ${what}`);
    await sleep(20);
  }
}

const pages = [];

// ---- the harness on stdin ----
let stdinLines = null;
function nextStdinLine() {
  if (!stdinLines) {
    stdinLines = [];
    const waiting = [];
    stdinLines.waiting = waiting;
    readline.createInterface({ input: process.stdin }).on('line', (l) => {
      const w = waiting.shift();
      if (w) w(l); else stdinLines.push(l);
    });
  }
  if (stdinLines.length) return Promise.resolve(stdinLines.shift());
  return new Promise((r) => stdinLines.waiting.push(r));
}

const browser = await chromium.launch({
  executablePath: process.env.EXOARM_CHROMIUM || '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});

const requests = [];   // every URL any page asked for
const assets = new Map(); // static files (not /api) → bytes

function watch(page) {
  pages.push(page);
  page.on('request', (r) => requests.push(r.url()));
  page.on('websocket', (ws) => requests.push(ws.url()));
  page.on('pageerror', (e) => log(`# page error: ${e.message}`));
  page.on('response', async (res) => {
    const u = new URL(res.url());
    if (u.origin !== ORIGIN || u.pathname.startsWith('/api/') || res.status() >= 300) return;
    try { assets.set(u.pathname, (await res.body()).length); } catch { /* gone */ }
  });
}

async function newTablet() {
  const context = await browser.newContext({ viewport: TABLET, hasTouch: true, deviceScaleFactor: 1 });
  const page = await context.newPage();
  page.setDefaultTimeout(10000);
  watch(page);
  return { context, page };
}

async function login(page, [user, password]) {
  await page.goto(`${BASE}/`);
  await page.waitForSelector('#login-view:not([hidden])');
  await page.fill('#login-username', user);
  await page.fill('#login-password', password);
  await page.click('#login-submit');
  await page.waitForSelector('#app-view:not([hidden])');
}

async function api(context, method, p) {
  const r = await context.request.fetch(`${BASE}/api/v1${p}`, { method, failOnStatusCode: false });
  let body = null;
  try { body = await r.json(); } catch { /* none */ }
  return { status: r.status(), body };
}

const deviceState = async (context) => (await api(context, 'GET', `/devices/${DEVICE}`)).body?.state;

async function goScreen(page, name) {
  await page.click(`[data-testid="tab-${name}"]`);
  await page.waitForSelector(`#screen-${name}:not([hidden])`);
}

/** Numbers of a visible element's box, or null. */
const box = (page, sel) => page.locator(sel).first().boundingBox();

async function layoutProblems(page) {
  return page.evaluate(() => {
    const problems = [];
    const doc = document.documentElement;
    if (doc.scrollWidth > doc.clientWidth + 1) problems.push(`horizontal scroll: ${doc.scrollWidth} > ${doc.clientWidth}`);
    const visible = (el) => {
      if (el.closest('[hidden]')) return false;
      const r = el.getBoundingClientRect();
      const cs = getComputedStyle(el);
      return r.width > 0 && r.height > 0 && cs.visibility !== 'hidden' && cs.display !== 'none';
    };
    const targets = document.querySelectorAll('button, select, textarea, a[href], summary, .seg, input:not([type=radio]):not([type=checkbox]):not([type=hidden])');
    for (const el of targets) {
      if (!visible(el)) continue;
      if (el.closest('details:not([open])') && el.tagName !== 'SUMMARY') continue;
      const r = el.getBoundingClientRect();
      if (r.height < 44 || r.width < 44) problems.push(`small touch target ${el.tagName.toLowerCase()}#${el.id || el.dataset.testid || el.className} ${Math.round(r.width)}×${Math.round(r.height)}`);
    }
    return problems;
  });
}

// ======================= the therapist's flow =======================
const T = await newTablet();
const page = T.page;
let sessionId = null;

await step('the login screen loads without errors or requests to other hosts', async () => {
  await page.goto(`${BASE}/`);
  await page.waitForSelector('#login-view:not([hidden])');
  await page.waitForLoadState('networkidle');
  await shot(page, '01-login');
});

await step('the therapist logs in and sees the patients screen', async () => {
  await login(page, THERAPIST);
  await page.waitForSelector('#screen-patients:not([hidden])');
  await page.waitForFunction(() => document.getElementById('current-role').textContent === 'therapist');
  assert(await page.isVisible('#estop-button'), 'the E-STOP is visible');
  await shot(page, '02-patients');
});

const PATIENT = `Browser Patient ${Date.now() % 100000}`;
await step('a patient is created with affected side and anthropometrics, and found by search', async () => {
  await page.tap('[data-testid="patient-new"]');
  await page.fill('#pf-display_name', PATIENT);
  await page.tap('label.seg:has([data-testid="pf-side-right"])');
  await page.fill('#pf-birth_year', '1958');
  await page.selectOption('#pf-sex', 'female');
  await page.fill('#pf-height_m', '1680');
  await page.fill('#pf-mass_kg', '72');
  await page.fill('#pf-upper_arm_length_m', '310');
  await page.fill('#pf-forearm_length_m', '250');
  await page.tap('[data-testid="patient-create-submit"]');
  await page.waitForSelector(`[data-testid="patient-item"][aria-pressed="true"]:has-text("${PATIENT}")`);
  const facts0 = await page.textContent('#patient-facts');
  assert(facts0.includes('310 mm') && facts0.includes('1680 mm') && facts0.includes('right'), `facts shown: ${facts0}`);
  await page.fill('#patient-search', 'no such patient zz');
  await page.waitForSelector('#patient-list-empty:not([hidden])');
  await page.fill('#patient-search', PATIENT.slice(0, 12).toLowerCase());
  await page.waitForSelector(`[data-testid="patient-item"]:has-text("${PATIENT}")`);
  await shot(page, '03-patient-created');
});

const ELBOW_RX = 'elbow_flexion_extension';
await step('the patient is edited: an elbow prescription in degrees is saved; min > max shows the server\'s message beside the field', async () => {
  const patients = (await api(T.context, 'GET', '/patients')).body || [];
  const created = patients.find((p) => p.display_name === PATIENT);
  assert(created, 'the patient is listed by the API');
  await page.tap('[data-testid="patient-edit"]');
  await page.waitForSelector('#patient-form:not([hidden]) #pf-prescription:not([hidden])');
  assert(await page.inputValue('#pf-height_m') === '1680', 'the form shows the stored height in mm');
  assert(await page.inputValue('#pf-upper_arm_length_m') === '310', 'the form shows the stored upper arm in mm');
  await page.fill('#pf-mass_kg', '74');
  // Invalid first: the server refuses min > max and names the field.
  await page.fill(`[data-testid="rx-${ELBOW_RX}-min"]`, '120');
  await page.fill(`[data-testid="rx-${ELBOW_RX}-max"]`, '30');
  await page.tap('#patient-form-submit');
  const msg = await page.waitForSelector(`[data-testid="rx-error-${ELBOW_RX}-max"]:not([hidden])`);
  const text = await msg.textContent();
  assert(/greater than the minimum/.test(text), `message beside the elbow maximum: ${text}`);
  const sameRow = await page.evaluate((m) => document.querySelector(`[data-testid="rx-error-${m}-max"]`).closest('.rx-row')
    .contains(document.querySelector(`[data-testid="rx-${m}-max"]`)), ELBOW_RX);
  assert(sameRow, 'the message sits in the elbow row');
  assert(await page.getAttribute(`[data-testid="rx-${ELBOW_RX}-max"]`, 'aria-invalid') === 'true', 'the input is marked invalid');
  const unchanged = (await api(T.context, 'GET', `/patients/${created.id}`)).body;
  assert(unchanged.mass_kg === 72 && JSON.stringify(unchanged.prescription) === '{}', `nothing saved: ${JSON.stringify(unchanged)}`);
  await page.locator('#pf-prescription').scrollIntoViewIfNeeded();
  await shot(page, '03b-prescription-invalid');
  // Wide enough for the elbow exercise later in the flow (60°..90°).
  await page.fill(`[data-testid="rx-${ELBOW_RX}-min"]`, '20');
  await page.fill(`[data-testid="rx-${ELBOW_RX}-max"]`, '130');
  await page.tap('#patient-form-submit');
  await page.waitForSelector('#patient-detail:not([hidden])');
  await page.waitForSelector(`[data-testid="rx-${ELBOW_RX}"]`);
  const shown = await page.textContent(`[data-testid="rx-${ELBOW_RX}"]`);
  assert(shown === '20° to 130°', `prescription shown: ${shown}`);
  assert((await page.textContent('#patient-facts')).includes('74 kg'), 'the new mass is shown');
  const saved = (await api(T.context, 'GET', `/patients/${created.id}`)).body;
  const lim = saved.prescription && saved.prescription[ELBOW_RX];
  assert(lim && Math.abs(lim.min_rad - 20 * Math.PI / 180) < 1e-9 && Math.abs(lim.max_rad - 130 * Math.PI / 180) < 1e-9, `stored in rad: ${JSON.stringify(saved.prescription)}`);
  assert(saved.mass_kg === 74 && saved.height_m === 1.68, `anthropometrics: ${JSON.stringify(saved)}`);
  await shot(page, '03c-patient-edited');
});

await step(`a session starts on ${DEVICE}; the device shows model, state, actuated and measured DoFs`, async () => {
  await page.tap('[data-testid="patient-use"]');
  await page.waitForSelector('#screen-session:not([hidden])');
  await page.tap(`[data-device-id="${DEVICE}"]`);
  await page.waitForSelector(`[data-device-id="${DEVICE}"][aria-pressed="true"]`);
  const item = await page.textContent(`[data-device-id="${DEVICE}"]`);
  assert(item.includes('AssistOn-Arm') && /idle/.test(item), `device item: ${item}`);
  assert(await page.locator('#dof-rows tr[data-kind="actuated"]').count() > 0, 'actuated DoFs listed');
  assert(await page.locator('#dof-rows tr[data-kind="measured"]').count() > 0, 'measured DoFs listed');
  await page.tap('[data-testid="session-start"]');
  await page.waitForSelector('#session-status[data-session-id]');
  sessionId = await page.getAttribute('#session-status', 'data-session-id');
  await page.waitForSelector('#connection-status[data-state="live"]');
  await shot(page, '04-session', { fullPage: true });
});

async function pickExercise(type, mode) {
  await page.selectOption('#type-picker', type);
  await page.tap(`[data-testid="mode-${mode}"]`);
  await page.waitForSelector(`[data-testid="mode-${mode}"][aria-checked="true"]`);
}

await step('exercise setup offers only what the device runs (catalogue), with units in mm and degrees', async () => {
  const types = await page.$$eval('#type-picker option', (os) => os.map((o) => o.value));
  assert(types.includes('gh_mobilisation') && types.includes('elbow_flexion_extension'), `types: ${types}`);
  await pickExercise('pronation_supination', 'active');
  const modes = await page.$$eval('#mode-picker [data-value]', (bs) => bs.map((b) => b.dataset.value));
  assert(modes.length === 1 && modes[0] === 'active', `pronation modes on AssistOn-Arm: ${modes}`);
  assert((await page.textContent('#mode-unavailable')).includes('measured'), 'the reason for the missing modes is shown');
  await pickExercise('gh_mobilisation', 'passive');
  const label = await page.textContent('label[for="param-amplitude_m"]');
  assert(label.includes('(mm)') && label.includes('1–30 mm'), `amplitude label: ${label}`);
});

await step('presets: built-ins scale the amplitude to its range; a saved preset comes back on this tablet', async () => {
  await page.selectOption('#preset-picker', 'b:gentle');
  const gentle = Number(await page.inputValue('#param-amplitude_m'));
  await page.selectOption('#preset-picker', 'b:challenging');
  const challenging = Number(await page.inputValue('#param-amplitude_m'));
  // GH mobilisation: 1–30 mm → a quarter and four fifths of the 30 mm maximum.
  assert(Math.abs(gentle - 7.5) < 0.01 && Math.abs(challenging - 24) < 0.01, `gentle ${gentle} mm, challenging ${challenging} mm`);
  assert(Number(await page.inputValue('#param-repetitions')) === 15, 'challenging: 15 repetitions');
  await page.fill('#param-amplitude_m', '14');
  await page.fill('#preset-name', 'Week 2 circle');
  await page.tap('#preset-save');
  await page.selectOption('#preset-picker', 'b:gentle');
  assert(Number(await page.inputValue('#param-amplitude_m')) === 7.5, 'gentle again');
  await page.selectOption('#preset-picker', 's:Week 2 circle');
  assert(Number(await page.inputValue('#param-amplitude_m')) === 14, 'the saved preset restores 14 mm');
  await shot(page, '06b-exercise-presets');
  await page.tap('#preset-delete');
  const left = await page.$$eval('#preset-picker option', (os) => os.map((o) => o.value));
  assert(!left.includes('s:Week 2 circle'), `deleted: ${left}`);
});

await step("an invalid parameter shows the server's message beside the field", async () => {
  await page.tap('label.seg:has([data-testid="param-pattern-protraction"])');
  await page.fill('#param-amplitude_m', '28');
  await page.fill('#param-frequency_hz', '0.5');
  await page.fill('#param-repetitions', '3');
  await page.waitForSelector('#exercise-start:not([disabled])', { timeout: 15000 });
  await page.tap('#exercise-start');
  const msg = await page.waitForSelector('#error-amplitude_m:not([hidden])');
  const text = await msg.textContent();
  assert(/exceeds the 25(\.0)? mm allowed/.test(text), `message beside the amplitude: ${text}`);
  const sameField = await page.evaluate(() => document.getElementById('error-amplitude_m').closest('.field').contains(document.getElementById('param-amplitude_m')));
  assert(sameField, 'the message sits in the amplitude field');
  assert(await page.getAttribute('#param-amplitude_m', 'aria-invalid') === 'true', 'the input is marked invalid');
  assert(await deviceState(T.context) === 'idle', 'nothing started');
  await page.locator('#param-amplitude_m').scrollIntoViewIfNeeded();
  await shot(page, '05-invalid-parameter');
});

await step('a dry run (headless simulation) previews the trajectory and the expected forces', async () => {
  await page.tap('label.seg:has([data-testid="param-pattern-circle"])');
  await page.fill('#param-amplitude_m', '10');
  await page.tap('[data-testid="dry-run"]');
  await page.waitForSelector('#preview-panel[data-status="done"]', { timeout: 30000 });
  const charts = await page.locator('#preview-charts canvas').count();
  assert(charts >= 3, `preview charts: ${charts}`);
  const facts1 = await page.textContent('#preview-facts');
  assert(/Highest push/.test(facts1) && /N of 60 N allowed/.test(facts1), `preview facts: ${facts1}`);
  assert(await page.getAttribute('#preview-panel', 'data-current') === 'true', 'the preview matches the form');
  await page.locator('#preview-panel').scrollIntoViewIfNeeded();
  await shot(page, '06-dry-run');
});

async function canvasImage(sel) {
  return page.$eval(sel, (c) => c.toDataURL());
}

await step('the exercise starts and the live view shows it', async () => {
  // 8 repetitions (16 s): the E-STOP step below must find it still running on a loaded machine.
  await page.fill('#param-repetitions', '8');
  await page.locator('#exercise-start').scrollIntoViewIfNeeded();
  await page.tap('#exercise-start');
  await page.waitForSelector('#screen-live:not([hidden])');
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'running');
  await page.waitForFunction(() => /of 8/.test(document.getElementById('live-rep').textContent), null, { timeout: 5000 });
});

await step("the live plot's canvas changes between two frames", async () => {
  await sleep(1500); // the amplitude ramps in over the first cycle
  const sel = '#tracking-charts canvas';
  const a = await canvasImage(sel);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(r, 150)))));
  const b = await canvasImage(sel);
  assert(a !== b, 'the tracking chart did not change');
  const g1 = await canvasImage('#gh-canvas');
  await sleep(200);
  assert(g1 !== await canvasImage('#gh-canvas'), 'the GH-plane view did not change');
});

await step('the live view redraws at the telemetry rate (measured)', async () => {
  const n0 = await page.evaluate(() => ({ r: window.exoarmLive.redraws, s: window.exoarmLive.samples, t: performance.now() }));
  await sleep(3000);
  const n1 = await page.evaluate(() => ({ r: window.exoarmLive.redraws, s: window.exoarmLive.samples, t: performance.now() }));
  const dt = (n1.t - n0.t) / 1000;
  facts.fps = (n1.r - n0.r) / dt;
  facts.samplesPerS = (n1.s - n0.s) / dt;
  log(`# live view: ${facts.fps.toFixed(1)} redraws/s, ${facts.samplesPerS.toFixed(1)} samples/s shown`);
  assert(facts.samplesPerS > 40, `samples shown per second: ${facts.samplesPerS}`);
  assert(facts.fps > 20, `redraws per second: ${facts.fps}`);
  await shot(page, '07-live');
});

await step('E-STOP tap: the API reports the device in estop within 500 ms', async () => {
  const e = await box(page, '#estop-button');
  const t0 = Date.now();
  await page.touchscreen.tap(e.x + e.width / 2, e.y + e.height / 2); // one tap, no waiting on the page
  await until(async () => (await deviceState(T.context)) === 'estop', 2000, 'the device in estop');
  facts.estopMs = Date.now() - t0;
  log(`# e-stop: the API reported estop ${facts.estopMs} ms after the tap`);
  assert(facts.estopMs <= 500, `took ${facts.estopMs} ms`);
  await page.waitForSelector('#estop-banner:not([hidden])');
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'aborted', null, { timeout: 5000 });
  await shot(page, '08-estop');
});

await step('reset after the e-stop needs a deliberate confirmation', async () => {
  // A double tap on "Reset" does not reset.
  const r = await box(page, '#reset-button');
  await page.touchscreen.tap(r.x + r.width / 2, r.y + r.height / 2);
  await page.touchscreen.tap(r.x + r.width / 2, r.y + r.height / 2);
  await sleep(300);
  assert(await deviceState(T.context) === 'estop', 'still in estop after a double tap');
  if (await page.isHidden('#reset-confirm-button')) await page.tap('#reset-button');
  await page.waitForSelector('#reset-confirm-button:not([disabled])');
  await shot(page, '09-reset-confirm');
  await page.tap('#reset-confirm-button');
  await until(async () => (await deviceState(T.context)) === 'idle', 3000, 'the device idle again');
  await page.waitForSelector('#estop-banner', { state: 'hidden' });
});

await step('an elbow exercise runs with pause and resume, and its summary has plain-language metrics', async () => {
  await goScreen(page, 'session');
  await pickExercise('elbow_flexion_extension', 'passive');
  await page.fill('#param-center_rad', '75');
  await page.fill('#param-amplitude_rad', '15');
  await page.fill('#param-frequency_hz', '0.5');
  await page.fill('#param-repetitions', '3');
  await page.waitForSelector('#exercise-start:not([disabled])', { timeout: 30000 });
  await page.tap('#exercise-start');
  await page.waitForSelector('#screen-live:not([hidden])');
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'running');
  assert((await page.locator('#tracking-charts .chart-title').allTextContents()).includes('Elbow flexion'), 'the elbow is charted');
  await sleep(1200);
  await page.tap('#exercise-pause');
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'paused');
  await sleep(800);
  await page.tap('#exercise-resume');
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'running');
  await page.waitForSelector('#screen-summary:not([hidden])', { timeout: 20000 });
  await page.waitForSelector('[data-testid="metrics-latest"][data-state="completed"] [data-testid="metrics-table"]');
  const text = await page.textContent('[data-testid="metrics-latest"]');
  for (const label of ['Repetitions completed', 'Tracking error, typical (RMS)', 'Range of motion', 'Elbow flexion', 'Work done by the device', '°']) {
    assert(text.includes(label), `summary lacks "${label}": ${text.slice(0, 400)}`);
  }
  assert(!/rms_error|max_abs_error|_rad/.test(text.replace(/telemetry/gi, '')), 'no raw metric keys in the summary');
  await shot(page, '10-summary', { fullPage: true });
});

await step("the patient's session history (from the server) lists the session with its exercises and opens its summary", async () => {
  await goScreen(page, 'patients');
  const sel = `[data-testid="history-item"][data-session-id="${sessionId}"]`;
  await page.waitForSelector(`${sel}:has-text("Elbow flexion/extension")`, { timeout: 10000 });
  const text = await page.textContent(sel);
  assert(text.includes(DEVICE) && /\bopen\b/.test(text) && /\d exercises?/.test(text) && / min$/.test(text.trim()), `history item: ${text}`);
  await page.locator(sel).scrollIntoViewIfNeeded();
  await shot(page, '10b-history');
  await page.tap(sel);
  await page.waitForSelector('#screen-summary:not([hidden])');
  await page.waitForSelector('[data-testid="metrics-latest"] [data-testid="metrics-table"]');
});

await step('the Escape key is an E-STOP too', async () => {
  await page.keyboard.press('Escape');
  await until(async () => (await deviceState(T.context)) === 'estop', 1000, 'the device in estop');
  await page.waitForSelector('#estop-banner:not([hidden])');
  await page.tap('#reset-button');
  await page.waitForSelector('#reset-confirm-button:not([disabled])');
  await page.tap('#reset-confirm-button');
  await until(async () => (await deviceState(T.context)) === 'idle', 3000, 'the device idle again');
});

await step('layout: 1024×768, 1280×800 and a phone in portrait; touch targets ≥ 44 px; E-STOP on every screen', async () => {
  const sizes = [['1024x768', TABLET], ['1280x800', { width: 1280, height: 800 }], ['phone', { width: 390, height: 844 }]];
  const problems = [];
  for (const [tag, vp] of sizes) {
    await page.setViewportSize(vp);
    for (const screen of ['patients', 'session', 'live', 'summary']) {
      await goScreen(page, screen);
      await sleep(150);
      for (const p of await layoutProblems(page)) problems.push(`${tag} ${screen}: ${p}`);
      const e = await box(page, '#estop-button');
      if (!e || e.y < 0 || e.x < 0 || e.y + e.height > vp.height + 1 || e.x + e.width > vp.width + 1) problems.push(`${tag} ${screen}: E-STOP not fully on screen`);
      else if (e.height < 60 || e.width < 150) problems.push(`${tag} ${screen}: E-STOP small (${e.width}×${e.height})`);
      if (tag !== '1024x768' && (screen === 'session' || screen === 'live')) await shot(page, `11-${screen}-${tag}`);
    }
  }
  const hover = await page.evaluate(() => {
    const out = [];
    for (const sh of document.styleSheets) {
      if (!sh.href || !sh.href.endsWith('/style.css')) continue;
      for (const r of sh.cssRules) if (r.cssText.includes(':hover')) out.push(r.selectorText);
    }
    return out;
  });
  if (hover.length) problems.push(`hover-only styles: ${hover.join(', ')}`);
  await page.setViewportSize(TABLET);
  assert(!problems.length, problems.join('; '));
});

await step('an expired login returns to the login screen and the page comes back as it was', async () => {
  await goScreen(page, 'session');
  await pickExercise('gh_mobilisation', 'active');
  await page.fill('#param-amplitude_m', '12');
  const r = await api(T.context, 'POST', '/auth/logout'); // the server forgets this login
  assert(r.status === 204, `logout: ${r.status}`);
  // The page finds out by itself: the server closes the ended login's WebSockets within a
  // second, and the page then asks who is logged in.
  await page.waitForSelector('#login-view:not([hidden])', { timeout: 5000 });
  assert((await page.textContent('#login-notice')).includes('expired'), 'the notice says the login expired');
  await shot(page, '12-login-expired');
  await page.fill('#login-password', THERAPIST[1]);
  await page.click('#login-submit');
  await page.waitForSelector('#screen-session:not([hidden])');
  assert(await page.getAttribute('#session-status', 'data-session-id') === sessionId, 'the same session is shown');
  assert(await page.inputValue('#param-amplitude_m') === '12', 'the form kept its values');
  assert(await page.getAttribute('[data-testid="mode-active"]', 'aria-checked') === 'true', 'the mode is kept');
  await page.waitForSelector('#connection-status[data-state="live"]');
});

// ======================= a clinician =======================
await step('a clinician sees read-only views: no control buttons, no E-STOP', async () => {
  const C = await newTablet();
  await login(C.page, CLINICIAN);
  const controls = ['estop', 'patient-new', 'patient-use', 'patient-edit', 'session-start', 'session-close', 'exercise-start', 'exercise-pause', 'exercise-resume', 'exercise-stop', 'reset', 'reset-confirm'];
  const check = async (where) => {
    for (const id of controls) {
      if (await C.page.locator(`[data-testid="${id}"]`).isVisible()) throw new Error(`${where}: "${id}" is visible to a clinician`);
    }
    const visibleControl = await C.page.evaluate(() => [...document.querySelectorAll('[data-control]')].some((el) => el.getClientRects().length > 0));
    assert(!visibleControl, `${where}: a [data-control] element is visible`);
  };
  await C.page.tap(`[data-testid="patient-item"]:has-text("${PATIENT}")`);
  await check('patients');
  assert((await C.page.textContent('#patient-facts')).includes('20° to 130°'), 'the clinician reads the prescription');
  await shot(C.page, '13-clinician-patients');
  await goScreen(C.page, 'session');
  await C.page.tap(`[data-device-id="${DEVICE}"]`);
  await C.page.waitForSelector('#connection-status[data-state="live"]');
  await check('session');
  assert(await C.page.isVisible('#readonly-box'), 'the read-only notice is shown');
  await C.page.waitForSelector(`#session-status[data-session-id="${sessionId}"]`); // watches the therapist's session
  await goScreen(C.page, 'summary');
  await C.page.waitForSelector('[data-testid="metrics-latest"] [data-testid="metrics-table"]');
  await check('summary');
  await goScreen(C.page, 'live');
  await check('live');
  await sleep(500);
  await shot(C.page, '14-clinician-live');
  await C.page.keyboard.press('Escape');
  await sleep(300);
  assert(await deviceState(T.context) === 'idle', 'Escape from a clinician does nothing');
  // The other model: its catalogue has no GH exercises, its live view no GH plane or force sensor.
  await goScreen(C.page, 'session');
  await C.page.tap('[data-device-id="overconstrained-5dof-1"]');
  await C.page.waitForSelector('#type-picker option[value="elbow_flexion_extension"]', { state: 'attached' });
  const oc5Types = await C.page.$$eval('#type-picker option', (os) => os.map((o) => o.value));
  assert(!oc5Types.includes('gh_mobilisation') && oc5Types.includes('pronation_supination'), `5-DoF types: ${oc5Types}`);
  await goScreen(C.page, 'live');
  await C.page.waitForSelector('#connection-status[data-state="live"]');
  assert(await C.page.isHidden('#gh-view'), 'no GH plane on the 5-DoF device');
  assert(await C.page.isVisible('#force-none'), 'no interaction force sensor on the 5-DoF device');
  await sleep(500);
  await shot(C.page, '14-clinician-live-5dof');
  await C.context.close();
  pages.splice(pages.indexOf(C.page), 1);
}, { flow: false });

// ======================= deadman, protective stop, leaving the page =======================
/** Keep the page's main thread busy (a loaded tablet, a long task): no timers, no messages. */
const busyMainThread = (p, ms) => p.evaluate((n) => { const end = performance.now() + n; while (performance.now() < end) { /* busy */ } }, ms);
const deviceJson = async () => (await api(T.context, 'GET', `/devices/${DEVICE}`)).body || {};
/** The device held after a deadman stop (state stopping, the arm held with power on). */
const heldByDeadman = async () => {
  const d = await deviceJson();
  return d.state === 'stopping' && d.protective_stop && d.protective_stop.kind === 'deadman' && d.protective_stop.held ? d : null;
};
let heldExerciseId = null;

await step('heartbeats come from a Worker: the exercise keeps running while the main thread is blocked for 700 ms', async () => {
  await goScreen(page, 'session');
  await pickExercise('gh_mobilisation', 'passive');
  await page.tap('label.seg:has([data-testid="param-pattern-circle"])');
  await page.fill('#param-amplitude_m', '8');
  await page.fill('#param-frequency_hz', '0.5');
  await page.fill('#param-repetitions', '60'); // two minutes: it ends by the deadman and "lower to rest"
  await page.waitForSelector('#exercise-start:not([disabled])', { timeout: 30000 });
  await page.tap('#exercise-start');
  await page.waitForSelector('#screen-live:not([hidden])');
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'running');
  heldExerciseId = await page.getAttribute('#exercise-state', 'data-exercise-id');
  await page.waitForFunction(() => window.exoarmHeartbeat.source === 'worker' && window.exoarmHeartbeat.open && window.exoarmHeartbeat.beats > 0);
  await sleep(600); // the deadman is armed by now
  for (let i = 0; i < 2; i++) {
    const t0 = Date.now();
    await busyMainThread(page, 700);
    facts.blockedMs = Date.now() - t0;
    await sleep(400);
    const d = await deviceJson();
    assert(d.state === 'running' && d.protective_stop === null, `after blocking the page for 700 ms the device is ${d.state}, stop ${JSON.stringify(d.protective_stop)}`);
  }
  assert(await page.isHidden('#pstop-banner'), 'no protective-stop panel');
  const hb = await page.evaluate(() => ({ ...window.exoarmHeartbeat }));
  log(`# heartbeat: from the ${hb.source}, ${hb.beats} beats sent, ${hb.withheld} withheld; main thread blocked ${facts.blockedMs} ms twice, still running`);
});

await step('"Log out" while an exercise runs asks for confirmation first and says the deadman will hold the arm', async () => {
  await page.tap('#logout-button');
  await page.waitForSelector('#logout-confirm:not([hidden])');
  const text = await page.textContent('#logout-confirm');
  assert(/deadman/.test(text) && /holds the arm/.test(text) && /exercise/.test(text), `the warning: ${text}`);
  assert(await page.isVisible('#app-view') && await page.isHidden('#login-view'), 'still logged in');
  await shot(page, '16-logout-confirm');
  await page.tap('[data-testid="logout-cancel"]');
  await page.waitForSelector('#logout-confirm', { state: 'hidden' });
  assert((await page.textContent('#current-user')) === THERAPIST[0], 'still the therapist');
  const d = await deviceJson();
  assert(d.state === 'running', `the exercise runs on: ${d.state}`);
});

await step('a reload during the exercise warns first (beforeunload), then re-attaches to the live view of that exercise', async () => {
  await goScreen(page, 'patients'); // the reload comes back to #patients: the live view is the app's doing
  let dialog = null;
  page.once('dialog', async (d) => { dialog = d.type(); await d.accept(); });
  await page.reload();
  assert(dialog === 'beforeunload', `a warning before leaving: ${dialog}`);
  await page.waitForSelector('#app-view:not([hidden])');
  await page.waitForSelector('#screen-live:not([hidden])', { timeout: 8000 });
  await page.waitForFunction((id) => document.getElementById('exercise-state').dataset.exerciseId === id, heldExerciseId, { timeout: 8000 });
  await page.waitForSelector('#connection-status[data-state="live"]');
  assert(await page.getAttribute('#session-status', 'data-session-id') === sessionId, 'the same session');
  await page.waitForFunction(() => window.exoarmHeartbeat.source === 'worker' && window.exoarmHeartbeat.open);
  // The page was away for a moment: the deadman may have held the arm meanwhile, and then the
  // panel offers to resume it (same login). Nothing resumes by itself.
  await sleep(700);
  const d = await deviceJson();
  if (d.state === 'stopping' && d.protective_stop) {
    log(`# reload: the deadman held the arm while the page reloaded (${JSON.stringify(d.protective_stop)})`);
    await page.waitForSelector('#pstop-resume:not([hidden])', { timeout: 5000 });
    await shot(page, '17-reattached-held');
    assert((await deviceJson()).state === 'stopping', 'still held: no resume by itself');
    await page.tap('#pstop-resume');
    await until(async () => (await deviceJson()).state === 'running', 8000, 'the exercise running again');
  } else {
    assert(d.state === 'running' && String(d.exercise_id) === heldExerciseId, `device after the reload: ${JSON.stringify({ state: d.state, exercise_id: d.exercise_id })}`);
  }
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'running');
  await shot(page, '17-reattached');
});

await step('a page stuck for 3 s lets the deadman hold the arm: the panel gives the reason and resume, lower to rest and release', async () => {
  await busyMainThread(page, 3000); // longer than the Worker's 1.5 s "is the page alive" and the 500 ms deadman
  const d = await until(heldByDeadman, 5000, 'the arm held after a deadman stop');
  assert(String(d.exercise_id) === heldExerciseId && String(d.session_id) === sessionId, `the exercise is kept: ${JSON.stringify(d)}`);
  assert(JSON.stringify(d.protective_stop.actions) === '["resume","lower_to_rest","release"]', `actions: ${JSON.stringify(d.protective_stop.actions)}`);
  await page.waitForSelector('#pstop-banner:not([hidden])[data-held="true"]');
  const text = await page.textContent('#pstop-banner');
  for (const part of ['Arm held after a protective stop', "the tablet's connection was lost", 'Held with power on', 'no signal from the therapist']) {
    assert(text.includes(part), `the panel lacks "${part}": ${text}`);
  }
  assert(!/deadman|_limit|protective_stop/.test(text.replace(/Resume exercise|Lower arm to rest|Release arm/g, '')), `no code names: ${text}`);
  for (const id of ['pstop-resume', 'pstop-lower', 'pstop-release']) assert(await page.isVisible(`#${id}`), `${id} is offered`);
  // Release is behind a confirmation.
  await page.tap('#pstop-release');
  await page.waitForSelector('#pstop-release-confirm-wrap:not([hidden])');
  assert((await page.textContent('#pstop-release-confirm-wrap')).includes('brakes hold the arm'), 'the confirmation says what release does');
  assert((await deviceJson()).state === 'stopping', 'one tap does not release');
  await shot(page, '18-protective-stop');
  await page.tap('#pstop-release-cancel');
  await page.waitForSelector('#pstop-release-confirm-wrap', { state: 'hidden' });
  // On a phone in portrait the panel's buttons wrap: no sideways scrolling, touch targets ≥ 44 px.
  await page.setViewportSize({ width: 390, height: 844 });
  await sleep(150);
  const problems = await layoutProblems(page);
  await shot(page, '18c-protective-stop-phone');
  await page.setViewportSize(TABLET);
  assert(!problems.length, `phone layout with the panel: ${problems.join('; ')}`);
  await sleep(1000);
  assert((await heldByDeadman()) !== null, 'still held: nothing resumes by itself');
  // A clinician sees the panel, not its buttons.
  const C = await newTablet();
  try {
    await login(C.page, CLINICIAN);
    await goScreen(C.page, 'session');
    await C.page.tap(`[data-device-id="${DEVICE}"]`);
    await C.page.waitForSelector('#pstop-banner:not([hidden])');
    for (const id of ['pstop-resume', 'pstop-lower', 'pstop-release']) assert(!(await C.page.isVisible(`#${id}`)), `a clinician sees ${id}`);
    await shot(C.page, '18b-protective-stop-clinician');
  } finally {
    pages.splice(pages.indexOf(C.page), 1);
    await C.context.close();
  }
  // The therapist who started it resumes it.
  await page.tap('#pstop-resume');
  await until(async () => (await deviceJson()).state === 'running', 8000, 'the exercise running again after "Resume exercise"');
  await page.waitForSelector('#pstop-banner', { state: 'hidden' });
});

await step('after another deadman stop, "Lower arm to rest" shows its progress and brings the device to idle', async () => {
  await sleep(800);
  await busyMainThread(page, 3000);
  await until(heldByDeadman, 5000, 'the arm held after a deadman stop');
  await page.waitForSelector('#pstop-lower:not([hidden])');
  await page.tap('#pstop-lower');
  await page.waitForSelector('#lowering-banner:not([hidden])');
  const t0 = Date.now();
  await shot(page, '19-lowering');
  await until(async () => (await deviceJson()).state === 'idle', 45000, 'the device idle after lowering to rest');
  facts.loweringS = (Date.now() - t0) / 1000;
  await page.waitForSelector('#lowering-banner[data-done="true"]', { timeout: 5000 });
  assert((await page.textContent('#lowering-banner')).includes('at rest'), 'the banner says the arm is at rest');
  assert(await page.isHidden('#pstop-banner'), 'the panel is gone');
  const d = await deviceJson();
  assert(d.protective_stop === null && !d.exercise_id, `idle without a stop or exercise: ${JSON.stringify(d)}`);
  await page.waitForFunction(() => document.getElementById('exercise-state').dataset.state === 'aborted', null, { timeout: 8000 });
  log(`# lower to rest: the device was idle ${facts.loweringS.toFixed(1)} s after the tap`);
  await shot(page, '20-at-rest');
});

await step('repeated safety events merge into one banner ("×3"); at most 4 are shown', async () => {
  await page.evaluate(async () => {
    const { showEvent } = await import('/views/safety.js'); // the page's own module instance
    document.getElementById('event-list').replaceChildren();
    const detail = 'Speed limit: Elbow flexion/extension moved at 100°/s; the limit is 86°/s';
    for (const count of [1, 2, 3]) showEvent({ type: 'event', kind: 'velocity_limit', detail, count });
  });
  const merged = page.locator('#event-list [data-testid="event-banner"]');
  assert(await merged.count() === 1, `one banner for three repeats: ${await merged.count()}`);
  const text = await merged.first().textContent();
  assert(text.includes('×3') && text.includes('Speed limit: Elbow flexion/extension moved at 100°/s; the limit is 86°/s'), `merged banner: ${text}`);
  await shot(page, '21-event-merged', { clip: { x: 0, y: 0, width: TABLET.width, height: 260 } });
  const shown = await page.evaluate(async () => {
    const { showEvent } = await import('/views/safety.js');
    for (let i = 0; i < 6; i++) showEvent({ type: 'event', kind: 'force_limit', detail: `Force limit: ${41 + i} N at the shoulder; the limit is 40 N`, count: 1 });
    return document.querySelectorAll('#event-list [data-testid="event-banner"]').length;
  });
  assert(shown === 4, `banners shown after 7 different events: ${shown}`);
  await page.evaluate(() => document.querySelectorAll('#event-list button[data-dismiss]').forEach((b) => b.click()));
  assert(await merged.count() === 0, 'dismissed');
}, { flow: false });

// ======================= losing the server =======================
if (HARNESS && !blocked) {
  await step('losing the server shows "connection lost" and no stale data', async () => {
    await goScreen(page, 'live');
    await page.waitForSelector('#connection-status[data-state="live"]');
    log('@@exoarm:stop-server');
    const answer = await nextStdinLine();
    assert(answer.trim() === 'stopped', `harness answered ${answer}`);
    await page.waitForSelector('#connection-status[data-state="lost"]', { timeout: 8000 });
    assert((await page.textContent('#connection-status')).includes('Connection lost'), 'the status says so');
    assert(await page.isVisible('#live-overlay'), 'the live view is marked NOT LIVE');
    assert((await page.textContent('#live-overlay')).includes('NOT LIVE'), 'overlay text');
    assert(await page.textContent('#live-phase') === '—', 'no stale live values');
    await shot(page, '15-connection-lost');
  }, { flow: false });
} else {
  skip('losing the server shows "connection lost" and no stale data', HARNESS ? 'an earlier step failed' : 'needs the Rust harness (EXOARM_HARNESS=1) to stop the server');
}

await step('every request stayed on the server\'s origin; page weight under 300 KB', async () => {
  const foreign = requests.filter((u) => new URL(u).origin !== ORIGIN && !(new URL(u).host === new URL(ORIGIN).host && new URL(u).protocol.startsWith('ws')));
  assert(!foreign.length, `requests to other hosts: ${foreign.join(', ')}`);
  facts.pageWeight = [...assets.values()].reduce((a, b) => a + b, 0);
  log(`# page weight: ${facts.pageWeight} bytes (${(facts.pageWeight / 1024).toFixed(1)} KB) in ${assets.size} files: ${[...assets.keys()].sort().join(' ')}`);
  assert(facts.pageWeight < PAGE_WEIGHT_LIMIT, `page weight ${facts.pageWeight} bytes`);
}, { flow: false });

await browser.close();

const passed = results.filter((r) => r.ok && !r.skipped).length;
const failed = results.filter((r) => !r.ok).length;
const skipped = results.filter((r) => r.skipped).length;
log(`# screenshots in ${SHOTS}: ${shots.join(', ')}`);
if (facts.fps !== undefined) log(`# measured live redraw rate: ${facts.fps.toFixed(1)} frames/s`);
if (facts.pageWeight !== undefined) log(`# page weight: ${(facts.pageWeight / 1024).toFixed(1)} KB`);
log(`${passed} passed, ${failed} failed${skipped ? `, ${skipped} skipped` : ''}`);
process.exit(failed ? 1 : 0);
