// Top bar: screens, user and role, telemetry connection, device state, what is open.
import { selectedDevice, sessionPatient, exerciseActive } from '../store.js';
import { typeLabel } from '../format.js';

const $ = (id) => document.getElementById(id);

const CONN_TEXT = {
  offline: 'No device',
  connecting: 'Connecting…',
  live: 'Live',
  stale: 'No data — not live',
};

export function renderTopbar(s) {
  $('current-user').textContent = s.user ? s.user.username : '';
  $('current-role').textContent = s.user ? s.user.role : '';
  for (const b of document.querySelectorAll('.tab')) {
    const on = b.dataset.screen === s.screen;
    b.setAttribute('aria-current', on ? 'page' : 'false');
  }

  const conn = $('connection-status');
  const st = s.conn.status;
  conn.dataset.state = st;
  conn.textContent = st === 'lost'
    ? `Connection lost · retry ${s.conn.retryInS} s`
    : (CONN_TEXT[st] || st);

  const ds = $('device-state');
  const dev = selectedDevice();
  const known = s.deviceState || (dev && dev.state) || null;
  ds.dataset.state = dev && known ? known : 'unknown';
  ds.textContent = !dev ? 'Device: —'
    : `${dev.id}: ${known || 'unknown'}${s.deviceStateLive ? '' : ' (last known)'}`;

  const p = sessionPatient();
  const bits = [];
  if (p) bits.push(p.display_name);
  if (s.session) bits.push('session open');
  if (exerciseActive(s.exercise)) bits.push(`${typeLabel(s.exercise.type)} ${s.exercise.state}`);
  $('context-line').textContent = bits.join(' · ');
}
