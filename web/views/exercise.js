// Exercise setup from the device's catalogue: type and mode pickers (only what the device runs),
// a parameter form generated from the parameter specs (mm and degrees on screen, SI to the API),
// the server's validation messages beside their fields; start / pause / resume / stop, and
// following the exercise until its metrics are stored.
import * as api from '../api.js';
import { state, update, exerciseActive, selectedDevice } from '../store.js';
import {
  showMsg, h, fmtNum, fmtClock, displayUnit, toDisplay, fromDisplay, paramLabel, optionLabel,
  typeLabel, modeLabel,
} from '../format.js';
import { refreshSession, persist, rememberStarted } from './session.js';
import { builtinPresets, savedPresets, savePreset, deletePreset } from './presets.js';

const $ = (id) => document.getElementById(id);
const LIMITS = ['repetitions', 'duration_s'];

const values = {};           // parameter name → text on screen (kept across type / mode changes)
let limitKind = 'repetitions';
let specs = [];              // parameter specs of the selected type × mode
let formKey = '';
let submitting = false;
let busyAction = false;
let pollTimer = null;
let pollsAfterEnd = 0;
let ctxRef = null;

// ---- catalogue ----

/** Types with at least one available mode on the selected device: [{type, modes, unavailable}]. */
export function availableTypes(catalog) {
  if (!catalog || !Array.isArray(catalog.exercises)) return [];
  return catalog.exercises.map((e) => ({
    type: e.type,
    modes: (e.modes || []).filter((m) => m.available),
    unavailable: (e.modes || []).filter((m) => !m.available),
  })).filter((e) => e.modes.length > 0);
}

function currentEntry(s) {
  const types = availableTypes(s.catalog);
  const t = types.find((x) => x.type === s.setup.type) || types[0] || null;
  const m = t ? (t.modes.find((x) => x.mode === s.setup.mode) || t.modes[0]) : null;
  return { types, t, m };
}

// ---- which DoFs a type moves (the live and preview charts) ----

/** The DoFs `type` moves on the catalogue's device (`GET /devices/{id}/exercises`: each type's `dofs`). */
export function typeDofs(catalog, type) {
  const entry = catalog && Array.isArray(catalog.exercises) ? catalog.exercises.find((e) => e.type === type) : null;
  return entry && Array.isArray(entry.dofs) ? entry.dofs : [];
}

/**
 * The controlled DoFs to chart: the metrics' `rms_error` keys (the server's controlled DoFs) when
 * known (a dry run or a finished exercise), else the DoFs the type moves (from the device's
 * catalogue); at most 4.
 */
export function trackedDofs(type, params, dofNames, metrics, catalog) {
  const has = (n) => dofNames.includes(n);
  let list = typeDofs(catalog, type).filter(has);
  if (type === 'sh_rhythm' && params) {
    const drop = params.movement === 'abduction' ? ['flexion_rad'] : ['abduction_rad'];
    list = list.filter((n) => !drop.includes(n));
  }
  const rms = metrics && metrics.rms_error && typeof metrics.rms_error === 'object' ? Object.keys(metrics.rms_error).filter(has) : [];
  if (rms.length) list = [...list.filter((n) => rms.includes(n)), ...rms.filter((n) => !list.includes(n))];
  if (!list.length) list = dofNames.slice(0, 2);
  return list.slice(0, 4);
}

// ---- form ----

function fieldId(name) { return `param-${name}`; }

function rangeHint(spec) {
  const du = displayUnit(spec.unit);
  const u = du.unit ? (du.unit === '°' ? '°' : ` ${du.unit}`) : '';
  const parts = [];
  if (typeof spec.minimum === 'number' && typeof spec.maximum === 'number' && spec.kind !== 'choice') {
    parts.push(`${fmtNum(toDisplay(spec.minimum, spec.unit))}–${fmtNum(toDisplay(spec.maximum, spec.unit))}${u}`);
  }
  if (spec.default !== null && spec.default !== undefined) {
    parts.push(`default ${typeof spec.default === 'number' ? fmtNum(toDisplay(spec.default, spec.unit)) + u : optionLabel(spec.default)}`);
  }
  return parts.join(' · ');
}

const suggest = (v) => (typeof v === 'number' ? String(Number(v.toPrecision(4))) : '');

function buildField(spec, wide) {
  const du = displayUnit(spec.unit);
  const id = fieldId(spec.name);
  const errId = `error-${spec.name}`;
  const label = `${paramLabel(spec.name)}${du.unit ? ` (${du.unit})` : ''}`;
  const hint = rangeHint(spec);
  const wrap = h('div', { class: `field${wide ? ' span2' : ''}`, dataset: { param: spec.name } });
  if (spec.kind === 'choice') {
    const opts = Array.isArray(spec.options) ? spec.options : [];
    if (values[spec.name] === undefined || !opts.includes(values[spec.name])) values[spec.name] = spec.default || opts[0] || '';
    if (opts.length <= 4) {
      wrap.classList.add('span2');
      const lid = `${id}-label`;
      wrap.append(h('span', { class: 'label', id: lid, text: label }));
      const seg = h('div', { class: 'segmented', role: 'radiogroup', 'aria-labelledby': lid });
      for (const o of opts) {
        const input = h('input', { type: 'radio', name: id, value: o, dataset: { testid: `${id}-${o}` } });
        input.checked = values[spec.name] === o;
        input.addEventListener('change', () => { values[spec.name] = o; onFormChange(spec.name); });
        seg.append(h('label', { class: 'seg' }, input, ` ${optionLabel(o)}`));
      }
      wrap.append(seg);
    } else {
      wrap.append(h('label', { for: id, text: label }));
      const sel = h('select', { id, dataset: { testid: id }, 'aria-describedby': errId });
      for (const o of opts) sel.add(new Option(optionLabel(o), o));
      sel.value = values[spec.name];
      sel.addEventListener('change', () => { values[spec.name] = sel.value; onFormChange(spec.name); });
      wrap.append(sel);
    }
  } else {
    if (values[spec.name] === undefined) values[spec.name] = spec.required ? suggest(toDisplay(spec.default, spec.unit)) : '';
    wrap.append(h('label', { for: id }, label, hint ? h('span', { class: 'hint', text: hint }) : null));
    const input = h('input', {
      id, type: 'number', step: spec.kind === 'integer' ? '1' : 'any',
      inputmode: spec.kind === 'integer' ? 'numeric' : 'decimal',
      placeholder: spec.required ? 'required' : (spec.default !== null && spec.default !== undefined ? `default ${suggest(toDisplay(spec.default, spec.unit))}` : 'optional'),
      dataset: { testid: id }, 'aria-describedby': errId,
    });
    input.value = values[spec.name];
    input.addEventListener('input', () => { values[spec.name] = input.value; onFormChange(spec.name); });
    wrap.append(input);
  }
  if (spec.description) wrap.append(h('p', { class: 'desc', text: spec.description }));
  wrap.append(h('p', { id: errId, class: 'field-error', dataset: { errorFor: spec.name, testid: errId }, role: 'alert', hidden: true }));
  return wrap;
}

function buildLimitField(bySpec) {
  const wrap = h('div', { class: 'field span2', dataset: { param: 'limit' } });
  wrap.append(h('span', { class: 'label', id: 'limit-label', text: 'End after' }));
  const seg = h('div', { class: 'segmented', role: 'radiogroup', 'aria-labelledby': 'limit-label' });
  for (const [k, text] of [['repetitions', 'Repetitions'], ['duration_s', 'Duration']]) {
    if (!bySpec[k]) continue;
    const input = h('input', { type: 'radio', name: 'limit', value: k, dataset: { testid: `param-limit-${k}` } });
    input.checked = limitKind === k;
    input.addEventListener('change', () => { limitKind = k; formKey = ''; onFormChange(k); update({}); });
    seg.append(h('label', { class: 'seg' }, input, ` ${text}`));
  }
  wrap.append(seg);
  const inner = h('div', { class: 'field-grid' });
  const spec = bySpec[limitKind] || bySpec.repetitions || bySpec.duration_s;
  if (spec) {
    if (values[spec.name] === undefined || values[spec.name] === '') values[spec.name] = spec.name === 'repetitions' ? '10' : '60';
    inner.append(buildField({ ...spec, required: true }, false));
  }
  wrap.append(inner);
  return wrap;
}

function buildForm(m) {
  specs = Array.isArray(m.parameters) ? m.parameters : [];
  const bySpec = Object.fromEntries(specs.map((p) => [p.name, p]));
  if (!bySpec[limitKind]) limitKind = bySpec.repetitions ? 'repetitions' : 'duration_s';
  const main = [];
  const more = [];
  for (const p of specs) {
    if (LIMITS.includes(p.name)) continue;
    (p.required ? main : more).push(buildField(p, false));
  }
  if (bySpec.repetitions || bySpec.duration_s) main.push(buildLimitField(bySpec));
  $('param-fields').replaceChildren(...main);
  $('param-more-fields').replaceChildren(...more);
  $('param-more').hidden = more.length === 0;
  updateDerived();
}

// ---- presets ----

function presetSlot() {
  const dev = selectedDevice();
  const { t, m } = currentEntry(state);
  return dev && t && m ? [dev.model, t.type, m.mode] : null;
}

function renderPresets() {
  const slot = presetSlot();
  const sel = $('preset-picker');
  const opts = [new Option('Choose a preset…', '')];
  if (slot) {
    for (const b of builtinPresets(specs)) opts.push(new Option(b.name, `b:${b.id}`));
    for (const p of savedPresets(...slot)) opts.push(new Option(`Saved: ${p.name}`, `s:${p.name}`));
  }
  sel.replaceChildren(...opts);
  $('preset-delete').hidden = true;
}

function applyPreset(value) {
  const slot = presetSlot();
  if (!slot || !value) return;
  if (value.startsWith('b:')) {
    const b = builtinPresets(specs).find((x) => `b:${x.id}` === value);
    if (!b) return;
    for (const spec of specs) {
      if (!(spec.name in b.si)) continue;
      const v = b.si[spec.name];
      values[spec.name] = typeof v === 'number'
        ? (spec.kind === 'integer' ? String(Math.round(v)) : suggest(toDisplay(v, spec.unit)))
        : String(v);
    }
    if ('repetitions' in b.si) limitKind = 'repetitions';
  } else {
    const p = savedPresets(...slot).find((x) => `s:${x.name}` === value);
    if (!p) return;
    Object.assign(values, p.values);
    if (p.limitKind) limitKind = p.limitKind;
  }
  formKey = '';
  clearErrors();
  update({ dryRun: null });
  ctxRef?.onSetupChanged?.();
  $('preset-picker').value = value;
  $('preset-delete').hidden = !value.startsWith('s:');
}

function onFormChange(name) {
  setFieldError(name, '');
  showMsg($('exercise-error'), '');
  updateDerived();
  ctxRef?.onSetupChanged?.();
}

/** Put a message beside a parameter (or the type / mode pickers); false if it has no field. */
export function setFieldError(name, msg) {
  const el = document.querySelector(`#exercise-form [data-error-for="${CSS.escape(name)}"]`);
  if (!el) return false;
  showMsg(el, msg);
  const input = $(fieldId(name));
  if (input) {
    if (msg) input.setAttribute('aria-invalid', 'true'); else input.removeAttribute('aria-invalid');
  }
  if (msg && $('param-more').contains(el)) $('param-more').open = true;
  return true;
}

function clearErrors() {
  for (const el of document.querySelectorAll('#exercise-form [data-error-for]')) showMsg(el, '');
  for (const el of document.querySelectorAll('#exercise-form [aria-invalid]')) el.removeAttribute('aria-invalid');
  showMsg($('exercise-error'), '');
}

/** The form as an API body `{type, mode, params}` (SI) plus the client-side errors. */
export function readForm() {
  const { t, m } = currentEntry(state);
  const errors = {};
  const params = {};
  if (!t || !m) return { body: null, errors: { type: 'Choose an exercise type.' } };
  for (const spec of specs) {
    if (LIMITS.includes(spec.name) && spec.name !== limitKind) continue;
    const raw = String(values[spec.name] ?? '').trim();
    const required = spec.required || spec.name === limitKind;
    if (raw === '') { if (required) errors[spec.name] = 'Enter a value.'; continue; }
    if (spec.kind === 'choice') { params[spec.name] = raw; continue; }
    const v = Number(raw);
    if (!Number.isFinite(v)) { errors[spec.name] = 'Enter a number.'; continue; }
    if (spec.kind === 'integer' && !Number.isInteger(v)) { errors[spec.name] = 'Enter a whole number.'; continue; }
    params[spec.name] = spec.kind === 'integer' ? v : fromDisplay(v, spec.unit);
  }
  return { body: { type: t.type, mode: m.mode, params }, errors };
}

/** Expected length of a prescription on the exercise clock, s (pauses come on top). */
export function expectedDuration(params, paramSpecs = specs) {
  const f = params.frequency_hz ?? paramSpecs.find((p) => p.name === 'frequency_hz')?.default;
  if (typeof params.duration_s === 'number') return params.duration_s;
  if (typeof params.repetitions === 'number' && typeof f === 'number' && f > 0) return params.repetitions / f;
  return NaN;
}

/** Repetitions at the natural end. */
export function expectedRepetitions(params, paramSpecs = specs) {
  const f = params.frequency_hz ?? paramSpecs.find((p) => p.name === 'frequency_hz')?.default;
  if (typeof params.repetitions === 'number') return params.repetitions;
  if (typeof params.duration_s === 'number' && typeof f === 'number') return Math.floor(params.duration_s * f + 1e-9);
  return NaN;
}

function updateDerived() {
  const { body } = readForm();
  let txt = '';
  if (body) {
    const d = expectedDuration(body.params);
    const f = body.params.frequency_hz;
    if (Number.isFinite(d)) {
      txt = `About ${fmtClock(d)} (m:ss)`;
      const n = expectedRepetitions(body.params);
      if (Number.isFinite(n)) txt += ` · ${n} repetition${n === 1 ? '' : 's'}`;
      if (typeof f === 'number' && f > 0) txt += ` · one cycle every ${fmtNum(1 / f)} s`;
    }
  }
  $('exercise-derived').textContent = txt;
}

/** Put the server's 422 field errors beside their fields; the rest (and `detail`) above Start. */
export function showServerErrors(e, prefix = '') {
  const general = [];
  let placed = 0;
  for (const fe of e.fieldErrors) {
    let f = String(fe.field || '');
    if (prefix && f.startsWith(prefix)) f = f.slice(prefix.length);
    const name = f.replace(/^params\./, '');
    if (setFieldError(name, fe.message || 'Invalid value.')) placed += 1;
    else general.push(fe.field ? `${fe.field}: ${fe.message}` : fe.message);
  }
  if (!placed && !general.length) general.push(e.message);
  showMsg($('exercise-error'), general.filter(Boolean).join(' · '));
  const first = document.querySelector('#exercise-form .field-error:not([hidden])');
  const input = first && first.closest('.field')?.querySelector('input, select');
  if (input) setTimeout(() => input.focus({ preventScroll: false }), 0);
}

// ---- following a running exercise ----

/** Poll the session while the exercise runs, and until its metrics arrive. */
export function watchExercise() {
  pollsAfterEnd = 0;
  schedulePoll(1500);
}

function schedulePoll(ms) {
  clearTimeout(pollTimer);
  pollTimer = setTimeout(poll, ms);
}

export function stopWatching() {
  clearTimeout(pollTimer);
  pollTimer = null;
}

async function poll() {
  pollTimer = null;
  const ex = state.exercise;
  if (!state.session || !ex) return;
  const wasActive = exerciseActive(ex);
  try {
    await refreshSession();
  } catch (e) {
    if (e.status === 401) return;
  }
  const now = state.exercise;
  if (!now) return;
  if (exerciseActive(now)) { schedulePoll(2000); return; }
  const hasMetrics = now.metrics && typeof now.metrics === 'object' && Object.keys(now.metrics).length > 0;
  if (wasActive || hasMetrics) ctxRef?.onExerciseEnded?.(now, hasMetrics);
  if (!hasMetrics && pollsAfterEnd < 10) { pollsAfterEnd += 1; schedulePoll(1000); }
}

/** Called on live device-state changes; ends of exercises are picked up at once. */
export function onDeviceState(devState) {
  const ex = state.exercise;
  if (!exerciseActive(ex)) return;
  if (devState === 'running' || devState === 'paused' || devState === 'stopping') {
    if (ex.state !== devState) update({ exercise: { ...ex, state: devState } });
  } else {
    pollsAfterEnd = 0; // idle, estop or fault: the exercise has ended (or been aborted)
    schedulePoll(150);
  }
}

/** Telemetry `{"type":"exercise","exercise_id","state"}`: the exercise ended — fetch the metrics. */
export function onExerciseMessage(msg) {
  const ex = state.exercise;
  if (!ex || String(msg.exercise_id) !== String(ex.id) || typeof msg.state !== 'string') return;
  pollsAfterEnd = 0;
  schedulePoll(150);
}

async function action(name) {
  const ex = state.exercise;
  const err = $('exercise-control-error');
  if (!state.session || !ex) return;
  busyAction = true;
  update({});
  showMsg(err, '');
  try {
    const res = await api.exerciseAction(state.session.id, ex.id, name);
    const inferred = { pause: 'paused', resume: 'running', stop: 'stopping' }[name];
    const next = res && typeof res === 'object' && res.state ? { ...ex, ...res } : { ...ex, state: inferred };
    update({ exercise: next });
    persist();
    pollsAfterEnd = 0;
    schedulePoll(name === 'stop' ? 300 : 1000);
  } catch (e) {
    showMsg(err, e.message);
    schedulePoll(300);
  } finally {
    busyAction = false;
    update({});
  }
}

export function initExercise(ctx) {
  ctxRef = ctx;
  $('type-picker').addEventListener('change', (ev) => {
    update({ setup: { type: ev.target.value, mode: state.setup.mode }, dryRun: null });
    clearErrors();
    ctx.onSetupChanged?.();
  });
  $('mode-picker').addEventListener('click', (ev) => {
    const b = ev.target.closest('button[data-value]');
    if (b && !b.disabled) { update({ setup: { type: state.setup.type, mode: b.dataset.value }, dryRun: null }); clearErrors(); ctx.onSetupChanged?.(); }
  });

  $('exercise-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    if (submitting || !state.session || !state.canControl) return;
    clearErrors();
    const { body, errors } = readForm();
    const keys = Object.keys(errors);
    if (!body || keys.length) {
      for (const k of keys) if (!setFieldError(k, errors[k])) showMsg($('exercise-error'), errors[k]);
      return;
    }
    submitting = true;
    update({});
    try {
      const ex = await api.startExercise(state.session.id, body);
      const exercise = { type: body.type, mode: body.mode, params: body.params, state: 'running', ...ex };
      update({ exercise, summaryUnseen: false });
      rememberStarted(exercise.id); // this login alone may resume it after a deadman stop
      persist();
      ctx.onExerciseStarted?.(exercise);
      watchExercise();
    } catch (e) {
      if (e.status === 422 || e.fieldErrors.length) showServerErrors(e);
      else showMsg($('exercise-error'), e.message); // 409 etc.
    } finally {
      submitting = false;
      update({});
    }
  });

  $('preset-picker').addEventListener('change', (ev) => applyPreset(ev.target.value));
  $('preset-save').addEventListener('click', () => {
    const slot = presetSlot();
    const name = $('preset-name').value.trim();
    if (!slot) return;
    if (!name) { showMsg($('preset-msg'), 'Give the preset a name first.'); return; }
    const kept = {};
    for (const spec of specs) if (values[spec.name] !== undefined) kept[spec.name] = values[spec.name];
    savePreset(...slot, name, kept, limitKind);
    $('preset-name').value = '';
    renderPresets();
    $('preset-picker').value = `s:${name}`;
    $('preset-delete').hidden = false;
    showMsg($('preset-msg'), `Saved “${name}” on this tablet for ${typeLabel(slot[1])}, ${modeLabel(slot[2])}.`);
  });
  $('preset-delete').addEventListener('click', () => {
    const slot = presetSlot();
    const v = $('preset-picker').value;
    if (!slot || !v.startsWith('s:')) return;
    deletePreset(...slot, v.slice(2));
    renderPresets();
    showMsg($('preset-msg'), `Deleted “${v.slice(2)}”.`);
  });

  $('exercise-pause').addEventListener('click', () => action('pause'));
  $('exercise-resume').addEventListener('click', () => action('resume'));
  $('exercise-stop').addEventListener('click', () => action('stop'));
}

function chip(value, text, checked, testid) {
  return h('button', { type: 'button', class: 'chip', role: 'radio', 'aria-checked': String(checked), dataset: { value, testid } }, text);
}

let pickKey = '';

export function renderExercise(s) {
  const dev = selectedDevice();
  const { types, t, m } = currentEntry(s);
  if (t && m && (s.setup.type !== t.type || s.setup.mode !== m.mode)) {
    queueMicrotask(() => update({ setup: { type: t.type, mode: m.mode } }));
  }
  const note = $('exercise-note');
  if (!dev) showMsg(note, 'Choose a device: the exercises offered are the ones it runs.');
  else if (!s.catalog) showMsg(note, 'Loading the exercises this device runs…');
  else if (!types.length) showMsg(note, `No exercise is available on ${dev.id}.`);
  else showMsg(note, '');

  const pk = JSON.stringify([s.catalog && s.catalog.device_id, t && t.type, m && m.mode]);
  if (pk !== pickKey) {
    pickKey = pk;
    const sel = $('type-picker');
    sel.replaceChildren(...types.map((x) => new Option(typeLabel(x.type), x.type)));
    if (t) sel.value = t.type;
    $('mode-picker').replaceChildren(...(t ? t.modes : []).map((x) => chip(x.mode, modeLabel(x.mode), m && x.mode === m.mode, `mode-${x.mode}`)));
    const un = t ? t.unavailable : [];
    $('mode-unavailable').hidden = un.length === 0;
    $('mode-unavailable').textContent = un.length
      ? `Not on this device: ${un.map((x) => modeLabel(x.mode)).join(', ')} — ${un[0].reason}` : '';
  }
  const fk = JSON.stringify([s.catalog && s.catalog.device_id, t && t.type, m && m.mode, limitKind]);
  if (fk !== formKey) {
    formKey = fk;
    const picked = $('preset-picker').value;
    if (m) buildForm(m); else { specs = []; $('param-fields').replaceChildren(); $('param-more').hidden = true; }
    renderPresets();
    // A preset just applied stays shown; a new type or mode starts from "Choose a preset…".
    if ([...$('preset-picker').options].some((o) => o.value === picked)) {
      $('preset-picker').value = picked;
      $('preset-delete').hidden = !picked.startsWith('s:');
    }
  }

  const ex = s.exercise;
  const active = exerciseActive(ex);
  const latched = s.deviceState === 'estop' || s.deviceState === 'fault';
  const live = s.conn.status === 'live'; // no motion without live feedback on screen
  $('exercise-fieldset').disabled = active || !m || submitting;
  $('dry-run').disabled = !m || (s.dryRun && s.dryRun.status === 'running');
  const start = $('exercise-start');
  start.disabled = !s.session || active || !m || submitting || latched || !live || s.homing;
  start.textContent = submitting ? 'Starting…'
    : !s.session ? 'Start a session first'
    : active ? 'An exercise is under way'
    : latched ? 'Reset the device first'
    : !live ? 'Waiting for live telemetry…'
    : s.homing ? 'Device returning to home pose…'
    : 'Start exercise';

  // Held after a protective stop the record may still say "running": pause and resume do not
  // apply (the panel above offers resume, lower to rest, release); Stop ends a held exercise.
  const held = active && (!!s.protectiveStop || s.phase === 'holding' || s.phase === 'lowering');
  $('exercise-pause').disabled = busyAction || !ex || ex.state !== 'running' || held;
  $('exercise-resume').disabled = busyAction || !ex || ex.state !== 'paused' || held;
  $('exercise-stop').disabled = busyAction || !active;

  const es = $('exercise-state');
  es.textContent = ex ? (held ? 'held' : `${ex.state || '—'}`) : '—';
  es.dataset.state = ex ? ex.state || '' : '';
  es.dataset.exerciseId = ex ? String(ex.id) : '';
}
