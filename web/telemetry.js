// Telemetry WebSocket client: automatic reconnect with exponential backoff, a watchdog so data
// is never presented as live when nothing has arrived recently (the server sends samples even
// when idle), and the deadman heartbeat.
//
// Heartbeats (an operator's, every 200 ms; the server holds the exercise after 500 ms without
// one) come from a dedicated Worker (heartbeat-worker.js) with a socket of its own, because
// timers on this thread are starved on a busy tablet. This thread only tells the Worker that the
// page is alive (every 250 ms, and on incoming messages: those are not throttled in a background
// tab as timers are); the Worker stops beating when that goes quiet for 1.5 s. Without Worker
// support the page's own socket beats, as before.

import { telemetryWsUrl } from './api.js';

const HEARTBEAT_MS = 200;       // fallback beats on this thread (no Worker)
const ALIVE_MS = 250;           // "the page is alive" to the Worker
const STALE_MS = 1000;          // no message for this long → "stale"
const BACKOFF_MIN_MS = 500;
const BACKOFF_MAX_MS = 10000;
const WORKER_URL = '/heartbeat-worker.js';

/** Where the heartbeats come from now, read by the browser test. */
export const heartbeatStats = { source: 'none', open: false, beats: 0, withheld: 0 };
window.exoarmHeartbeat = heartbeatStats;

/** The heartbeat Worker of one page: started on the first connect, reused after. */
class Beater {
  constructor() {
    this.worker = null;
    this.failed = false;     // no Worker here (or its script would not load): beat on the page
    this.aliveTimer = null;
    this.lastAlive = 0;
  }

  get usable() { return !this.failed; }

  _worker() {
    if (this.worker || this.failed) return this.worker;
    try {
      this.worker = new Worker(WORKER_URL);
    } catch {
      this.failed = true;
      return null;
    }
    this.worker.onmessage = (ev) => {
      const m = ev.data || {};
      if (m.type !== 'status') return;
      Object.assign(heartbeatStats, { source: 'worker', open: !!m.open, beats: m.beats, withheld: m.withheld });
    };
    this.worker.onerror = () => {
      // The script failed to load or threw: fall back to beats on this thread.
      try { this.worker.terminate(); } catch { /* gone */ }
      this.worker = null;
      this.failed = true;
      heartbeatStats.source = 'page';
    };
    return this.worker;
  }

  start(deviceId) {
    const w = this._worker();
    if (!w) { heartbeatStats.source = 'page'; return; }
    w.postMessage({ type: 'connect', url: telemetryWsUrl(deviceId, 1) });
    clearInterval(this.aliveTimer);
    this.aliveTimer = setInterval(() => this.alive(true), ALIVE_MS);
  }

  /** The page is running; `force` from the timer, else at most every 100 ms (per message). */
  alive(force) {
    if (!this.worker) return;
    const now = performance.now();
    if (!force && now - this.lastAlive < 100) return;
    this.lastAlive = now;
    this.worker.postMessage({ type: 'alive' });
  }

  retry() { if (this.worker) this.worker.postMessage({ type: 'retry' }); }

  stop() {
    clearInterval(this.aliveTimer);
    this.aliveTimer = null;
    if (this.worker) this.worker.postMessage({ type: 'stop' });
    Object.assign(heartbeatStats, { open: false });
  }
}

export class TelemetryClient {
  /**
   * @param {object} h handlers
   *   onStatus({status, retryInS, gaps})  status: connecting|live|stale|lost|offline
   *   onSamples(samples, msg)  onState(state, msg)  onEvent(msg)  onExercise(msg)
   *   onProtectiveStop(stop|null, msg)  — a protective stop began, came to hold or ended
   *   onDisconnect()  — after a failed/closed connection (e.g. to re-check auth)
   *   beats()  — true if this login's heartbeats matter (operators); default true
   */
  constructor(h) {
    this.h = h;
    this.deviceId = null;
    this.ws = null;
    this.status = 'offline';
    this.attempt = 0;
    this.lastMsgAt = 0;
    this.lastSeq = null;
    this.gaps = 0;
    this.retryAt = 0;
    this.heartbeatTimer = null;
    this.watchdogTimer = null;
    this.retryTimer = null;
    this.beater = new Beater();
  }

  /** Connect to a device's telemetry (closing any previous connection). */
  connect(deviceId, rateHz = 50) {
    this.stop();
    this.deviceId = deviceId;
    this.rateHz = rateHz;
    this.attempt = 0;
    this.watchdogTimer = setInterval(() => this._watchdog(), 250);
    if (this.h.beats ? this.h.beats() : true) this.beater.start(deviceId);
    this._open();
  }

  /** Close and stop reconnecting. */
  stop() {
    this.deviceId = null;
    clearInterval(this.watchdogTimer); this.watchdogTimer = null;
    clearTimeout(this.retryTimer); this.retryTimer = null;
    this.beater.stop();
    this._closeSocket();
    this._setStatus('offline');
  }

  _open() {
    if (this.deviceId == null) return;
    this.lastSeq = null;
    this._setStatus('connecting');
    let ws;
    try {
      ws = new WebSocket(telemetryWsUrl(this.deviceId, this.rateHz));
    } catch (e) {
      this._scheduleRetry();
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      if (ws !== this.ws) return;
      this.lastMsgAt = performance.now(); // grace period until the first message
      this._heartbeat();
      this.heartbeatTimer = setInterval(() => this._heartbeat(), HEARTBEAT_MS);
    };
    ws.onmessage = (ev) => { if (ws === this.ws) this._onMessage(ev.data); };
    ws.onerror = () => { /* onclose follows */ };
    ws.onclose = () => {
      if (ws !== this.ws) return;
      this._closeSocket();
      if (this.deviceId == null) return;
      this._scheduleRetry();
      if (this.h.onDisconnect) this.h.onDisconnect();
    };
  }

  /** Beats on this thread only where the Worker cannot run (see the top of this file). */
  _heartbeat() {
    if (this.beater.usable || !(this.h.beats ? this.h.beats() : true)) return;
    const ws = this.ws;
    if (ws && ws.readyState === WebSocket.OPEN) {
      try { ws.send('{"type":"heartbeat"}'); } catch { /* closing */ }
    }
  }

  _onMessage(data) {
    let msg;
    try { msg = JSON.parse(data); } catch { return; }
    if (!msg || typeof msg !== 'object') return;
    this.lastMsgAt = performance.now();
    this.beater.alive(false);
    if (this.status !== 'live') {
      this.attempt = 0; // a working connection resets the backoff
      this.beater.retry();
      this._setStatus('live');
    }
    switch (msg.type) {
      case 'telemetry': {
        if (typeof msg.seq === 'number') {
          if (this.lastSeq !== null && msg.seq !== this.lastSeq + 1) {
            this.gaps += 1;
            if (this.h.onGap) this.h.onGap(this.lastSeq, msg.seq);
          }
          this.lastSeq = msg.seq;
        }
        if (Array.isArray(msg.samples) && msg.samples.length) this.h.onSamples?.(msg.samples, msg);
        break;
      }
      case 'state':
        if (typeof msg.state === 'string') this.h.onState?.(msg.state, msg);
        break;
      case 'event':
        this.h.onEvent?.(msg);
        break;
      case 'exercise': // server extension: an exercise ended (completed|stopped|aborted)
        this.h.onExercise?.(msg);
        break;
      case 'protective_stop': // {stop: null | {kind, held, resumable, actions, ...}}
        this.h.onProtectiveStop?.(msg.stop && typeof msg.stop === 'object' ? msg.stop : null, msg);
        break;
      default:
        break; // unknown message types are ignored (forward compatible)
    }
  }

  _watchdog() {
    const now = performance.now();
    if (this.status === 'live' && now - this.lastMsgAt > STALE_MS) {
      this._setStatus('stale');
    } else if (this.status === 'connecting' && this.ws && this.ws.readyState === WebSocket.OPEN &&
               now - this.lastMsgAt > 3 * STALE_MS) {
      // open but silent: treat as stale so the UI does not look live
      this._setStatus('stale');
    } else if (this.status === 'stale' && this.ws && now - this.lastMsgAt > 5 * STALE_MS) {
      // silent for too long: drop it and reconnect
      try { this.ws.close(4000, 'stale'); } catch { /* ignore */ }
      this._closeSocket();
      this._scheduleRetry();
    } else if (this.status === 'lost') {
      this._emit(); // refresh the countdown
    }
  }

  _scheduleRetry() {
    clearTimeout(this.retryTimer);
    const base = Math.min(BACKOFF_MAX_MS, BACKOFF_MIN_MS * 2 ** this.attempt);
    const delay = Math.round(base * (0.8 + Math.random() * 0.4));
    this.attempt += 1;
    this.retryAt = performance.now() + delay;
    this._setStatus('lost');
    this.retryTimer = setTimeout(() => this._open(), delay);
  }

  _closeSocket() {
    clearInterval(this.heartbeatTimer); this.heartbeatTimer = null;
    const ws = this.ws;
    this.ws = null;
    if (ws) {
      ws.onopen = ws.onmessage = ws.onclose = ws.onerror = null;
      if (ws.readyState === WebSocket.OPEN || ws.readyState === WebSocket.CONNECTING) {
        try { ws.close(1000); } catch { /* ignore */ }
      }
    }
  }

  _setStatus(s) {
    const changed = s !== this.status;
    this.status = s;
    if (changed || s === 'lost') this._emit();
  }

  _emit() {
    const retryInS = this.status === 'lost' ? Math.max(0, Math.ceil((this.retryAt - performance.now()) / 1000)) : 0;
    this.h.onStatus?.({ status: this.status, retryInS, gaps: this.gaps });
  }
}
