// Device picker and device info (model, state, actuated vs measured DoFs).
import * as api from '../api.js';
import { state, update, selectedDevice } from '../store.js';
import { showMsg, fmtNum } from '../format.js';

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
    update(patch);
    showMsg($('device-error'), '');
    // Pick the only device automatically.
    if (!state.deviceId && devices.length === 1) ctx.selectDevice(String(devices[0].id));
  } catch (e) {
    if (e.status !== 401) showMsg($('device-error'), `Could not load devices: ${e.message}`);
  }
}

/** Re-read one device (its state) after an action or a reconnect. */
export async function refreshDevice(id) {
  try {
    const d = await api.getDevice(id);
    if (!d || String(id) !== String(state.deviceId)) return;
    const devices = state.devices.map((x) => (String(x.id) === String(id) ? { ...x, ...d } : x));
    update({ devices, deviceState: d.state ?? state.deviceState });
  } catch { /* the banner/status shows the connection problem */ }
}

export function initDevices(ctx) {
  $('device-select').addEventListener('change', (ev) => ctx.selectDevice(ev.target.value));
  $('device-refresh').addEventListener('click', () => loadDevices(ctx));
}

function dofItem(d) {
  const li = document.createElement('li');
  const code = document.createElement('code');
  code.textContent = d.name;
  li.append(code);
  const range = (typeof d.min === 'number' && typeof d.max === 'number') ? ` ${fmtNum(d.min)} … ${fmtNum(d.max)}` : '';
  li.append(`${range} ${d.unit || ''}`.trimEnd());
  li.dataset.dof = d.name;
  return li;
}

export function renderDevices(s) {
  const sel = $('device-select');
  const key = JSON.stringify(s.devices.map((d) => [d.id, d.model, d.state]));
  if (sel.dataset.key !== key) {
    sel.dataset.key = key;
    sel.replaceChildren(new Option('— choose a device —', ''));
    for (const d of s.devices) sel.add(new Option(`${modelName(d.model)} · ${d.id} (${d.state})`, String(d.id)));
  }
  if (sel.value !== String(s.deviceId || '')) sel.value = String(s.deviceId || '');
  sel.disabled = !!s.session; // the session's device is fixed

  const d = selectedDevice();
  $('device-info').hidden = !d;
  if (!d) return;
  $('device-model').textContent = modelName(d.model);
  $('device-model').dataset.model = d.model || '';
  $('device-state-text').textContent = s.deviceState || d.state || 'unknown';
  const dofs = Array.isArray(d.dofs) ? d.dofs : [];
  const dkey = JSON.stringify(dofs);
  const det = $('device-dofs');
  if (det.dataset.key !== dkey) {
    det.dataset.key = dkey;
    const act = dofs.filter((x) => x.kind === 'actuated');
    const mea = dofs.filter((x) => x.kind !== 'actuated');
    $('device-dofs-actuated').replaceChildren(...act.map(dofItem));
    $('device-dofs-measured').replaceChildren(...mea.map(dofItem));
    $('device-dofs-summary').textContent = `${act.length} actuated, ${mea.length} measured`;
  }
}
