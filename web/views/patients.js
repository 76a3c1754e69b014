// Patients: search, list, create and edit (affected side, anthropometrics, prescription limits),
// details, session history (GET /patients/{id}/sessions).
import * as api from '../api.js';
import { state, update, selectedPatient } from '../store.js';
import { showMsg, h, fmtDate, fmtNum, typeLabel, clean, RAD2DEG } from '../format.js';

const $ = (id) => document.getElementById(id);

// form field → [API field, display → SI factor]
const NUMERIC = {
  birth_year: ['birth_year', 1],
  height_m: ['height_m', 0.001],         // mm on screen, as every length
  mass_kg: ['mass_kg', 1],
  upper_arm_length_m: ['upper_arm_length_m', 0.001], // mm on screen
  forearm_length_m: ['forearm_length_m', 0.001],
};

// The joint movements a prescription may limit (the keys of the API's `prescription` object).
// The ranges are the server's (its 422 names the human range of a movement).
const MOVEMENTS = [
  'shoulder_flexion_extension',
  'shoulder_abduction_adduction',
  'internal_external_rotation',
  'elbow_flexion_extension',
  'pronation_supination',
];
const BOUNDS = [['min_rad', 'min', 'minimum'], ['max_rad', 'max', 'maximum']];
const rxId = (movement, end) => `pf-rx-${movement}-${end}`;

export async function loadPatients(ctx) {
  try {
    const list = await api.listPatients();
    update({ patients: Array.isArray(list) ? list : [] });
  } catch (e) {
    if (e.status !== 401) ctx.showError(`Could not load patients: ${e.message}`);
  }
}

/** Kept for views/session.js: the server lists a patient's sessions itself now. */
export function rememberSession() {}

let historyToken = 0;
/** The patient's sessions from the server, newest first. */
export async function loadHistory(patientId) {
  const token = ++historyToken;
  if (!patientId) { update({ history: null }); return; }
  let sessions = [];
  let note = '';
  try {
    const list = await api.patientSessions(patientId);
    sessions = Array.isArray(list) ? list : [];
  } catch (e) {
    if (e.status === 401) return;
    note = `Could not load the sessions: ${e.message}`;
  }
  if (token !== historyToken) return;
  update({ history: { patientId, sessions, note } });
}

// ---- the create / edit form ----
let formFor = 'create'; // what the form holds: 'create' or the id of the patient being edited

/** Put a message beside a form field (by API field name); false if the form has no such field. */
function fieldError(name, msg) {
  const form = $('patient-form');
  const el = form.querySelector(`[data-error-for="${CSS.escape(name)}"]`);
  const input = form.querySelector(`[data-field="${CSS.escape(name)}"]`) || $(`pf-${name}`);
  if (input) input.setAttribute('aria-invalid', 'true');
  if (el) { showMsg(el, msg); return true; }
  return false;
}

function clearFormErrors() {
  for (const el of document.querySelectorAll('#patient-form [data-error-for]')) showMsg(el, '');
  for (const el of document.querySelectorAll('#patient-form [aria-invalid]')) el.removeAttribute('aria-invalid');
  showMsg($('patient-form-error'), '');
}

/** One row of the prescription table: movement, min and max in degrees, their messages. */
function prescriptionRow(movement) {
  const label = typeLabel(movement);
  const row = h('div', { class: 'rx-row', dataset: { movement } }, h('span', { class: 'rx-label', text: label }));
  const errors = [];
  for (const [key, end, word] of BOUNDS) {
    row.append(h('input', {
      id: rxId(movement, end), type: 'number', inputmode: 'decimal', step: 'any',
      'aria-label': `${label}, ${word} (°)`, dataset: { field: `prescription.${movement}.${key}`, testid: `rx-${movement}-${end}` },
    }));
    errors.push(h('p', { class: 'field-error', hidden: true, dataset: { errorFor: `prescription.${movement}.${key}`, testid: `rx-error-${movement}-${end}` }, role: 'alert' }));
  }
  row.append(h('p', { class: 'field-error', hidden: true, dataset: { errorFor: `prescription.${movement}` }, role: 'alert' }), ...errors);
  return row;
}

/** An input showing an SI value rounded for display; unchanged, it gives back the exact value. */
function setRounded(input, si, toDisplay) {
  if (typeof si !== 'number') { input.value = ''; delete input.dataset.si; return; }
  input.value = String(Number(toDisplay(si).toFixed(1)));
  input.dataset.si = String(si);
  input.dataset.shown = input.value;
}

function readRounded(input, fromDisplay) {
  const raw = input.value.trim();
  if (input.dataset.si !== undefined && raw === input.dataset.shown) return Number(input.dataset.si);
  return clean(fromDisplay(Number(raw)));
}

function fillForm(p) {
  $('patient-form').reset();
  $('pf-display_name').value = p.display_name || '';
  const side = document.querySelector(`#patient-form input[name="affected_side"][value="${p.affected_side === 'right' ? 'right' : 'left'}"]`);
  if (side) side.checked = true;
  for (const [id, [field, factor]] of Object.entries(NUMERIC)) {
    $(`pf-${id}`).value = typeof p[field] === 'number' ? String(clean(p[field] / factor)) : '';
  }
  $('pf-sex').value = p.sex || '';
  $('pf-notes').value = p.notes || '';
  const rx = p.prescription && typeof p.prescription === 'object' ? p.prescription : {};
  for (const m of MOVEMENTS) {
    for (const [key, end] of BOUNDS) setRounded($(rxId(m, end)), rx[m]?.[key], (v) => v * RAD2DEG);
  }
}

/** The form as an API body (SI) plus client-side errors; editing, empty fields clear (null). */
function readPatientForm(editing) {
  const body = {};
  const errors = {};
  const name = $('pf-display_name').value.trim();
  if (!name) errors.display_name = 'Enter a display name.';
  body.display_name = name;
  body.affected_side = document.querySelector('#patient-form input[name="affected_side"]:checked')?.value || 'left';
  for (const [id, [field, factor]] of Object.entries(NUMERIC)) {
    const raw = $(`pf-${id}`).value.trim();
    if (!raw) { if (editing) body[field] = null; continue; }
    const v = Number(raw);
    if (!Number.isFinite(v)) { errors[id] = 'Enter a number.'; continue; }
    body[field] = factor === 1 ? v : clean(v * factor);
  }
  const sex = $('pf-sex').value;
  if (sex || editing) body.sex = sex || null;
  const notes = $('pf-notes').value.trim();
  if (notes || editing) body.notes = notes || null;
  if (editing) {
    // Only what cannot be sent is refused here; ranges and min < max are the server's.
    const rx = {};
    for (const m of MOVEMENTS) {
      const limit = {};
      for (const [key, end] of BOUNDS) {
        const input = $(rxId(m, end));
        const raw = input.value.trim();
        if (!raw) continue;
        if (!Number.isFinite(Number(raw))) { errors[`prescription.${m}.${key}`] = 'Enter a number of degrees.'; continue; }
        limit[key] = readRounded(input, (v) => v / RAD2DEG);
      }
      if (Object.keys(limit).length) rx[m] = limit;
    }
    body.prescription = rx;
  }
  return { body, errors };
}

function setMode(mode) {
  clearFormErrors();
  if (mode === 'edit') {
    const p = selectedPatient();
    if (!p) return;
    fillForm(p);
    formFor = String(p.id);
  } else if (mode === 'create' && formFor !== 'create') {
    $('patient-form').reset();
    formFor = 'create';
  }
  update({ patientMode: mode });
  if (mode !== 'view') setTimeout(() => $('pf-display_name').focus(), 0);
}

export function initPatients(ctx) {
  $('pf-rx-rows').replaceChildren(...MOVEMENTS.map(prescriptionRow));
  $('patient-search').addEventListener('input', (ev) => update({ patientQuery: ev.target.value }));
  $('patient-new').addEventListener('click', () => setMode('create'));
  $('patient-edit').addEventListener('click', () => setMode('edit'));
  $('patient-form-cancel').addEventListener('click', () => setMode('view'));
  $('patient-use').addEventListener('click', () => ctx.go('session'));
  $('patient-list').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-patient-id]');
    if (!b) return;
    update({ patientId: b.dataset.patientId, patientMode: 'view' });
    loadHistory(b.dataset.patientId);
  });
  $('history-list').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-session-id]');
    if (b) ctx.showSessionSummary(b.dataset.sessionId);
  });
  $('patient-form').addEventListener('input', (ev) => {
    const name = ev.target.dataset?.field || (ev.target.id || '').replace(/^pf-/, '');
    const el = document.querySelector(`#patient-form [data-error-for="${CSS.escape(name)}"]`);
    if (el) showMsg(el, '');
    ev.target.removeAttribute?.('aria-invalid');
  });
  $('patient-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    clearFormErrors();
    const editing = state.patientMode === 'edit' && formFor !== 'create';
    const { body, errors } = readPatientForm(editing);
    if (Object.keys(errors).length) {
      for (const [k, m] of Object.entries(errors)) fieldError(k, m);
      return;
    }
    const btn = $('patient-form-submit');
    btn.disabled = true;
    try {
      if (editing) {
        const p = await api.updatePatient(formFor, body);
        if (p && p.id != null) update({ patients: state.patients.map((x) => (String(x.id) === String(p.id) ? p : x)) });
        else await loadPatients(ctx);
      } else {
        const p = await api.createPatient(body);
        $('patient-form').reset();
        await loadPatients(ctx);
        if (p && p.id != null) {
          if (!state.patients.some((x) => String(x.id) === String(p.id))) update({ patients: [...state.patients, p] });
          update({ patientId: String(p.id), patientQuery: '' });
          $('patient-search').value = '';
          loadHistory(String(p.id));
        }
      }
      setMode('view');
    } catch (e) {
      const rest = [];
      for (const fe of e.fieldErrors) if (!fieldError(fe.field, fe.message)) rest.push(`${fe.field}: ${fe.message}`);
      showMsg($('patient-form-error'), rest.join('; ') || (e.fieldErrors.length ? '' : e.message));
      const first = document.querySelector('#patient-form [aria-invalid="true"]');
      if (first) first.focus();
    } finally {
      btn.disabled = false;
    }
  });
}

// ---- rendering ----

function patientLine(p) {
  const bits = [p.affected_side ? `${p.affected_side} side` : '', p.birth_year ? `born ${p.birth_year}` : ''].filter(Boolean);
  return bits.join(' · ');
}

function fact(dl, label, value, testid) {
  dl.append(h('dt', { text: label }), h('dd', { text: value ?? '—', dataset: testid ? { testid } : undefined }));
}

const deg = (rad) => `${fmtNum(rad * RAD2DEG)}°`;

let listKey = '';
let factsKey = '';
let historyKey = '';
let lastScreen = '';

export function renderPatients(s) {
  // Coming back to the patients screen (e.g. after an exercise): the history is read again.
  if (s.screen === 'patients' && lastScreen && lastScreen !== 'patients' && s.patientId) loadHistory(s.patientId);
  lastScreen = s.screen;

  const q = s.patientQuery.trim().toLowerCase();
  const list = s.patients.filter((p) => !q || String(p.display_name || '').toLowerCase().includes(q) || String(p.id).toLowerCase().includes(q));
  const key = JSON.stringify([list.map((p) => [p.id, p.display_name, p.affected_side, p.birth_year]), s.patientId]);
  if (key !== listKey) {
    listKey = key;
    $('patient-list').replaceChildren(...list.map((p) => h('li', null,
      h('button', { type: 'button', class: 'pick', dataset: { patientId: String(p.id), testid: 'patient-item' }, 'aria-pressed': String(String(p.id) === String(s.patientId)) },
        h('strong', { text: p.display_name || p.id }), h('span', { class: 'muted', text: patientLine(p) })))));
    $('patient-list-empty').hidden = list.length > 0;
  }

  const p = selectedPatient();
  const creating = s.patientMode === 'create' && s.canControl;
  const editing = s.patientMode === 'edit' && s.canControl && !!p && formFor === String(p.id);
  $('patient-form').hidden = !(creating || editing);
  $('patient-detail').hidden = creating || editing;
  $('patient-new').disabled = creating || editing;
  $('patient-form-h').textContent = editing ? `Edit ${p.display_name}` : 'New patient';
  $('patient-form-submit').textContent = editing ? 'Save changes' : 'Create patient';
  $('pf-prescription').hidden = !editing;

  $('patient-none').hidden = !!p;
  $('patient-use').hidden = !p;
  $('patient-edit').hidden = !p;
  $('patient-use').disabled = !!s.session && !!p && String(s.session.patient_id) !== String(p.id);
  $('patient-use').textContent = s.session && p && String(s.session.patient_id) === String(p.id) ? 'Go to the open session' : 'Start a session…';
  $('patient-detail-h').textContent = p ? p.display_name : 'Patient';
  const fk = JSON.stringify(p);
  if (fk !== factsKey) {
    factsKey = fk;
    const dl = $('patient-facts');
    dl.replaceChildren();
    if (p) {
      fact(dl, 'Affected side', p.affected_side);
      fact(dl, 'Birth year', p.birth_year);
      fact(dl, 'Sex', p.sex);
      fact(dl, 'Height', typeof p.height_m === 'number' ? `${Math.round(p.height_m * 1000)} mm` : null);
      fact(dl, 'Body mass', typeof p.mass_kg === 'number' ? `${p.mass_kg} kg` : null);
      fact(dl, 'Upper arm', typeof p.upper_arm_length_m === 'number' ? `${Math.round(p.upper_arm_length_m * 1000)} mm` : null);
      fact(dl, 'Forearm', typeof p.forearm_length_m === 'number' ? `${Math.round(p.forearm_length_m * 1000)} mm` : null);
      fact(dl, 'Notes', p.notes);
      const rx = p.prescription && typeof p.prescription === 'object' ? p.prescription : {};
      const limited = MOVEMENTS.filter((m) => rx[m] && typeof rx[m].min_rad === 'number');
      if (!limited.length) fact(dl, 'Prescription', 'no limits', 'rx-none');
      for (const m of limited) fact(dl, `${typeLabel(m)} limit`, `${deg(rx[m].min_rad)} to ${deg(rx[m].max_rad)}`, `rx-${m}`);
      if (p.updated_at) fact(dl, 'Last edited', fmtDate(p.updated_at));
      fact(dl, 'Id', p.id);
    }
  }

  const hist = s.history && p && String(s.history.patientId) === String(p.id) ? s.history : null;
  const hk = JSON.stringify([p && p.id, hist]);
  if (hk !== historyKey) {
    historyKey = hk;
    $('history-note').textContent = !p ? '' : hist ? hist.note : 'Loading…';
    const items = (hist ? hist.sessions : []).map((ses) => {
      const n = Number(ses.exercise_count) || 0;
      const kinds = (Array.isArray(ses.exercise_types) ? ses.exercise_types : []).map(typeLabel).join(', ');
      const minutes = typeof ses.exercise_minutes === 'number' ? ` · ${fmtNum(ses.exercise_minutes, 2)} min` : '';
      return h('li', null, h('button', { type: 'button', class: 'pick', dataset: { sessionId: ses.id, testid: 'history-item' } },
        h('strong', { text: fmtDate(ses.started_at) }),
        h('span', { class: 'muted', text: `${ses.device_id || ''} · ${ses.state || ''} · ${n} exercise${n === 1 ? '' : 's'}${kinds ? `: ${kinds}` : ''}${minutes}` })));
    });
    if (hist && !items.length) items.push(h('li', { class: 'muted', text: 'No sessions yet.' }));
    $('history-list').replaceChildren(...items);
  }
}
