// Deadman heartbeats from a dedicated Worker: {"type":"heartbeat"} every 200 ms on a telemetry
// WebSocket of the device, so a busy page (a long layout, garbage collection, a loaded tablet)
// cannot starve them — timers on the page's main thread were seen 415 ms late, and the server
// holds the exercise after 500 ms without a beat.
//
// Why the Worker owns a socket of its own: a WebSocket cannot be handed to a Worker (it is not
// transferable) and `send` on the page's socket runs on the main thread, which is exactly what
// gets starved. So the Worker opens the same endpoint at rate_hz=1 (the least data the server
// sends; same origin, so the login cookie goes with the handshake and its beats count for the
// login that started the exercise) and ignores what comes in, apart from noticing silence.
//
// It must not beat for a page that is really dead (hung script, frozen tab): the page posts
// {"type":"alive"} every ~250 ms, and beats go out only while the last one is younger than
// ALIVE_MAX_MS. A page stuck for longer lets the server's deadman hold the arm, as it should.
//
// Messages from the page: {type:'connect', url} · {type:'alive'} · {type:'retry'} · {type:'stop'}.
// To the page: {type:'status', open, beats, withheld} on every change of `open` and every second.
'use strict';

const BEAT_MS = 200;
const ALIVE_MAX_MS = 1500;
const SILENT_MS = 5000;        // the server sends something every second even when idle
const BACKOFF_MIN_MS = 500;
const BACKOFF_MAX_MS = 10000;
const STATUS_EVERY_MS = 1000;

let url = null;
let ws = null;
let open = false;
let attempt = 0;
let retryTimer = null;
let lastAlive = -Infinity;
let lastMsgAt = 0;
let beats = 0;
let withheld = 0;            // beats not sent because the page stopped saying it is alive
let lastStatusAt = 0;

function status(force) {
  const now = performance.now();
  if (!force && now - lastStatusAt < STATUS_EVERY_MS) return;
  lastStatusAt = now;
  self.postMessage({ type: 'status', open, beats, withheld });
}

function closeSocket() {
  const s = ws;
  ws = null;
  if (open) { open = false; status(true); }
  if (s) {
    s.onopen = s.onmessage = s.onclose = s.onerror = null;
    try { s.close(1000); } catch { /* already closing */ }
  }
}

function scheduleRetry() {
  clearTimeout(retryTimer);
  const base = Math.min(BACKOFF_MAX_MS, BACKOFF_MIN_MS * 2 ** attempt);
  attempt += 1;
  retryTimer = setTimeout(connect, Math.round(base * (0.8 + Math.random() * 0.4)));
}

function connect() {
  clearTimeout(retryTimer);
  retryTimer = null;
  closeSocket();
  if (!url) return;
  let s;
  try { s = new WebSocket(url); } catch { scheduleRetry(); return; }
  ws = s;
  s.onopen = () => {
    if (s !== ws) return;
    open = true;
    attempt = 0;
    lastMsgAt = performance.now();
    beat(); // at once: a reconnect should not wait for the next tick
    status(true);
  };
  s.onmessage = () => { lastMsgAt = performance.now(); };
  s.onerror = () => { /* onclose follows */ };
  s.onclose = () => {
    if (s !== ws) return;
    closeSocket();
    if (url) scheduleRetry();
  };
}

function beat() {
  if (!ws || !open) return;
  if (performance.now() - lastAlive > ALIVE_MAX_MS) { withheld += 1; return; }
  try { ws.send('{"type":"heartbeat"}'); beats += 1; } catch { /* closing: onclose reconnects */ }
}

setInterval(() => {
  beat();
  // An open but silent socket is a dead one (a half-open TCP connection): start over.
  if (ws && open && performance.now() - lastMsgAt > SILENT_MS) { closeSocket(); scheduleRetry(); }
  status(false);
}, BEAT_MS);

self.onmessage = (ev) => {
  const m = ev.data || {};
  switch (m.type) {
    case 'alive':
      lastAlive = performance.now();
      break;
    case 'connect':
      url = typeof m.url === 'string' ? m.url : null;
      attempt = 0;
      lastAlive = performance.now();
      connect();
      break;
    case 'retry': // the page's own socket is back: no need to sit out our backoff
      if (url && !ws) { attempt = 0; connect(); }
      break;
    case 'stop':
      url = null;
      clearTimeout(retryTimer);
      retryTimer = null;
      closeSocket();
      break;
    default:
      break;
  }
};
