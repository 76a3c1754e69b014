// Patients: search, list, create (affected side, anthropometrics), details, session history.
import * as api from '../api.js';
import { state, update, selectedPatient } from '../store.js';
import { showMsg, h, fmtDate, typeLabel, modeLabel, clean } from '../format.js';

const $ = (id) => document.getElementById(id);
const HISTORY_KEY = 'exoarm.history';
const HISTORY_MAX = 20;

// form field → [API field, display → SI factor]
const NUMERIC = {
  birth_year: ['birth_year', 1],
  height_m: ['height_m', 0.001],         // mm on screen, as every length
  mass_kg: ['mass_kg', 1],
  upper_arm_length_m: ['upper_arm_length_m', 0.001], // mm on screen
  forearm_length_m: ['forearm_length_m', 0.001],
};

export async function loadPatients(ctx) {
  try {
    const list = await api.listPatients();
    update({ patients: Array.isArray(list) ? list : [] });
  } catch (e) {
    if (e.status !== 401) ctx.showError(`Could not load patients: ${e.message}`);
  }
}

// ---- history: the server has no "sessions of a patient" listing; this tablet remembers its own ----
function readHistory() {
  try { return JSON.parse(localStorage.getItem(HISTORY_KEY) || '{}') || {}; } catch { return {}; }
}

/** Remember a session started on this tablet for its patient's history. */
export function rememberSession(s) {
  if (!s || !s.id || !s.patient_id) return;
  const all = readHistory();
  const list = (all[s.patient_id] || []).filter((x) => x !== s.id);
  list.unshift(s.id);
  all[s.patient_id] = list.slice(0, HISTORY_MAX);
  try { localStorage.setItem(HISTORY_KEY, JSON.stringify(all)); } catch { /* storage full or off */ }
}

let historyToken = 0;
export async function loadHistory(patientId) {
  const token = ++historyToken;
  if (!patientId) { update({ history: null }); return; }
  let ids = readHistory()[patientId] || [];
  let note = 'Sessions started on this tablet (the server does not list a patient\'s sessions yet).';
  let sessions = [];
  try {
    // A server that lists them in the patient record is used as is.
    const p = await api.getPatient(patientId);
    if (p && Array.isArray(p.sessions)) { sessions = p.sessions; note = ''; ids = []; }
  } catch { /* fall back to the local list */ }
  const fetched = await Promise.all(ids.map((id) => api.getSession(id).catch(() => null)));
  sessions = sessions.concat(fetched.filter(Boolean));
  if (token !== historyToken) return;
  update({ history: { patientId, sessions, note } });
}

function setMode(mode) {
  update({ patientMode: mode });
  if (mode === 'create') setTimeout(() => $('pf-display_name').focus(), 0);
}

function clearFormErrors() {
  for (const el of document.querySelectorAll('#patient-form [data-error-for]')) showMsg(el, '');
  for (const el of document.querySelectorAll('#patient-form [aria-invalid]')) el.removeAttribute('aria-invalid');
  showMsg($('patient-form-error'), '');
}

function fieldError(name, msg) {
  const el = document.querySelector(`#patient-form [data-error-for="${name}"]`);
  const input = $(`pf-${name}`);
  if (input) input.setAttribute('aria-invalid', 'true');
  if (el) { showMsg(el, msg); return true; }
  return false;
}

function readPatientForm() {
  const body = {};
  const errors = {};
  const name = $('pf-display_name').value.trim();
  if (!name) errors.display_name = 'Enter a display name.';
  body.display_name = name;
  body.affected_side = document.querySelector('#patient-form input[name="affected_side"]:checked')?.value || 'left';
  for (const [id, [field, factor]] of Object.entries(NUMERIC)) {
    const raw = $(`pf-${id}`).value.trim();
    if (!raw) continue;
    const v = Number(raw);
    if (!Number.isFinite(v)) { errors[id] = 'Enter a number.'; continue; }
    body[field] = factor === 1 ? v : clean(v * factor);
  }
  const sex = $('pf-sex').value;
  if (sex) body.sex = sex;
  const notes = $('pf-notes').value.trim();
  if (notes) body.notes = notes;
  return { body, errors };
}

export function initPatients(ctx) {
  $('patient-search').addEventListener('input', (ev) => update({ patientQuery: ev.target.value }));
  $('patient-new').addEventListener('click', () => setMode('create'));
  $('patient-form-cancel').addEventListener('click', () => { clearFormErrors(); setMode('view'); });
  $('patient-use').addEventListener('click', () => ctx.go('session'));
  $('patient-list').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-patient-id]');
    if (!b) return;
    if (state.session && String(state.session.patient_id) !== b.dataset.patientId) {
      // The open session's patient stays the session's; others can still be looked at.
    }
    update({ patientId: b.dataset.patientId, patientMode: 'view' });
    loadHistory(b.dataset.patientId);
  });
  $('history-list').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-session-id]');
    if (b) ctx.showSessionSummary(b.dataset.sessionId);
  });
  $('patient-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    clearFormErrors();
    const { body, errors } = readPatientForm();
    if (Object.keys(errors).length) {
      for (const [k, m] of Object.entries(errors)) fieldError(k, m);
      return;
    }
    const btn = $('patient-form-submit');
    btn.disabled = true;
    try {
      const p = await api.createPatient(body);
      $('patient-form').reset();
      await loadPatients(ctx);
      if (p && p.id != null) {
        if (!state.patients.some((x) => String(x.id) === String(p.id))) update({ patients: [...state.patients, p] });
        update({ patientId: String(p.id), patientQuery: '' });
        $('patient-search').value = '';
        loadHistory(String(p.id));
      }
      setMode('view');
    } catch (e) {
      const rest = [];
      for (const fe of e.fieldErrors) if (!fieldError(fe.field, fe.message)) rest.push(`${fe.field}: ${fe.message}`);
      showMsg($('patient-form-error'), rest.join('; ') || (e.fieldErrors.length ? '' : e.message));
    } finally {
      btn.disabled = false;
    }
  });
}

function patientLine(p) {
  const bits = [p.affected_side ? `${p.affected_side} side` : '', p.birth_year ? `born ${p.birth_year}` : ''].filter(Boolean);
  return bits.join(' · ');
}

function fact(dl, label, value) {
  dl.append(h('dt', { text: label }), h('dd', { text: value ?? '—' }));
}

let listKey = '';
let factsKey = '';
let historyKey = '';

export function renderPatients(s) {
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

  const creating = s.patientMode === 'create' && s.canControl;
  $('patient-form').hidden = !creating;
  $('patient-detail').hidden = creating;
  $('patient-new').disabled = creating;

  const p = selectedPatient();
  $('patient-none').hidden = !!p;
  $('patient-use').hidden = !p;
  $('patient-use').disabled = !!s.session && !!p && String(s.session.patient_id) !== String(p.id);
  $('patient-use').textContent = s.session && p && String(s.session.patient_id) === String(p.id) ? 'Go to the open session' : 'Start a session…';
  $('patient-edit-note').hidden = !p;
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
      fact(dl, 'Id', p.id);
    }
  }

  const hist = s.history && p && String(s.history.patientId) === String(p.id) ? s.history : null;
  const hk = JSON.stringify([p && p.id, hist]);
  if (hk !== historyKey) {
    historyKey = hk;
    $('history-note').textContent = !p ? '' : hist ? hist.note : 'Loading…';
    const items = (hist ? hist.sessions : []).map((ses) => {
      const exs = Array.isArray(ses.exercises) ? ses.exercises : [];
      const kinds = [...new Set(exs.map((e) => `${typeLabel(e.type)} (${modeLabel(e.mode)})`))].join(', ');
      return h('li', null, h('button', { type: 'button', class: 'pick', dataset: { sessionId: ses.id, testid: 'history-item' } },
        h('strong', { text: fmtDate(ses.started_at) }),
        h('span', { class: 'muted', text: `${ses.device_id || ''} · ${ses.state || ''} · ${exs.length} exercise${exs.length === 1 ? '' : 's'}${kinds ? `: ${kinds}` : ''}` })));
    });
    if (hist && !items.length) items.push(h('li', { class: 'muted', text: 'No sessions yet.' }));
    $('history-list').replaceChildren(...items);
  }
}
