// Device picker and device info (model, state, actuated vs measured DoFs), plus the selected
// device's details (geometry, limits, force channels) and exercise catalogue.
import * as api from '../api.js';
import { state, update, selectedDevice } from '../store.js';
import { showMsg, h, dofLabel, fmtSi } from '../format.js';

const $ = (id) => document.getElementById(id);

export const MODEL_NAMES = {
  assiston_arm: 'AssistOn-Arm',
  overconstrained_5dof: 'Overconstrained 5-DoF',
};
export const modelName = (m) => MODEL_NAMES[m] || m || 'unknown model';

export async function loadDevices(ctx) {
  try {
    const list = await api.listDevices();
    const devices = Array.isArray(list) ? list : [];
    const patch = { devices };
    const cur = devices.find((d) => String(d.id) === String(state.deviceId));
    if (cur && !state.deviceStateLive) patch.deviceState = cur.state;
    if (cur && 'protective_stop' in cur) patch.protectiveStop = cur.protective_stop || null;
    update(patch);
    showMsg($('device-error'), '');
  } catch (e) {
    if (e.status !== 401) showMsg($('device-error'), `Could not load devices: ${e.message}`);
  }
}

/** Re-read one device (its state and details) after an action or a reconnect; returns it. */
export async function refreshDevice(id) {
  try {
    const d = await api.getDevice(id);
    if (!d || String(id) !== String(state.deviceId)) return null;
    const devices = state.devices.map((x) => (String(x.id) === String(id) ? { ...x, ...d } : x));
    // The socket only reports changes of a protective stop: the one in progress comes from here.
    update({
      devices, deviceDetail: d, deviceState: state.deviceStateLive ? state.deviceState : (d.state ?? state.deviceState),
      protectiveStop: d.protective_stop || null,
    });
    return d;
  } catch { /* the status pill shows the connection problem */ }
  return null;
}

/** The selected device's exercise catalogue (every type × mode with parameter specs). */
export async function loadCatalog(id) {
  try {
    // The ranges shown are human ∩ device ∩ the patient's prescription.
    const c = await api.deviceExercises(id, state.session ? state.session.patient_id : state.patientId);
    if (String(id) === String(state.deviceId)) update({ catalog: c });
  } catch (e) {
    if (e.status !== 401 && String(id) === String(state.deviceId)) showMsg($('device-error'), `Could not load the exercises of ${id}: ${e.message}`);
  }
}

export function initDevices(ctx) {
  $('device-list').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-device-id]');
    if (b && !b.disabled) ctx.selectDevice(b.dataset.deviceId);
  });
  $('device-refresh').addEventListener('click', async () => {
    await loadDevices(ctx);
    if (state.deviceId) refreshDevice(state.deviceId);
  });
}

const dofCount = (d) => {
  const dofs = Array.isArray(d.dofs) ? d.dofs : [];
  const a = dofs.filter((x) => x.kind === 'actuated').length;
  return `${a} actuated, ${dofs.length - a} measured`;
};

let listKey = '';
let dofKey = '';

export function renderDevices(s) {
  const key = JSON.stringify([s.devices.map((d) => [d.id, d.model, d.state, d.session_id]), s.deviceId, s.session && s.session.id,
    String(s.deviceId) && s.deviceState]);
  if (key !== listKey) {
    listKey = key;
    // With a session open its device is the only one that matters.
    const shown = s.session && s.canControl ? s.devices.filter((d) => String(d.id) === String(s.deviceId)) : s.devices;
    $('device-list').replaceChildren(...shown.map((d) => {
      const selected = String(d.id) === String(s.deviceId);
      const st = selected && s.deviceState ? s.deviceState : d.state;
      const busy = d.session_id && (!s.session || String(d.session_id) !== String(s.session.id));
      return h('li', null, h('button', {
        type: 'button', class: 'pick device-pick', 'aria-pressed': String(selected),
        disabled: !!s.session && s.canControl && !selected, dataset: { deviceId: String(d.id), testid: 'device-item' },
      },
      h('strong', { text: `${modelName(d.model)} · ${d.id}` }),
      h('span', { class: 'device-line' },
        h('span', { class: 'state-chip', dataset: { state: st || 'unknown' }, text: st || 'unknown' }),
        ` ${dofCount(d)}${busy ? ' · in use by another session' : ''}`)));
    }));
  }

  const d = selectedDevice();
  $('device-info').hidden = !d;
  if (!d) return;
  const dofs = Array.isArray(d.dofs) ? d.dofs : [];
  const dk = JSON.stringify(dofs);
  if (dk !== dofKey) {
    dofKey = dk;
    const rows = [...dofs].sort((a, b) => (a.kind === b.kind ? 0 : a.kind === 'actuated' ? -1 : 1)).map((x) => h('tr', { dataset: { dof: x.name, kind: x.kind } },
      h('td', null, h('span', { text: dofLabel(x.name) }), h('code', { text: x.name })),
      h('td', null, h('span', { class: `kind kind-${x.kind}`, text: x.kind === 'actuated' ? 'Actuated' : 'Measured' })),
      h('td', { class: 'num', text: `${fmtSi(x.min, x.unit)} … ${fmtSi(x.max, x.unit)}` })));
    $('dof-rows').replaceChildren(...rows);
    $('dof-summary').textContent = dofCount(d);
  }
  const det = $('device-info');
  const open = !s.session;
  if (det.dataset.auto !== String(open)) { det.dataset.auto = String(open); det.open = open; }
}
