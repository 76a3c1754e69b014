// Top bar: user, role, telemetry connection and device state.
import { selectedDevice } from '../store.js';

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

  const conn = $('connection-status');
  const st = s.conn.status;
  conn.dataset.state = st;
  conn.textContent = st === 'lost'
    ? `Connection lost — retry in ${s.conn.retryInS} s`
    : (CONN_TEXT[st] || st);

  const ds = $('device-state');
  const dev = selectedDevice();
  const known = s.deviceState || (dev && dev.state) || null;
  ds.dataset.state = dev && known ? known : 'unknown';
  ds.textContent = !dev ? 'Device: —'
    : `Device: ${known || 'unknown'}${s.deviceStateLive ? '' : ' (last known)'}`;
}
