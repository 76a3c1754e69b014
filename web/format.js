// Units on screen: millimetres and degrees (the API is SI: metres and radians), plain-language
// names for DoFs, parameters and metrics.

export const RAD2DEG = 180 / Math.PI;

/** Drop binary noise: 20 mm → 0.02 m, not 0.020000000000000004. */
export const clean = (v) => Number(v.toPrecision(12));

/**
 * How an SI unit is shown: `{unit, factor}` with display = SI × factor.
 * Lengths in mm, angles in degrees; compound units keep their SI form.
 */
export function displayUnit(si) {
  switch (si) {
    case 'm': return { unit: 'mm', factor: 1000 };
    case 'rad': return { unit: '°', factor: RAD2DEG };
    case 'm/s': return { unit: 'mm/s', factor: 1000 };
    case 'rad/s': return { unit: '°/s', factor: RAD2DEG };
    case '1': case '': case null: case undefined: return { unit: '', factor: 1 };
    case 'n': return { unit: 'N', factor: 1 };
    case 'nm': return { unit: 'N·m', factor: 1 };
    default: return { unit: si, factor: 1 };
  }
}

export const toDisplay = (v, si) => (typeof v === 'number' ? clean(v * displayUnit(si).factor) : v);
export const fromDisplay = (v, si) => (typeof v === 'number' ? clean(v / displayUnit(si).factor) : v);

/** The SI unit a key's suffix names (`amplitude_m` → m, `stiffness_n_per_m` → N/m). */
const SUFFIXES = [
  ['_nm_s_per_rad', 'N·m·s/rad'], ['_n_s_per_m', 'N·s/m'], ['_nm_per_rad', 'N·m/rad'],
  ['_n_per_m', 'N/m'], ['_rad_per_s', 'rad/s'], ['_m_per_s', 'm/s'],
  ['_rad', 'rad'], ['_hz', 'Hz'], ['_nm', 'N·m'], ['_kg', 'kg'], ['_m', 'm'], ['_n', 'N'],
  ['_s', 's'], ['_j', 'J'], ['_w', 'W'],
];
export function unitOfKey(key) {
  const k = String(key).toLowerCase();
  for (const [suf, unit] of SUFFIXES) if (k.endsWith(suf) && k.length > suf.length) return { base: key.slice(0, -suf.length), unit };
  return { base: key, unit: '' };
}

export function fmtNum(v, digits = 3) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '—';
  if (Number.isInteger(v)) return String(v);
  const a = Math.abs(v);
  let s;
  if (a >= 1000) s = v.toFixed(0);
  else if (a >= 100) s = v.toFixed(1);
  else if (a >= 1) s = v.toFixed(2);
  else if (a === 0) s = '0';
  else s = v.toPrecision(digits);
  if (s.includes('.') && !s.includes('e')) s = s.replace(/0+$/, '').replace(/\.$/, '');
  return s === '-0' ? '0' : s;
}

/** An SI value as display text with its unit: (0.012, 'm') → "12 mm". */
export function fmtSi(v, si, digits = 3) {
  const { unit, factor } = displayUnit(si);
  if (typeof v !== 'number' || !Number.isFinite(v)) return '—';
  const n = fmtNum(v * factor, digits);
  return unit ? (unit === '°' ? `${n}°` : `${n} ${unit}`) : n;
}

/** Fixed-decimals display of an SI value (live readouts: no jumping widths). */
export function fixedSi(v, si, decimals = 1) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '—';
  const x = v * displayUnit(si).factor;
  const s = x.toFixed(decimals);
  return Number(s) === 0 ? (0).toFixed(decimals) : s;
}

const ACRONYMS = { gh: 'GH', rms: 'RMS', rrp: 'RRP', ie: 'IE', rom: 'ROM', ee: 'EE', sh: 'SH', sparc: 'SPARC' };
export function humanize(key) {
  const s = String(key).replace(/[_.]+/g, ' ').trim()
    .split(' ').map((w) => ACRONYMS[w.toLowerCase()] || w).join(' ');
  return s ? s[0].toUpperCase() + s.slice(1) : String(key);
}

// ---- DoFs ----
const DOF_LABELS = {
  abduction_rad: 'Shoulder abduction',
  slider_m: 'Abduction slider',
  gh_x_m: 'GH centre forward/back (x)',
  gh_z_m: 'GH centre up/down (z)',
  flexion_rad: 'Shoulder flexion',
  rrp_q1_rad: '3RRP joint 1',
  rrp_q2_rad: '3RRP joint 2',
  rrp_q3_rad: '3RRP joint 3',
  ie_rotation_rad: 'Internal/external rotation',
  elbow_rad: 'Elbow flexion',
  elbow_y_m: 'Elbow alignment (y)',
  elbow_z_m: 'Elbow alignment (z)',
  pronation_rad: 'Pronation/supination',
  wrist_flexion_rad: 'Wrist flexion/extension',
  wrist_deviation_rad: 'Wrist radial/ulnar deviation',
  shoulder_flexion_rad: 'Shoulder flexion',
  shoulder_abduction_rad: 'Shoulder abduction',
};
export const dofLabel = (name) => DOF_LABELS[name] || humanize(unitOfKey(name).base);
/** SI unit of a DoF from its name (`_m` or `_rad`). */
export const dofUnit = (name) => unitOfKey(name).unit || '';

// ---- exercise types, modes, parameters ----
export const TYPE_LABELS = {
  gh_mobilisation: 'GH mobilisation',
  scapular_stabilisation: 'Scapular stabilisation',
  sh_rhythm: 'Scapulohumeral rhythm',
  shoulder_flexion_extension: 'Shoulder flexion/extension',
  shoulder_abduction_adduction: 'Shoulder abduction/adduction',
  internal_external_rotation: 'Internal/external rotation',
  elbow_flexion_extension: 'Elbow flexion/extension',
  pronation_supination: 'Pronation/supination',
};
export const MODE_LABELS = { passive: 'Passive', active_assisted: 'Active-assisted', active: 'Active', resistive: 'Resistive' };
export const typeLabel = (t) => TYPE_LABELS[t] || humanize(t);
export const modeLabel = (m) => MODE_LABELS[m] || humanize(m);

const PARAM_LABELS = {
  amplitude_m: 'Amplitude', amplitude_rad: 'Amplitude', frequency_hz: 'Frequency', pattern: 'Pattern',
  repetitions: 'Repetitions', duration_s: 'Duration', center_rad: 'Centre angle',
  stiffness_n_per_m: 'Stiffness', stiffness_nm_per_rad: 'Stiffness',
  target_x_m: 'Target forward/back (x)', target_z_m: 'Target up/down (z)', perturbation_n: 'Perturbation force',
  arm_amplitude_rad: 'Arm flexion amplitude', arm_stiffness_nm_per_rad: 'Arm stiffness',
  movement: 'Movement', form: 'Form', ratio: 'GH : scapula ratio',
  translation_stiffness_n_per_m: 'GH translation stiffness',
  gravity_compensation: 'Arm-weight support', force_feedback_gain: 'Force-feedback gain',
  max_interaction_force_n: 'Force limit', min_assistance: 'Least assistance', max_assistance: 'Most assistance',
  initial_assistance: 'First-repetition assistance', adaptation_gain: 'Adaptation gain',
  forgetting_factor: 'Forgetting factor', error_tolerance: 'Error tolerance',
  torque_share_gain: 'Torque-share gain', torque_share_tolerance: 'Torque-share tolerance',
  resistance_stiffness_n_per_m: 'Resistance spring', resistance_damping_n_s_per_m: 'Resistance damping',
  resistance_stiffness_nm_per_rad: 'Resistance spring', resistance_damping_nm_s_per_rad: 'Resistance damping',
};
export const paramLabel = (name) => PARAM_LABELS[name] || humanize(unitOfKey(name).base);
export const optionLabel = (o) => ({ figure_eight: 'Figure eight' }[o] || humanize(o));

// ---- metrics ----
// [label, how the value is shown]: 'si' = by the key's unit suffix (per-DoF maps by each DoF's),
// 'force' = per-DoF map of forces on each DoF (N·m on a rotation, N on a translation),
// 'pct' = share 0..1 as %, 'int', 'plain'.
const METRICS = {
  repetitions: ['Repetitions completed', 'int'],
  duration_s: ['Duration', 'si'],
  rms_error: ['Tracking error, typical (RMS)', 'si'],
  max_abs_error: ['Tracking error, largest', 'si'],
  range_of_motion: ['Range of motion', 'si'],
  peak_interaction_force_n: ['Highest push between arm and device', 'si'],
  peak_interaction: ['Resistance of the arm, highest (per joint)', 'force'],
  rms_interaction: ['Resistance of the arm, typical (RMS, per joint)', 'force'],
  smoothness_sparc: ['Smoothness (SPARC, nearer 0 is smoother)', 'plain'],
  gh_translation_range_m: ['Shoulder-joint (GH) centre travel', 'si'],
  sh_ratio: ['Scapulohumeral rhythm (GH : scapula, healthy ≈ 2)', 'plain'],
  sh_ratio_note: ['Scapulohumeral rhythm (GH : scapula)', 'plain'], // why it has no value
  active_contribution: ["Patient's own share of the work", 'pct'],
  patient_work_j: 'Work done by the patient',
  device_work_j: 'Work done by the device',
  mean_assistance: ['Assistance, average', 'pct'],
  final_assistance: ['Assistance at the end', 'pct'],
  safety_events: ['Safety events', 'int'],
  safety_event_kinds: ['Safety events by kind', 'int'],
  samples: ['Samples recorded', 'int'],
};
const METRIC_ORDER = Object.keys(METRICS);
const SUB_LABELS = { x: 'forward/back (x)', z: 'up/down (z)', path: 'path length' };
export const EVENT_LABELS = {
  position_limit: 'Position limit reached', velocity_limit: 'Speed limit exceeded',
  torque_limit: 'Torque limit reached', force_limit: 'Interaction force above its limit',
  sensor_fault: 'Sensor fault', estop: 'Emergency stop', protective_stop: 'Protective stop',
  loop_overrun: 'Control loop late',
};
export const eventLabel = (k) => EVENT_LABELS[k] || humanize(k || 'safety event');

/** The unit of a generalized force on DoF `dof`: N·m on a rotation, N on a translation. */
const forceUnit = (dof) => (dofUnit(dof) === 'rad' ? 'nm' : 'n');

function valueText(v, style, si) {
  if (v === null || v === undefined) return '—';
  if (typeof v === 'boolean') return v ? 'yes' : 'no';
  if (typeof v !== 'number') return String(v);
  if (style === 'pct') { const p = v * 100; return `${Math.abs(p) >= 10 ? p.toFixed(0) : p.toFixed(1)} %`; }
  if (style === 'int') return fmtNum(v);
  if (style === 'plain') return fmtNum(v);
  if (style === 'force') return fmtSi(v, si);
  return fmtSi(v, si);
}

/**
 * Metrics JSON → [{key, label, value, parts?: [{key, label, value}]}], in reading order; unknown
 * keys keep a humanized name. Per-DoF maps list each DoF by its plain name and unit.
 */
export function metricRows(metrics) {
  const rows = [];
  if (!metrics || typeof metrics !== 'object') return rows;
  const keys = Object.keys(metrics).sort((a, b) => {
    const ia = METRIC_ORDER.indexOf(a); const ib = METRIC_ORDER.indexOf(b);
    return (ia < 0 ? 99 : ia) - (ib < 0 ? 99 : ib) || a.localeCompare(b);
  });
  for (const key of keys) {
    const v = metrics[key];
    if (v === null || v === undefined) continue; // does not apply to this exercise
    const def = METRICS[key];
    const [label, style] = Array.isArray(def) ? def : [def || humanize(unitOfKey(key).base), 'si'];
    const own = unitOfKey(key).unit;
    if (v && typeof v === 'object' && !Array.isArray(v)) {
      const parts = Object.entries(v).map(([k, x]) => {
        const isDof = !!DOF_LABELS[k] || /_(m|rad)$/.test(k);
        const si = isDof ? (style === 'force' ? forceUnit(k) : dofUnit(k)) : own;
        const st = key === 'safety_event_kinds' ? 'int' : style;
        return {
          key: `${key}.${k}`,
          label: key === 'safety_event_kinds' ? eventLabel(k) : (SUB_LABELS[k] || (isDof ? dofLabel(k) : humanize(k))),
          value: valueText(x, st, si),
        };
      });
      rows.push({ key, label, value: parts.length ? '' : 'none', parts });
    } else {
      rows.push({ key, label, value: valueText(v, style, own) });
    }
  }
  return rows;
}

/** Show an error message in an element (or hide it with an empty message). */
export function showMsg(el, msg) {
  if (!el) return;
  el.textContent = msg || '';
  el.hidden = !msg;
}

/** `m:ss` for a duration in seconds. */
export function fmtClock(s) {
  if (typeof s !== 'number' || !Number.isFinite(s)) return '—';
  const t = Math.max(0, Math.round(s));
  return `${Math.floor(t / 60)}:${String(t % 60).padStart(2, '0')}`;
}

export function fmtDate(iso) {
  if (!iso) return '—';
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? String(iso) : d.toLocaleString([], { dateStyle: 'medium', timeStyle: 'short' });
}

/** Element helper: h('p', {class: 'x', dataset: {a: 1}}, 'text', child). */
export function h(tag, attrs, ...children) {
  const el = document.createElement(tag);
  if (attrs) {
    for (const [k, v] of Object.entries(attrs)) {
      if (v === undefined || v === null || v === false) continue;
      if (k === 'class') el.className = v;
      else if (k === 'dataset') Object.assign(el.dataset, v);
      else if (k === 'text') el.textContent = v;
      else if (k in el && typeof v !== 'string') el[k] = v;
      else el.setAttribute(k, v === true ? '' : String(v));
    }
  }
  for (const c of children) if (c !== null && c !== undefined && c !== false) el.append(c);
  return el;
}
