// Results of the session's finished exercises: stored metrics + telemetry CSV link.
import * as api from '../api.js';
import { exerciseActive } from '../store.js';
import { metricRows, humanize } from '../format.js';

const $ = (id) => document.getElementById(id);

function paramsText(ex) {
  const p = ex.params || {};
  const parts = [];
  if (p.pattern) parts.push(humanize(p.pattern));
  if (typeof p.amplitude_m === 'number') parts.push(`${+(p.amplitude_m * 1000).toFixed(2)} mm`);
  if (typeof p.frequency_hz === 'number') parts.push(`${p.frequency_hz} Hz`);
  if (typeof p.repetitions === 'number') parts.push(`${p.repetitions} reps`);
  if (typeof p.duration_s === 'number') parts.push(`${p.duration_s} s`);
  if (ex.mode) parts.push(humanize(ex.mode));
  return parts.join(' · ');
}

function renderOne(sessionId, ex, latest) {
  const box = document.createElement('article');
  box.className = 'exercise-result';
  box.dataset.exerciseId = String(ex.id);
  if (latest) box.dataset.testid = 'metrics-latest';
  const h = document.createElement('h3');
  h.textContent = `${humanize(ex.type || 'exercise')} ${ex.id} — ${ex.state || ''}`;
  const sub = document.createElement('p');
  sub.className = 'muted';
  sub.textContent = [paramsText(ex), ex.ended_at ? `ended ${new Date(ex.ended_at).toLocaleTimeString()}` : ''].filter(Boolean).join(' · ');
  box.append(h, sub);

  const rows = metricRows(ex.metrics);
  if (rows.length) {
    const dl = document.createElement('dl');
    dl.className = 'metrics';
    if (latest) dl.id = 'metrics-table';
    dl.dataset.testid = latest ? 'metrics-table' : 'metrics';
    for (const r of rows) {
      const dt = document.createElement('dt');
      dt.textContent = r.unit ? `${r.label} (${r.unit})` : r.label;
      dt.title = r.key;
      const dd = document.createElement('dd');
      dd.textContent = r.value;
      dd.dataset.key = r.key;
      dl.append(dt, dd);
    }
    box.append(dl);
  } else {
    const p = document.createElement('p');
    p.textContent = 'Metrics are being computed…';
    p.className = 'muted';
    box.append(p);
  }
  const a = document.createElement('a');
  a.className = 'csv-link';
  a.href = api.telemetryCsvUrl(sessionId, ex.id);
  a.download = `session-${sessionId}-exercise-${ex.id}-telemetry.csv`;
  a.textContent = 'Download telemetry (CSV)';
  if (latest) { a.id = 'telemetry-csv-link'; a.dataset.testid = 'telemetry-csv'; }
  box.append(a);
  return box;
}

let lastKey = '';

export function renderMetrics(s) {
  const r = s.results;
  const done = r ? r.exercises.filter((e) => !exerciseActive(e)) : [];
  const key = JSON.stringify([r && r.sessionId, done]);
  if (key === lastKey) return;
  lastKey = key;
  $('metrics-panel').hidden = done.length === 0;
  const list = $('metrics-list');
  list.replaceChildren(...done.slice().reverse().map((e, i) => renderOne(r.sessionId, e, i === 0)));
}
