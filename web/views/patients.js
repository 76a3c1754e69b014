// Patient picker and "new patient" form.
import * as api from '../api.js';
import { state, update, selectedPatient } from '../store.js';
import { showMsg } from '../format.js';

const $ = (id) => document.getElementById(id);

export async function loadPatients(ctx) {
  try {
    const list = await api.listPatients();
    update({ patients: Array.isArray(list) ? list : [] });
  } catch (e) {
    if (e.status !== 401) ctx.showError(`Could not load patients: ${e.message}`);
  }
}

function setFormOpen(open) {
  $('patient-create-form').hidden = !open;
  $('patient-new-toggle').setAttribute('aria-expanded', String(open));
  if (open) $('patient-name').focus();
}

export function initPatients(ctx) {
  $('patient-select').addEventListener('change', (ev) => update({ patientId: ev.target.value }));
  $('patient-new-toggle').addEventListener('click', () => setFormOpen($('patient-create-form').hidden));
  $('patient-create-cancel').addEventListener('click', () => setFormOpen(false));
  $('patient-create-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const err = $('patient-create-error');
    const name = $('patient-name').value.trim();
    const side = $('patient-side').value;
    if (!name) { showMsg(err, 'Enter a display name.'); $('patient-name').focus(); return; }
    const btn = $('patient-create-submit');
    btn.disabled = true;
    showMsg(err, '');
    try {
      const p = await api.createPatient({ display_name: name, affected_side: side });
      $('patient-name').value = '';
      setFormOpen(false);
      await loadPatients(ctx);
      if (p && p.id != null) {
        if (!state.patients.some((x) => String(x.id) === String(p.id))) update({ patients: [...state.patients, p] });
        update({ patientId: String(p.id) });
      }
    } catch (e) {
      const fe = e.fieldErrors.map((f) => `${f.field}: ${f.message}`).join('; ');
      showMsg(err, fe || e.message);
    } finally {
      btn.disabled = false;
    }
  });
}

export function renderPatients(s) {
  const sel = $('patient-select');
  const key = JSON.stringify(s.patients.map((p) => [p.id, p.display_name, p.affected_side]));
  if (sel.dataset.key !== key) {
    sel.dataset.key = key;
    sel.replaceChildren(new Option('— choose a patient —', ''));
    for (const p of s.patients) {
      const side = p.affected_side ? ` (${p.affected_side})` : '';
      sel.add(new Option(`${p.display_name ?? p.id}${side}`, String(p.id)));
    }
  }
  if (sel.value !== String(s.patientId || '')) sel.value = String(s.patientId || '');
  // The patient is fixed while a session is open.
  sel.disabled = !!s.session;
  $('patient-new-toggle').disabled = !!s.session;
  const p = selectedPatient();
  $('patient-info').textContent = p ? `Affected side: ${p.affected_side || '—'} · id ${p.id}` : '';
}
