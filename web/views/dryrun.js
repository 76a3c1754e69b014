// Dry run: the prescription on a simulated patient through the headless simulation endpoint
// (the same control code as a session), then a preview of the trajectory (reference and the
// simulated arm per controlled DoF) and of the expected interaction force against its limit.
import * as api from '../api.js';
import { state, update, selectedDevice, sessionPatient } from '../store.js';
import { showMsg, h, fmtSi, fmtNum, dofLabel, dofUnit, displayUnit, eventLabel, clean } from '../format.js';
import { readForm, setFieldError, showServerErrors, trackedDofs, expectedDuration } from './exercise.js';
import { staticChart, autoResize, COLORS, LIMIT_COLOR } from '../plot.js';

const $ = (id) => document.getElementById(id);
const MAX_SIM_S = 300;     // the server simulates at most this long
const PREVIEW_STEP_S = 0.02; // 50 Hz preview

let charts = [];
let shownKey = null;

/** The simulated patient: a preset with this patient's segment lengths and masses (Winter's fractions). */
export function simulatedPatient(preset) {
  const p = sessionPatient();
  const patient = { preset };
  if (!p) return patient;
  const seg = {};
  if (typeof p.upper_arm_length_m === 'number') seg.upper_arm_length_m = p.upper_arm_length_m;
  if (typeof p.forearm_length_m === 'number') seg.forearm_length_m = p.forearm_length_m;
  if (typeof p.mass_kg === 'number') {
    seg.upper_arm_mass_kg = clean(p.mass_kg * 0.028);
    seg.forearm_mass_kg = clean(p.mass_kg * 0.016);
    seg.hand_mass_kg = clean(p.mass_kg * 0.006);
  }
  if (Object.keys(seg).length) patient.segments = seg;
  return patient;
}

function requestFor(body) {
  const dev = selectedDevice();
  const exercise = { type: body.type, mode: body.mode, params: { ...body.params } };
  let truncated = false;
  const d = expectedDuration(exercise.params);
  if (Number.isFinite(d) && d > MAX_SIM_S) {
    truncated = true;
    if (typeof exercise.params.repetitions === 'number') {
      const f = d > 0 ? exercise.params.repetitions / d : 0;
      exercise.params.repetitions = Math.max(1, Math.floor(MAX_SIM_S * f));
    } else {
      exercise.params.duration_s = MAX_SIM_S;
    }
  }
  const preset = $('dry-preset').value;
  // The session's patient: the server applies their prescription to the dry run as to the start.
  const patientId = state.session ? state.session.patient_id : state.patientId;
  const req = { device_model: dev ? dev.model : '', patient: simulatedPatient(preset), exercise };
  if (patientId) req.patient_id = String(patientId);
  return { req, truncated };
}

/** What the current form would simulate (compared with the last dry run: is the preview current?). */
export function currentKey() {
  const { body, errors } = readForm();
  if (!body || Object.keys(errors).length) return null;
  return JSON.stringify(requestFor(body).req);
}

export async function runDryRun() {
  for (const el of document.querySelectorAll('#exercise-form [data-error-for]')) showMsg(el, '');
  showMsg($('exercise-error'), '');
  const { body, errors } = readForm();
  const keys = Object.keys(errors);
  if (!body || keys.length) {
    for (const k of keys) if (!setFieldError(k, errors[k])) showMsg($('exercise-error'), errors[k]);
    return;
  }
  const dev = selectedDevice();
  if (!dev) { showMsg($('exercise-error'), 'Choose a device first.'); return; }
  const { req, truncated } = requestFor(body);
  const key = JSON.stringify(req);
  update({ dryRun: { key, status: 'running', truncated } });
  try {
    const result = await api.simulate(req);
    const series = await api.simulationSeries(result.id, PREVIEW_STEP_S);
    const dofNames = (dev.dofs || []).map((x) => x.name);
    const tracked = trackedDofs(body.type, body.params, dofNames, result.metrics, state.catalog);
    if (state.dryRun && state.dryRun.key === key) update({ dryRun: { key, status: 'done', truncated, result, series, tracked, body, req } });
  } catch (e) {
    if (e.status === 422 || e.fieldErrors.length) {
      const patientErrors = e.fieldErrors.filter((f) => String(f.field).startsWith('patient'));
      const other = e.fieldErrors.filter((f) => !String(f.field).startsWith('patient'));
      showServerErrors({ fieldErrors: other, message: e.message }, 'exercise.');
      if (patientErrors.length) {
        showMsg($('exercise-error'), `Simulated patient: ${patientErrors.map((f) => `${f.field}: ${f.message}`).join('; ')}`);
      }
    }
    if (state.dryRun && state.dryRun.key === key) update({ dryRun: { key, status: 'error', error: e.message } });
  }
}

function column(series, name) {
  const i = series.columns.indexOf(name);
  return i < 0 ? null : series.rows.map((r) => r[i]);
}

function fact(dl, label, value, testid) {
  dl.append(h('dt', { text: label }), h('dd', { text: value, dataset: testid ? { testid } : undefined }));
}

/** The interaction-force limit in force: the device's, lowered by the prescription's. */
export function forceLimit(deviceDetail, params) {
  const lim = deviceDetail && deviceDetail.limits ? deviceDetail.limits.interaction_force_limit_n : null;
  const p = params && typeof params.max_interaction_force_n === 'number' ? params.max_interaction_force_n : null;
  if (typeof lim !== 'number') return p;
  return p === null ? lim : Math.min(lim, p);
}

function render(dr, s) {
  for (const c of charts) c.destroy();
  charts = [];
  const dl = $('preview-facts');
  dl.replaceChildren();
  const box = $('preview-charts');
  if (!dr || dr.status !== 'done') return;
  const { result, series, tracked, body } = dr;
  const m = result.metrics || {};
  const limit = forceLimit(s.deviceDetail, body.params);
  const outcome = result.outcome || 'unknown';
  fact(dl, 'Outcome', outcome === 'completed' ? 'Completes without a safety stop' : `Ends ${outcome}`, 'preview-outcome');
  fact(dl, 'Duration', `${fmtNum(result.sim_time_s)} s${dr.truncated ? ` (first ${MAX_SIM_S} s only)` : ''}`);
  fact(dl, 'Repetitions', fmtNum(m.repetitions));
  if (typeof m.peak_interaction_force_n === 'number') {
    fact(dl, 'Highest push', `${fmtNum(m.peak_interaction_force_n)} N${typeof limit === 'number' ? ` of ${fmtNum(limit)} N allowed` : ''}`, 'preview-peak-force');
  }
  for (const d of tracked) {
    if (m.rms_error && typeof m.rms_error[d] === 'number') fact(dl, `Tracking error, ${dofLabel(d)}`, fmtSi(m.rms_error[d], dofUnit(d)));
  }
  if (typeof m.device_work_j === 'number') fact(dl, 'Work by the device', `${fmtNum(m.device_work_j)} J`);
  const events = Array.isArray(result.events) ? result.events : [];
  if (events.length) fact(dl, 'Safety events', events.map((e) => `${eventLabel(e.kind)} at ${fmtNum(e.t_s)} s`).join('; '), 'preview-events');

  const t = column(series, 't_s') || [];
  tracked.forEach((d, i) => {
    const ref = column(series, `ref.${d}`);
    const pos = column(series, `pos.${d}`);
    if (!ref && !pos) return;
    const { unit, factor } = displayUnit(dofUnit(d));
    const conv = (a) => (a ? a.map((v) => (Number.isFinite(v) ? v * factor : null)) : t.map(() => null));
    const color = COLORS[i % COLORS.length];
    charts.push(staticChart(box, {
      label: dofLabel(d), unit, height: 110, minSpan: unit === '°' ? 2 : 2,
      series: [{ label: 'reference', color, dash: [8, 6] }, { label: 'simulated', color, width: 2.5 }],
    }, [t, conv(ref), conv(pos)]));
  });
  const fx = column(series, 'force.ee_fx_n');
  const fz = column(series, 'force.ee_fz_n');
  if (fx && fz && fx.length) {
    const n0 = Math.min(20, fx.length);
    let x0 = 0; let z0 = 0;
    for (let i = 0; i < n0; i++) { x0 += fx[i] / n0; z0 += fz[i] / n0; }
    const mag = fx.map((v, i) => Math.hypot(v - x0, fz[i] - z0));
    const spec = { label: 'Interaction force (expected)', unit: 'N', height: 110, zeroBased: true, minSpan: (limit || 10) * 1.05,
      series: [{ label: '|F|', color: '#111', width: 2 }] };
    const data = [t, mag];
    if (typeof limit === 'number') { spec.series.push({ label: 'limit', color: LIMIT_COLOR, width: 2, dash: [4, 4] }); data.push(t.map(() => limit)); }
    charts.push(staticChart(box, spec, data));
  }
}

export function initDryRun(ctx) {
  $('dry-run').addEventListener('click', () => runDryRun(ctx));
  $('dry-preset').addEventListener('change', () => update({}));
  autoResize($('preview-charts'), () => charts);
}

export function renderDryRun(s) {
  const dr = s.dryRun;
  const panel = $('preview-panel');
  panel.hidden = !dr;
  if (!dr) { if (shownKey !== null) { render(null, s); shownKey = null; } return; }
  const id = dr.status === 'done' ? dr.result.id : dr.status;
  if (id !== shownKey) { shownKey = id; render(dr, s); }
  const status = $('preview-status');
  const current = currentKey();
  panel.dataset.status = dr.status;
  panel.dataset.current = String(current === dr.key);
  if (dr.status === 'running') status.textContent = 'Simulating…';
  else if (dr.status === 'error') status.textContent = `The dry run failed: ${dr.error}`;
  else if (current !== dr.key) status.textContent = 'The settings changed since this dry run: run it again to preview them.';
  else status.textContent = `Simulated ${fmtNum(dr.result.sim_time_s)} s in ${fmtNum(dr.result.wall_time_s)} s on a ${$('dry-preset').selectedOptions[0]?.textContent.toLowerCase() || ''} simulated patient${sessionPatient() ? ` with ${sessionPatient().display_name}'s measurements` : ''}.`;
}
