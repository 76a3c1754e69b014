// 2-D canvas views of the live data: the GH centre in the sagittal plane over the 3RRP workspace,
// and a stick figure of the arm (side and front views) from the DoF positions.

const TRACE_S = 10;

/** Size a canvas's backing store to its CSS box × devicePixelRatio; returns [w, h] in CSS px. */
function fit(canvas, aspect) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(160, Math.round(canvas.clientWidth || canvas.width));
  const hgt = Math.round(w * aspect);
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(hgt * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(hgt * dpr);
    canvas.style.height = `${hgt}px`;
  }
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return [w, hgt, ctx];
}

export class GhPlane {
  constructor(canvas) {
    this.canvas = canvas;
    this.trace = [];       // {t, x, z, rx, rz}
    this.zoom = 'gh';      // gh | ws
    this.workspace = null; // {points, gridN, lMax}
    this.radius = 0.12;    // workspace disc radius, m
    this.limits = { x: [-0.025, 0.025], z: [-0.05, 0.03] };
    this.dirty = true;
  }

  configure({ radius, limits, workspace }) {
    if (typeof radius === 'number') this.radius = radius;
    if (limits) this.limits = limits;
    if (workspace !== undefined) this.workspace = workspace;
    this.dirty = true;
  }

  push(t, x, z, rx, rz) {
    if (!Number.isFinite(x) || !Number.isFinite(z)) return;
    const last = this.trace[this.trace.length - 1];
    if (last && t < last.t - 0.5) this.trace = [];
    this.trace.push({ t, x, z, rx, rz });
    const cutoff = t - TRACE_S;
    let k = 0;
    while (k < this.trace.length && this.trace[k].t < cutoff) k++;
    if (k) this.trace.splice(0, k);
    this.dirty = true;
  }

  clear() { this.trace = []; this.dirty = true; }

  draw(force = false) {
    if (!this.dirty && !force) return false;
    this.dirty = false;
    const [w, hh, ctx] = fit(this.canvas, 0.62);
    const half = this.zoom === 'ws' ? this.radius * 1.12
      : 1.35 * Math.max(...this.limits.x.map(Math.abs), ...this.limits.z.map(Math.abs));
    const s = Math.min(w, hh) / (2 * half);
    const cx = w / 2; const cz = hh / 2;
    const X = (x) => cx + x * s; const Z = (z) => cz - z * s;
    ctx.clearRect(0, 0, w, hh);
    ctx.fillStyle = '#fafafa';
    ctx.fillRect(0, 0, w, hh);
    // workspace: reachable grid cells shaded by manipulability, and the disc
    const ws = this.workspace;
    if (ws && ws.points.length) {
      const cell = (2 * ws.lMax) / (ws.gridN - 1);
      for (const p of ws.points) {
        if (!p.reachable) continue;
        const a = 0.08 + 0.3 * Math.max(0, Math.min(1, p.manipulability_ratio || 0));
        ctx.fillStyle = `rgba(0, 114, 178, ${a.toFixed(3)})`;
        ctx.fillRect(X(p.x_m - cell / 2), Z(p.z_m + cell / 2), cell * s + 0.5, cell * s + 0.5);
      }
    }
    ctx.strokeStyle = '#0b3d91';
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(cx, cz, this.radius * s, 0, 2 * Math.PI);
    ctx.stroke();
    // GH range of the device
    ctx.setLineDash([6, 4]);
    ctx.strokeStyle = '#444';
    ctx.lineWidth = 1.5;
    const [x0, x1] = this.limits.x; const [z0, z1] = this.limits.z;
    ctx.strokeRect(X(x0), Z(z1), (x1 - x0) * s, (z1 - z0) * s);
    ctx.setLineDash([]);
    // axes through home
    ctx.strokeStyle = '#999';
    ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(0, cz); ctx.lineTo(w, cz); ctx.moveTo(cx, 0); ctx.lineTo(cx, hh); ctx.stroke();
    ctx.fillStyle = '#111';
    ctx.font = '13px system-ui, sans-serif';
    ctx.fillText('forward →', w - 78, cz - 6);
    ctx.fillText('↑ up', cx + 6, 16);
    // scale bar
    const bar = this.zoom === 'ws' ? 0.05 : 0.01;
    ctx.lineWidth = 3;
    ctx.beginPath(); ctx.moveTo(10, hh - 12); ctx.lineTo(10 + bar * s, hh - 12); ctx.stroke();
    ctx.fillText(`${bar * 1000} mm`, 14 + bar * s, hh - 7);
    // traces: reference dashed, measured solid
    const tr = this.trace;
    if (tr.length > 1) {
      ctx.lineWidth = 2;
      ctx.strokeStyle = '#d55e00';
      ctx.setLineDash([6, 5]);
      ctx.beginPath();
      let started = false;
      for (const p of tr) {
        if (!Number.isFinite(p.rx) || !Number.isFinite(p.rz)) { started = false; continue; }
        if (started) ctx.lineTo(X(p.rx), Z(p.rz)); else { ctx.moveTo(X(p.rx), Z(p.rz)); started = true; }
      }
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.strokeStyle = '#0072b2';
      ctx.lineWidth = 2.5;
      ctx.beginPath();
      tr.forEach((p, i) => (i ? ctx.lineTo(X(p.x), Z(p.z)) : ctx.moveTo(X(p.x), Z(p.z))));
      ctx.stroke();
    }
    const last = tr[tr.length - 1];
    if (last) {
      if (Number.isFinite(last.rx) && Number.isFinite(last.rz)) {
        ctx.strokeStyle = '#d55e00'; ctx.lineWidth = 3;
        ctx.beginPath(); ctx.arc(X(last.rx), Z(last.rz), 7, 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.fillStyle = '#0072b2';
      ctx.beginPath(); ctx.arc(X(last.x), Z(last.z), 5.5, 0, 2 * Math.PI); ctx.fill();
    }
    return true;
  }
}

/** Angles of the arm from a DoF map (either device's names); missing ones are 0 / the defaults. */
function armPose(m) {
  if (!m) return null;
  const num = (...names) => { for (const n of names) if (typeof m[n] === 'number' && Number.isFinite(m[n])) return m[n]; return null; };
  const flex = num('flexion_rad', 'shoulder_flexion_rad');
  const abd = num('abduction_rad', 'shoulder_abduction_rad');
  const elbow = num('elbow_rad');
  if (flex === null && abd === null && elbow === null) return null;
  return { flex: flex || 0, abd: abd || 0, elbow: elbow || 0, gx: num('gh_x_m') || 0, gz: num('gh_z_m') || 0 };
}

export class ArmFigure {
  constructor(canvas) {
    this.canvas = canvas;
    this.pos = null;
    this.ref = null;
    this.upper = 0.33;
    this.fore = 0.262;
    this.dirty = true;
  }

  setLengths(upper, fore) {
    if (typeof upper === 'number' && upper > 0) this.upper = upper;
    if (typeof fore === 'number' && fore > 0) this.fore = fore;
    this.dirty = true;
  }

  set(pos, ref) { this.pos = armPose(pos); this.ref = armPose(ref); this.dirty = true; }
  clear() { this.pos = null; this.ref = null; this.dirty = true; }

  draw(force = false) {
    if (!this.dirty && !force) return false;
    this.dirty = false;
    const [w, hh, ctx] = fit(this.canvas, 0.4);
    ctx.clearRect(0, 0, w, hh);
    ctx.fillStyle = '#fafafa';
    ctx.fillRect(0, 0, w, hh);
    const panel = w / 2;
    const L = this.upper + this.fore;
    const s = Math.min(panel, hh) / (2.15 * L);
    ctx.font = '13px system-ui, sans-serif';
    ctx.fillStyle = '#111';
    ctx.fillText('side', 8, 16);
    ctx.fillText('front', panel + 8, 16);
    ctx.strokeStyle = '#ccc'; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(panel, 4); ctx.lineTo(panel, hh - 4); ctx.stroke();
    const sx0 = panel * 0.45; const sz0 = hh * 0.42;
    const fx0 = panel + panel * 0.4;
    const drawPose = (p, style) => {
      if (!p) return;
      ctx.strokeStyle = style.color; ctx.lineWidth = style.width; ctx.setLineDash(style.dash || []);
      ctx.lineCap = 'round';
      // side view: x forward (right), z up; flexion 0 = hanging
      const S = [sx0 + p.gx * s, sz0 - p.gz * s];
      const E = [S[0] + Math.sin(p.flex) * this.upper * s, S[1] + Math.cos(p.flex) * this.upper * s];
      const a = p.flex + p.elbow;
      const W = [E[0] + Math.sin(a) * this.fore * s, E[1] + Math.cos(a) * this.fore * s];
      ctx.beginPath(); ctx.moveTo(...S); ctx.lineTo(...E); ctx.lineTo(...W); ctx.stroke();
      // front view: abduction 0 = hanging, the arm out to the side
      const F = [fx0, sz0];
      const E2 = [F[0] + Math.sin(p.abd) * this.upper * s, F[1] + Math.cos(p.abd) * this.upper * s];
      const fore = this.fore * Math.cos(p.elbow) * s; // the forearm points forward: foreshortened
      const W2 = [E2[0] + Math.sin(p.abd) * fore, E2[1] + Math.cos(p.abd) * fore];
      ctx.beginPath(); ctx.moveTo(...F); ctx.lineTo(...E2); ctx.lineTo(...W2); ctx.stroke();
      ctx.setLineDash([]);
      if (style.joints) {
        ctx.fillStyle = style.color;
        for (const pt of [S, E, F, E2]) { ctx.beginPath(); ctx.arc(pt[0], pt[1], 4.5, 0, 2 * Math.PI); ctx.fill(); }
      }
    };
    // torso
    ctx.strokeStyle = '#777'; ctx.lineWidth = 8; ctx.lineCap = 'round'; ctx.setLineDash([]);
    ctx.beginPath(); ctx.moveTo(sx0 - 0.06 * s, sz0 - 0.02 * s); ctx.lineTo(sx0 - 0.06 * s, hh - 6); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(fx0 - 0.03 * s, sz0); ctx.lineTo(fx0 - 0.2 * s, sz0); ctx.moveTo(fx0 - 0.12 * s, sz0); ctx.lineTo(fx0 - 0.12 * s, hh - 6); ctx.stroke();
    drawPose(this.ref, { color: '#d55e00', width: 3, dash: [7, 5] });
    drawPose(this.pos, { color: '#0072b2', width: 6, joints: true });
    if (!this.pos) { ctx.fillStyle = '#444'; ctx.fillText('no data', 8, hh - 10); }
    return true;
  }
}
