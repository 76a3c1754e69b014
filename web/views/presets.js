// Parameter presets of the exercise form: built-in ones computed from the server's parameter
// specs (its defaults; a gentler version at half the amplitude and a slower pace) and the
// therapist's own, saved on this tablet per device model × exercise type × mode.
// A preset fills the form's fields (display units, as typed); the server still validates.

const KEY = 'exoarm.presets';

function load() {
  try { return JSON.parse(localStorage.getItem(KEY) || '{}') || {}; } catch { return {}; }
}

function save(all) {
  try { localStorage.setItem(KEY, JSON.stringify(all)); } catch { /* storage full or off */ }
}

const slot = (model, type, mode) => `${model}|${type}|${mode}`;

/** The therapist's saved presets for this combination: [{name, values, limitKind}]. */
export function savedPresets(model, type, mode) {
  const list = load()[slot(model, type, mode)];
  return Array.isArray(list) ? list : [];
}

/** Save (or replace, by name) a preset of the current field texts. */
export function savePreset(model, type, mode, name, values, limitKind) {
  const all = load();
  const k = slot(model, type, mode);
  const list = (Array.isArray(all[k]) ? all[k] : []).filter((p) => p.name !== name);
  list.push({ name, values: { ...values }, limitKind });
  list.sort((a, b) => a.name.localeCompare(b.name));
  all[k] = list;
  save(all);
}

export function deletePreset(model, type, mode, name) {
  const all = load();
  const k = slot(model, type, mode);
  all[k] = (Array.isArray(all[k]) ? all[k] : []).filter((p) => p.name !== name);
  save(all);
}

const clamp = (v, lo, hi) => Math.min(Math.max(v, lo), hi);

/** Steady peak joint speed the server accepts, rad/s (control: joint::MAX_PEAK_SPEED_RAD_PER_S). */
const MAX_PEAK_SPEED_RAD_PER_S = 1.5;

const LEVELS = [
  { id: 'gentle', name: 'Gentle: small and slow', fraction: 0.25, frequency_hz: 0.2, repetitions: 5 },
  { id: 'standard', name: 'Standard', fraction: 0.5, frequency_hz: 0.3, repetitions: 10 },
  { id: 'challenging', name: 'Challenging: large and faster', fraction: 0.8, frequency_hz: 0.5, repetitions: 15 },
];

/**
 * Built-in presets from the specs' ranges, in SI: the amplitude a fraction of its range, a
 * pace that keeps a joint's peak speed within 80 % of the server's cap, a number of
 * repetitions, the centre of a joint movement in the middle of its range (narrowed to the
 * patient's prescription when the catalogue is), every other parameter at its default.
 */
export function builtinPresets(specs) {
  const by = Object.fromEntries(specs.map((p) => [p.name, p]));
  const range = (s) => [typeof s.minimum === 'number' ? s.minimum : -Infinity, typeof s.maximum === 'number' ? s.maximum : Infinity];
  return LEVELS.map((level) => {
    const si = {};
    for (const s of specs) if (s.default !== null && s.default !== undefined) si[s.name] = s.default;
    let center = null;
    let room = Infinity;
    if (by.center_rad) {
      const [lo, hi] = range(by.center_rad);
      center = Number.isFinite(lo) && Number.isFinite(hi) ? (lo + hi) / 2 : 0;
      room = Math.min(center - lo, hi - center);
      si.center_rad = center;
    }
    let amplitude = null;
    let angular = false;
    for (const s of specs) {
      if (!/^amplitude_/.test(s.name) || s.kind === 'choice') continue;
      const [lo, hi] = range(s);
      if (!Number.isFinite(hi)) continue;
      amplitude = clamp(Math.min(level.fraction * hi, s.name === 'amplitude_rad' ? room : Infinity), lo, hi);
      angular = s.unit === 'rad';
      si[s.name] = amplitude;
    }
    if (by.frequency_hz) {
      const [lo, hi] = range(by.frequency_hz);
      let f = level.frequency_hz;
      if (angular && amplitude > 0) f = Math.min(f, (0.8 * MAX_PEAK_SPEED_RAD_PER_S) / (2 * Math.PI * amplitude));
      si.frequency_hz = clamp(f, lo, hi);
    }
    if (by.repetitions) si.repetitions = level.repetitions;
    return { id: level.id, name: level.name, si };
  });
}
