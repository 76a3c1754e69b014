// Units on screen: mm and Hz (the API is SI). Generic metric formatting by key suffix.

/** mm → m without binary noise (20 mm → 0.02, not 0.020000000000000004). */
export const mmToM = (mm) => Number((mm / 1000).toPrecision(12));
export const mToMm = (m) => m * 1000;

export function fmtNum(v, digits = 3) {
  if (typeof v !== 'number' || !Number.isFinite(v)) return '—';
  if (Number.isInteger(v)) return String(v);
  const a = Math.abs(v);
  if (a >= 1000) return v.toFixed(0);
  if (a >= 100) return v.toFixed(1);
  if (a >= 1) return v.toFixed(2);
  if (a === 0) return '0';
  return v.toPrecision(digits);
}

const RAD2DEG = 180 / Math.PI;
// Longest suffix first. [suffix, unit shown, factor from SI]
const SUFFIXES = [
  ['_nm_per_rad', 'N·m/rad', 1],
  ['_n_per_m', 'N/m', 1],
  ['_rad_per_s', '°/s', RAD2DEG],
  ['_m_per_s', 'mm/s', 1000],
  ['_mm', 'mm', 1],
  ['_deg', '°', 1],
  ['_rad', '°', RAD2DEG],
  ['_hz', 'Hz', 1],
  ['_ms', 'ms', 1],
  ['_us', 'µs', 1],
  ['_nm', 'N·m', 1],
  ['_kg', 'kg', 1],
  ['_pct', '%', 1],
  ['_percent', '%', 1],
  ['_m', 'mm', 1000],
  ['_n', 'N', 1],
  ['_s', 's', 1],
  ['_j', 'J', 1],
  ['_w', 'W', 1],
];

/** Split a metric key like "rms_error_m" into a label, a display unit and a factor. */
export function metricUnit(key) {
  const k = String(key).toLowerCase();
  for (const [suf, unit, factor] of SUFFIXES) {
    if (k.endsWith(suf) && k.length > suf.length) {
      return { label: humanize(key.slice(0, key.length - suf.length)), unit, factor };
    }
  }
  return { label: humanize(key), unit: '', factor: 1 };
}

const ACRONYMS = { gh: 'GH', rms: 'RMS', rrp: 'RRP', ie: 'IE', rom: 'ROM', ee: 'EE', sh: 'SH' };

export function humanize(key) {
  const s = String(key).replace(/[_.]+/g, ' ').trim()
    .split(' ').map((w) => ACRONYMS[w.toLowerCase()] || w).join(' ');
  return s ? s[0].toUpperCase() + s.slice(1) : String(key);
}

/** Flatten metrics {a: 1, b: {p50: 2}} into [{key, label, value, unit}] rows. */
export function metricRows(metrics, prefix = '') {
  const rows = [];
  if (!metrics || typeof metrics !== 'object') return rows;
  for (const [k, v] of Object.entries(metrics)) {
    const key = prefix ? `${prefix}.${k}` : k;
    if (v && typeof v === 'object' && !Array.isArray(v)) {
      // nested: the unit suffix of the parent applies to its children (e.g. tick_compute_us.p50)
      const parent = metricUnit(k);
      for (const r of metricRows(v, key)) {
        if (!r.unit && parent.unit && typeof r.raw === 'number') {
          r.unit = parent.unit;
          r.value = fmtNum(r.raw * parent.factor);
        }
        r.label = `${parent.label} · ${r.label}`;
        rows.push(r);
      }
      continue;
    }
    const { label, unit, factor } = metricUnit(k);
    let value;
    if (typeof v === 'number') value = fmtNum(v * factor);
    else if (typeof v === 'boolean') value = v ? 'yes' : 'no';
    else if (v === null || v === undefined) value = '—';
    else if (Array.isArray(v)) value = v.map((x) => (typeof x === 'number' ? fmtNum(x * factor) : String(x))).join(', ');
    else value = String(v);
    rows.push({ key, label, value, unit: v === null ? '' : unit, raw: v });
  }
  return rows;
}

/** Show an error message in an element (or hide it with an empty message). */
export function showMsg(el, msg) {
  if (!el) return;
  el.textContent = msg || '';
  el.hidden = !msg;
}
