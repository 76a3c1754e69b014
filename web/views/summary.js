// Exercise summary: the stored metrics of the session's finished exercises with plain-language
// labels (mm and degrees), the prescription, the session's safety events, the telemetry CSV.
import * as api from '../api.js';
import { exerciseActive } from '../store.js';
import {
  h, metricRows, paramLabel, optionLabel, fmtSi, unitOfKey, typeLabel, modeLabel, fmtDate, eventLabel,
} from '../format.js';

const $ = (id) => document.getElementById(id);

const OUTCOME = {
  completed: 'Completed', stopped: 'Stopped by the therapist', aborted: 'Aborted by a safety stop',
  interrupted: 'Interrupted (server restart)',
};

function paramsText(p) {
  return Object.entries(p || {}).map(([k, v]) => {
    const val = typeof v === 'number' ? fmtSi(v, unitOfKey(k).unit) : optionLabel(String(v));
    return `${paramLabel(k)} ${val}`;
  }).join(' · ');
}

function renderOne(sessionId, ex, latest) {
  const box = h('article', { class: 'exercise-result', dataset: { exerciseId: String(ex.id), state: ex.state || '', testid: latest ? 'metrics-latest' : 'metrics-item' } });
  box.append(h('h3', { text: `${typeLabel(ex.type)} · ${modeLabel(ex.mode)} — ${OUTCOME[ex.state] || ex.state || ''}` }));
  box.append(h('p', { class: 'muted', text: [paramsText(ex.params), ex.ended_at ? `ended ${fmtDate(ex.ended_at)}` : ''].filter(Boolean).join(' · ') }));
  const rows = metricRows(ex.metrics);
  if (rows.length) {
    const dl = h('dl', { class: 'metrics', dataset: { testid: latest ? 'metrics-table' : 'metrics' } });
    for (const r of rows) {
      const dd = h('dd', { dataset: { key: r.key } });
      if (r.parts && r.parts.length) {
        dd.append(h('ul', { class: 'parts' }, ...r.parts.map((p) => h('li', { dataset: { key: p.key } }, `${p.label}: `, h('strong', { text: p.value })))));
      } else {
        dd.textContent = r.value;
      }
      dl.append(h('dt', { text: r.label, title: r.key }), dd);
    }
    box.append(dl);
  } else {
    box.append(h('p', { class: 'muted', text: 'Metrics are being computed…' }));
  }
  box.append(h('a', {
    class: 'csv-link', href: api.telemetryCsvUrl(sessionId, ex.id), download: `session-${sessionId}-exercise-${ex.id}-telemetry.csv`,
    text: 'Download telemetry (CSV)', dataset: latest ? { testid: 'telemetry-csv' } : undefined,
  }));
  return box;
}

let lastKey = '';

export function renderSummary(s) {
  const r = s.results;
  const done = r ? r.exercises.filter((e) => !exerciseActive(e)) : [];
  const events = r && Array.isArray(r.safety_events) ? r.safety_events : [];
  const key = JSON.stringify([r && r.sessionId, done, events]);
  $('summary-badge').hidden = !s.summaryUnseen;
  if (key === lastKey) return;
  lastKey = key;
  $('summary-empty').hidden = done.length > 0;
  const list = $('summary-list');
  const items = done.slice().reverse().map((e, i) => renderOne(r.sessionId, e, i === 0));
  if (r && r.sessionId && (s.session ? String(s.session.id) !== String(r.sessionId) : true)) {
    items.unshift(h('p', { class: 'notice', text: `Session ${r.sessionId} (${r.state || 'closed'}), ${fmtDate(r.started_at)}.` }));
  }
  if (events.length) {
    items.push(h('h3', { text: 'Safety events in this session' }),
      h('ul', { class: 'events', dataset: { testid: 'session-events' } },
        ...events.map((e) => h('li', null, h('strong', { text: eventLabel(e.kind) }), ` ${e.detail || ''} — ${fmtDate(e.at)}`))));
  }
  list.replaceChildren(...items);
}
