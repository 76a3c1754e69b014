//! Codec versions 2 and 3: per column, a transform chosen by estimated cost turns the stored
//! values (f32 or f64 bit patterns, small integers) into integer streams that [`super::range`]
//! codes. Version 3 is version 2 with more columns after the same ones (`v3.rs`, which builds
//! on this module). The layout is in the module documentation of [`super`].

use exoarm_control::runtime::{MAX_DOFS, MAX_FORCES, Sample};

use super::range::{Decoder, Encoder, IntModel, Truncated};
use super::{DecodeError, DecodedChunk, phase_code};

pub(super) const VERSION: u8 = 2;
/// Most samples a version 2 chunk holds (65 s at 1 kHz): a corrupt header cannot make the
/// decoder allocate more than a few MB. Longer runs of samples are stored as version 1.
pub(super) const MAX_SAMPLES: usize = 1 << 16;

impl From<Truncated> for DecodeError {
    fn from(_: Truncated) -> Self {
        DecodeError::Truncated
    }
}

// ------------------------------------------------------------------ ordered integers

/// The bits of `v` as an integer that orders like the float (−0 is −1, +0 is 0; NaNs beyond
/// the infinities); its own inverse.
fn ord32(v: f32) -> i64 {
    let b = v.to_bits() as i32;
    i64::from(if b < 0 { b ^ 0x7fff_ffff } else { b })
}

fn from_ord32(x: i64) -> f32 {
    let b = x as i32;
    f32::from_bits((if b < 0 { b ^ 0x7fff_ffff } else { b }) as u32)
}

fn ord64(v: f64) -> i64 {
    let b = v.to_bits() as i64;
    if b < 0 { b ^ 0x7fff_ffff_ffff_ffff } else { b }
}

fn from_ord64(x: i64) -> f64 {
    f64::from_bits((if x < 0 { x ^ 0x7fff_ffff_ffff_ffff } else { x }) as u64)
}

fn zigzag(x: i64) -> u64 {
    ((x << 1) ^ (x >> 63)) as u64
}

fn unzigzag(u: u64) -> i64 {
    ((u >> 1) as i64) ^ -((u & 1) as i64)
}

// ------------------------------------------------------------------ columns

/// What a column stores.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    F32,
    F64,
    Int,
}

impl Kind {
    /// The ordered integer of `x` rounded to this kind — 0 for a NaN, whose bits arithmetic does
    /// not fix portably (the residual then carries the stored NaN's bits whole).
    #[inline]
    fn base(self, x: f64) -> i64 {
        match self {
            Kind::F32 => {
                let f = x as f32;
                if f.is_nan() { 0 } else { ord32(f) }
            }
            Kind::F64 => {
                if x.is_nan() {
                    0
                } else {
                    ord64(x)
                }
            }
            Kind::Int => x as i64,
        }
    }

    /// The value whose ordered integer is `x`.
    #[inline]
    fn value(self, x: i64) -> f64 {
        match self {
            Kind::F32 => f64::from(from_ord32(x)),
            Kind::F64 => from_ord64(x),
            Kind::Int => x as f64,
        }
    }
}

/// One stored column: ordered integers and, for floats, the values.
#[derive(Debug)]
pub(super) struct Column {
    kind: Kind,
    x: Vec<i64>,
    v: Vec<f64>,
    /// The step the values were quantised to, if the writer knows it (tried as a lattice).
    lsb: Option<f64>,
}

impl Column {
    pub(super) fn f32s(values: impl Iterator<Item = f32>) -> Self {
        let (x, v) = values.map(|f| (ord32(f), f64::from(f))).unzip();
        Self {
            kind: Kind::F32,
            x,
            v,
            lsb: None,
        }
    }

    /// f32 values quantised to whole steps of `lsb`: each `(k · lsb) as f32` (or NaN).
    pub(super) fn quantised(values: impl Iterator<Item = f32>, lsb: f64) -> Self {
        Self {
            lsb: Some(lsb),
            ..Self::f32s(values)
        }
    }

    fn time(values: impl Iterator<Item = f64>) -> Self {
        let (x, v) = values.map(|t| (ord64(t), t)).unzip();
        Self {
            kind: Kind::F64,
            x,
            v,
            lsb: None,
        }
    }

    fn ints(values: impl Iterator<Item = i64>) -> Self {
        Self {
            kind: Kind::Int,
            x: values.collect(),
            v: Vec::new(),
            lsb: None,
        }
    }
}

/// The columns of version 1, in its order: time, (reference, position) per DoF, forces,
/// phase, repetition.
pub(super) fn columns_of_samples(
    samples: &[Sample],
    dofs: &[usize],
    n_forces: usize,
) -> Vec<Column> {
    let mut cols = Vec::with_capacity(3 + 2 * dofs.len() + n_forces);
    cols.push(Column::time(samples.iter().map(|s| s.exercise_t_s)));
    for &d in dofs {
        cols.push(Column::f32s(samples.iter().map(|s| s.reference[d] as f32)));
        cols.push(Column::f32s(samples.iter().map(|s| s.position[d] as f32)));
    }
    for f in 0..n_forces {
        cols.push(Column::f32s(samples.iter().map(|s| s.force[f] as f32)));
    }
    cols.push(Column::ints(
        samples.iter().map(|s| i64::from(phase_code(s.phase))),
    ));
    cols.push(Column::ints(samples.iter().map(|s| i64::from(s.rep))));
    cols
}

// ------------------------------------------------------------------ prediction

/// How a column's primary stream is predicted: from its last values (`order` 0–3: zero, the
/// previous value, linear, quadratic extrapolation) or on a grid (`order` [`GRID`]: the first
/// value + `i · slope`), plus a constant `bias`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pred {
    order: u8,
    slope: i64,
    bias: i64,
}

const GRID: u8 = 4;
const PLAIN: Pred = Pred {
    order: 0,
    slope: 0,
    bias: 0,
};

#[derive(Debug)]
struct Predictor {
    p: Pred,
    h: [i64; 3],
    first: i64,
    i: i64,
}

impl Predictor {
    fn new(p: Pred) -> Self {
        Self {
            p,
            h: [0; 3],
            first: 0,
            i: 0,
        }
    }

    #[inline]
    fn predict(&self) -> i64 {
        let h = &self.h;
        let base = match self.p.order {
            0 => 0,
            1 => h[0],
            2 => h[0].wrapping_mul(2).wrapping_sub(h[1]),
            3 => h[0]
                .wrapping_mul(3)
                .wrapping_sub(h[1].wrapping_mul(3))
                .wrapping_add(h[2]),
            _ if self.i == 0 => 0,
            _ => self.first.wrapping_add(self.i.wrapping_mul(self.p.slope)),
        };
        base.wrapping_add(self.p.bias)
    }

    #[inline]
    fn push(&mut self, y: i64) {
        if self.i == 0 {
            self.first = y;
        }
        self.i += 1;
        self.h = [y, self.h[0], self.h[1]];
    }

    #[inline]
    fn residual(&mut self, y: i64) -> i64 {
        let r = y.wrapping_sub(self.predict());
        self.push(y);
        r
    }

    #[inline]
    fn value(&mut self, r: i64) -> i64 {
        let y = r.wrapping_add(self.predict());
        self.push(y);
        y
    }
}

/// Extrapolates to time `t` from the last values `v` (newest first) at times `ts`: `order` 1
/// through the last two (linear), 2 through the last three (quadratic, divided differences).
/// Not finite where the times do not allow it (the caller then falls back).
#[inline]
fn extrapolate(order: u8, t: f64, ts: &[f64; 3], v: &[f64; 3]) -> f64 {
    let d1 = (v[0] - v[1]) / (ts[0] - ts[1]);
    if order == 1 {
        return v[0] + d1 * (t - ts[0]);
    }
    let d0 = (v[1] - v[2]) / (ts[1] - ts[2]);
    let dd = (d1 - d0) / (ts[0] - ts[2]);
    v[0] + (t - ts[0]) * (d1 + (t - ts[1]) * dd)
}

/// Time-aware extrapolation of a float column (the live loop's samples are not evenly spaced:
/// its references follow the tick's measured time).
#[derive(Debug)]
struct TimedPredictor {
    order: u8,
    kind: Kind,
    ts: [f64; 3],
    v: [f64; 3],
    last_x: i64,
    n: usize,
}

impl TimedPredictor {
    fn new(order: u8, kind: Kind) -> Self {
        Self {
            order,
            kind,
            ts: [0.0; 3],
            v: [0.0; 3],
            last_x: 0,
            n: 0,
        }
    }

    /// The predicted ordered integer at `t`: the extrapolation rounded to the column's kind,
    /// or the previous value where it is not finite (or not enough values yet).
    #[inline]
    fn predict(&self, t: f64) -> i64 {
        if self.n <= usize::from(self.order) {
            return self.last_x;
        }
        let p = extrapolate(self.order, t, &self.ts, &self.v);
        if p.is_finite() {
            self.kind.base(p)
        } else {
            self.last_x
        }
    }

    #[inline]
    fn push(&mut self, t: f64, x: i64) {
        self.ts = [t, self.ts[0], self.ts[1]];
        self.v = [self.kind.value(x), self.v[0], self.v[1]];
        self.last_x = x;
        self.n += 1;
    }
}

// ------------------------------------------------------------------ transforms

#[derive(Debug, Clone, Copy, PartialEq)]
enum Transform {
    /// Every value has the same bits (kept in the descriptor); no stream.
    Constant(i64),
    /// The ordered integers themselves.
    Bits,
    /// `k · lsb` rounded to the column's kind: the `k` stream, then (unless `exact`) the
    /// residual in ordered-integer steps.
    Lattice { lsb: f64, exact: bool },
    /// The previous value + `m · lsb`, rounded: the `m` stream, then (unless `exact`) the
    /// residual.
    Step { lsb: f64, exact: bool },
    /// The difference from a time-aware extrapolation (`order` 1 or 2).
    Timed { order: u8 },
}

const T_CONSTANT: u8 = 0;
const T_BITS: u8 = 1;
const T_LATTICE: u8 = 2;
const T_STEP: u8 = 3;
const T_TIMED_LINEAR: u8 = 4;
const T_TIMED_QUADRATIC: u8 = 5;
const EXACT: u8 = 0x80;

/// `k` or `m` for a quotient, where it is a representable whole number.
#[inline]
fn whole(q: f64) -> Option<i64> {
    (q.is_finite() && q.abs() < 9.0e15).then(|| q.round() as i64)
}

/// The primary (`y`) and residual (`b`) streams of `t` on `col` (`time`: the time column's
/// values, for [`Transform::Timed`]).
fn forward(col: &Column, time: &[f64], t: Transform, y: &mut Vec<i64>, b: &mut Vec<i64>) {
    y.clear();
    b.clear();
    let kind = col.kind;
    match t {
        Transform::Constant(_) => {}
        Transform::Bits => y.extend_from_slice(&col.x),
        Transform::Lattice { lsb, .. } => {
            let mut k_prev = 0;
            for (&xi, &vi) in col.x.iter().zip(&col.v) {
                let k = whole(vi / lsb).unwrap_or(k_prev);
                y.push(k);
                b.push(xi.wrapping_sub(kind.base(k as f64 * lsb)));
                k_prev = k;
            }
        }
        Transform::Step { lsb, .. } => {
            let mut prev = 0.0f64;
            for (&xi, &vi) in col.x.iter().zip(&col.v) {
                let m = whole((vi - prev) / lsb).unwrap_or(0);
                y.push(m);
                b.push(xi.wrapping_sub(kind.base(prev + m as f64 * lsb)));
                prev = vi;
            }
        }
        Transform::Timed { order } => {
            let mut tp = TimedPredictor::new(order, kind);
            for (&xi, &ti) in col.x.iter().zip(time) {
                y.push(xi.wrapping_sub(tp.predict(ti)));
                tp.push(ti, xi);
            }
        }
    }
}

/// Estimated cost of coding `stream`, tenths of a bit (its values' bit lengths, about what
/// [`IntModel`] pays).
fn cost(stream: impl Iterator<Item = i64>) -> u64 {
    stream
        .map(|r| match zigzag(r) {
            0 => 3,
            u => 15 + 10 * u64::from(64 - u.leading_zeros()),
        })
        .sum()
}

/// The median of `values` (`sub`: scratch).
fn median(values: impl Iterator<Item = i64>, sub: &mut Vec<i64>) -> i64 {
    sub.clear();
    sub.extend(values);
    if sub.is_empty() {
        return 0;
    }
    let mid = sub.len() / 2;
    *sub.select_nth_unstable(mid).1
}

/// What [`Predictor`] predicts for `y[i]` without its bias (it depends on `y[..i]` only).
#[inline]
fn unbiased_prediction(y: &[i64], i: usize, p: Pred) -> i64 {
    let h = |k: usize| if i >= k { y[i - k] } else { 0 };
    let mut q = Predictor::new(Pred { bias: 0, ..p });
    q.h = [h(1), h(2), h(3)];
    q.i = i as i64;
    q.first = y.first().copied().unwrap_or(0);
    q.predict()
}

/// The cheapest predictor of `y` among `orders` (bias: the median residual of about 128 of
/// the values), and its cost.
fn best_pred(y: &[i64], orders: &[u8], sub: &mut Vec<i64>) -> (Pred, u64) {
    let mut best = (PLAIN, u64::MAX);
    let stride = (y.len() / 128).max(1);
    for &order in orders {
        let mut p = Pred {
            order,
            slope: 0,
            bias: 0,
        };
        if order == GRID {
            let steps = y.windows(2).step_by(stride);
            p.slope = median(steps.map(|w| w[1].wrapping_sub(w[0])), sub);
        }
        let residual = |i: usize| y[i].wrapping_sub(unbiased_prediction(y, i, p));
        p.bias = median((1..y.len()).step_by(stride).map(residual), sub);
        let mut pr = Predictor::new(p);
        let c = cost(y.iter().map(|&v| pr.residual(v)));
        if c < best.1 {
            best = (p, c);
        }
    }
    best
}

/// The smallest step between consecutive values, refined over the differences that are whole
/// multiples of it — if most are (quantised data).
fn step_estimate(v: &[f64]) -> Option<f64> {
    let steps = || {
        v.windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .filter(|d| *d > 0.0 && d.is_finite())
    };
    let min = steps().fold(f64::INFINITY, f64::min);
    if !min.is_finite() {
        return None;
    }
    let (mut sum_d, mut sum_m, mut on, mut off) = (0.0, 0.0, 0usize, 0usize);
    for d in steps() {
        let q = d / min;
        let m = q.round();
        if m > 1.0e6 || (q - m).abs() > 0.1 {
            off += 1;
        } else {
            sum_d += d;
            sum_m += m;
            on += 1;
        }
    }
    (on >= 8 && off * 10 <= on).then(|| sum_d / sum_m)
}

/// An lsb for which every non-zero finite f32 value is `k · lsb` rounded, with `k` from the
/// rough `step`: the middle of the intersection of each value's interval of such lsbs.
fn lattice_estimate(col: &Column, step: f64) -> Option<f64> {
    if col.kind != Kind::F32 {
        return None;
    }
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut any = false;
    for &vi in &col.v {
        if !vi.is_finite() || vi == 0.0 {
            continue;
        }
        let k = (vi / step).round();
        if k == 0.0 || k.abs() > 1.0e7 {
            return None;
        }
        // The f32 neighbours: the values that round to `vi` lie between the midpoints.
        let bits = (vi as f32).to_bits();
        let up = f64::from(f32::from_bits(bits.wrapping_add(1)));
        let down = f64::from(f32::from_bits(bits.wrapping_sub(1)));
        let (a, b) = ((vi + down) / 2.0, (vi + up) / 2.0);
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        let (la, lb) = if k > 0.0 {
            (a / k, b / k)
        } else {
            (b / k, a / k)
        };
        lo = lo.max(la);
        hi = hi.min(lb);
        any = true;
    }
    (any && lo <= hi && (lo + hi) / 2.0 > 0.0).then_some((lo + hi) / 2.0)
}

#[derive(Debug, Clone, Copy)]
struct Choice {
    transform: Transform,
    pred: Pred,
}

/// The predictors tried: the grid on the time column only, and on the `k` and `m` streams of
/// quantised data the orders that ever win there.
const TIME_ORDERS: [u8; 5] = [0, 1, 2, 3, GRID];
const BITS_ORDERS: [u8; 4] = [0, 1, 2, 3];
const LATTICE_ORDERS: [u8; 3] = [0, 1, 2];
const STEP_ORDERS: [u8; 2] = [0, 1];
/// Steps of the live loop's clock: its times are whole nanoseconds (apart from rounding).
const TIME_STEPS: [f64; 1] = [1e-9];

/// The cheapest transform and predictor of `col` by estimated cost.
fn choose(col: &Column, time: &[f64], is_time: bool) -> Choice {
    let x = &col.x;
    if x.iter().all(|&xi| xi == x[0]) {
        return Choice {
            transform: Transform::Constant(x.first().copied().unwrap_or(0)),
            pred: PLAIN,
        };
    }
    let n = x.len();
    let (mut y, mut b) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut sub = Vec::with_capacity(256);
    let mut best = (
        Choice {
            transform: Transform::Bits,
            pred: PLAIN,
        },
        u64::MAX,
    );
    let mut consider = |t: Transform, orders: &[u8], best: &mut (Choice, u64)| {
        forward(col, time, t, &mut y, &mut b);
        let exact = b.iter().all(|&r| r == 0);
        let (pred, mut c) = best_pred(&y, orders, &mut sub);
        if !exact {
            c += cost(b.iter().copied());
        }
        if c < best.1 {
            let transform = match t {
                Transform::Lattice { lsb, .. } => Transform::Lattice { lsb, exact },
                Transform::Step { lsb, .. } => Transform::Step { lsb, exact },
                t => t,
            };
            *best = (Choice { transform, pred }, c);
        }
    };
    let orders: &[u8] = if is_time { &TIME_ORDERS } else { &BITS_ORDERS };
    consider(Transform::Bits, orders, &mut best);
    if col.kind == Kind::Int {
        return best.0;
    }
    if col.kind == Kind::F32 {
        consider(Transform::Timed { order: 1 }, &[0], &mut best);
        consider(Transform::Timed { order: 2 }, &[0], &mut best);
    }
    if let Some(lsb) = col.lsb {
        let lattice = Transform::Lattice { lsb, exact: false };
        consider(lattice, &LATTICE_ORDERS, &mut best);
    }
    if is_time {
        for lsb in TIME_STEPS {
            consider(
                Transform::Lattice { lsb, exact: false },
                &TIME_ORDERS,
                &mut best,
            );
            consider(
                Transform::Step { lsb, exact: false },
                &STEP_ORDERS,
                &mut best,
            );
        }
    }
    if let Some(step) = step_estimate(&col.v) {
        if let Some(lsb) = lattice_estimate(col, step) {
            let lattice = Transform::Lattice { lsb, exact: false };
            consider(lattice, &LATTICE_ORDERS, &mut best);
        }
        consider(
            Transform::Step {
                lsb: step,
                exact: false,
            },
            &STEP_ORDERS,
            &mut best,
        );
    }
    best.0
}

// ------------------------------------------------------------------ chunk

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// The version `version` chunk of `cols` (`n` samples; the layout of [`columns_of_samples`],
/// then for a later version its extra columns).
pub(super) fn encode(
    version: u8,
    n: usize,
    n_dofs: usize,
    n_forces: usize,
    cols: &[Column],
) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + 2 * n * cols.len());
    out.push(version);
    varint(&mut out, n as u64);
    varint(&mut out, n_dofs as u64);
    varint(&mut out, n_forces as u64);
    let time = &cols[0].v;
    let choices: Vec<Choice> = cols
        .iter()
        .enumerate()
        .map(|(i, col)| choose(col, time, i == 0))
        .collect();
    for ch in &choices {
        let order = ch.pred.order << 4;
        let exact = |e: bool| if e { EXACT } else { 0 };
        match ch.transform {
            Transform::Constant(x) => {
                out.push(T_CONSTANT);
                varint(&mut out, zigzag(x));
                continue;
            }
            Transform::Bits => out.push(T_BITS | order),
            Transform::Lattice { lsb, exact: e } => {
                out.push(T_LATTICE | order | exact(e));
                out.extend_from_slice(&lsb.to_le_bytes());
            }
            Transform::Step { lsb, exact: e } => {
                out.push(T_STEP | order | exact(e));
                out.extend_from_slice(&lsb.to_le_bytes());
            }
            Transform::Timed { order: 1 } => out.push(T_TIMED_LINEAR | order),
            Transform::Timed { .. } => out.push(T_TIMED_QUADRATIC | order),
        }
        varint(&mut out, zigzag(ch.pred.bias));
        if ch.pred.order == GRID {
            varint(&mut out, zigzag(ch.pred.slope));
        }
    }
    let mut enc = Encoder::new(out);
    let (mut y, mut b) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for (col, ch) in cols.iter().zip(&choices) {
        forward(col, time, ch.transform, &mut y, &mut b);
        let mut model = IntModel::new();
        let mut pr = Predictor::new(ch.pred);
        for &yi in &y {
            model.encode(&mut enc, zigzag(pr.residual(yi)));
        }
        let exact = matches!(
            ch.transform,
            Transform::Lattice { exact: true, .. } | Transform::Step { exact: true, .. }
        );
        if !exact && !b.is_empty() {
            let mut model = IntModel::new();
            for &r in &b {
                model.encode(&mut enc, zigzag(r));
            }
        }
    }
    enc.finish()
}

struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    fn u8(&mut self) -> Result<u8, DecodeError> {
        let (&b, rest) = self.bytes.split_first().ok_or(DecodeError::Truncated)?;
        self.bytes = rest;
        Ok(b)
    }

    fn varint(&mut self) -> Result<u64, DecodeError> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.u8()?;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(DecodeError::Corrupt("varint longer than 64 bits"))
    }

    fn f64(&mut self) -> Result<f64, DecodeError> {
        if self.bytes.len() < 8 {
            return Err(DecodeError::Truncated);
        }
        let (head, rest) = self.bytes.split_at(8);
        self.bytes = rest;
        let mut a = [0u8; 8];
        a.copy_from_slice(head);
        Ok(f64::from_le_bytes(a))
    }
}

fn descriptor(r: &mut Reader) -> Result<Choice, DecodeError> {
    let tag = r.u8()?;
    let order = (tag >> 4) & 0x7;
    let exact = tag & EXACT != 0;
    let transform = match tag & 0x0f {
        T_CONSTANT => {
            return Ok(Choice {
                transform: Transform::Constant(unzigzag(r.varint()?)),
                pred: PLAIN,
            });
        }
        T_BITS => Transform::Bits,
        T_LATTICE => Transform::Lattice {
            lsb: r.f64()?,
            exact,
        },
        T_STEP => Transform::Step {
            lsb: r.f64()?,
            exact,
        },
        T_TIMED_LINEAR => Transform::Timed { order: 1 },
        T_TIMED_QUADRATIC => Transform::Timed { order: 2 },
        _ => return Err(DecodeError::Corrupt("unknown column transform")),
    };
    if order > GRID {
        return Err(DecodeError::Corrupt("unknown predictor"));
    }
    let bias = unzigzag(r.varint()?);
    let slope = if order == GRID {
        unzigzag(r.varint()?)
    } else {
        0
    };
    Ok(Choice {
        transform,
        pred: Pred { order, slope, bias },
    })
}

/// Decodes one column's streams into ordered integers.
fn decode_column(
    ch: Choice,
    kind: Kind,
    n: usize,
    time: &[f64],
    dec: &mut Decoder,
) -> Result<Vec<i64>, DecodeError> {
    let mut x = Vec::with_capacity(n);
    let mut model = IntModel::new();
    let mut pr = Predictor::new(ch.pred);
    let mut primary = |dec: &mut Decoder| -> Result<i64, DecodeError> {
        Ok(pr.value(unzigzag(model.decode(dec)?)))
    };
    match ch.transform {
        Transform::Constant(c) => x.resize(n, c),
        Transform::Bits => {
            for _ in 0..n {
                x.push(primary(dec)?);
            }
        }
        Transform::Lattice { lsb, exact } => {
            for _ in 0..n {
                let k = primary(dec)?;
                x.push(kind.base(k as f64 * lsb));
            }
            if !exact {
                let mut residual = IntModel::new();
                for xi in &mut x {
                    *xi = xi.wrapping_add(unzigzag(residual.decode(dec)?));
                }
            }
        }
        Transform::Step { lsb, exact } => {
            let mut ms = Vec::with_capacity(n);
            for _ in 0..n {
                ms.push(primary(dec)?);
            }
            let mut residual = (!exact).then(IntModel::new);
            let mut prev = 0.0f64;
            for m in ms {
                let mut xi = kind.base(prev + m as f64 * lsb);
                if let Some(residual) = residual.as_mut() {
                    xi = xi.wrapping_add(unzigzag(residual.decode(dec)?));
                }
                prev = kind.value(xi);
                x.push(xi);
            }
        }
        Transform::Timed { order } => {
            if time.len() != n {
                return Err(DecodeError::Corrupt("time extrapolated in time"));
            }
            let mut tp = TimedPredictor::new(order, kind);
            for &t in time {
                let xi = primary(dec)?.wrapping_add(tp.predict(t));
                tp.push(t, xi);
                x.push(xi);
            }
        }
    }
    Ok(x)
}

/// Decodes a version 2 chunk (`bytes` from its version byte on; no effort nor support level:
/// NaN).
pub(super) fn decode(bytes: &[u8]) -> Result<DecodedChunk, DecodeError> {
    Ok(decode_columns(bytes, VERSION, |_| 0)?.0)
}

/// Decodes a chunk of version `version`: version 2's columns, then `extra(n_dofs)` more f32
/// columns (a later version's), returned beside the chunk (whose effort and support level
/// are NaN).
pub(super) fn decode_columns(
    bytes: &[u8],
    version: u8,
    extra: impl Fn(usize) -> usize,
) -> Result<(DecodedChunk, Vec<Vec<f32>>), DecodeError> {
    let mut r = Reader { bytes };
    let found = r.u8()?;
    if found != version {
        return Err(DecodeError::Version(found));
    }
    let n = r.varint()?;
    let n_dofs = r.varint()?;
    let n_forces = r.varint()?;
    if n > MAX_SAMPLES as u64 || n_dofs > MAX_DOFS as u64 || n_forces > MAX_FORCES as u64 {
        return Err(DecodeError::Corrupt("implausible chunk dimensions"));
    }
    let (n, n_dofs, n_forces) = (n as usize, n_dofs as usize, n_forces as usize);
    let n_floats = 2 * n_dofs + n_forces;
    let n_extra = extra(n_dofs);
    let choices = (0..n_floats + 3 + n_extra)
        .map(|_| descriptor(&mut r))
        .collect::<Result<Vec<_>, _>>()?;
    let mut dec = Decoder::new(r.bytes)?;

    let t_x = decode_column(choices[0], Kind::F64, n, &[], &mut dec)?;
    let t_s: Vec<f64> = t_x.into_iter().map(from_ord64).collect();
    let mut floats = Vec::with_capacity(n_floats);
    for &ch in &choices[1..=n_floats] {
        let x = decode_column(ch, Kind::F32, n, &t_s, &mut dec)?;
        floats.push(x.into_iter().map(from_ord32).collect::<Vec<f32>>());
    }
    let phase = decode_column(choices[n_floats + 1], Kind::Int, n, &t_s, &mut dec)?;
    let rep = decode_column(choices[n_floats + 2], Kind::Int, n, &t_s, &mut dec)?;
    let mut extra = Vec::with_capacity(n_extra);
    for &ch in &choices[n_floats + 3..] {
        let x = decode_column(ch, Kind::F32, n, &t_s, &mut dec)?;
        extra.push(x.into_iter().map(from_ord32).collect::<Vec<f32>>());
    }

    let mut floats = floats.into_iter();
    let mut reference = Vec::with_capacity(n_dofs);
    let mut position = Vec::with_capacity(n_dofs);
    for _ in 0..n_dofs {
        reference.extend(floats.next());
        position.extend(floats.next());
    }
    let chunk = DecodedChunk {
        t_s,
        reference,
        position,
        force: floats.collect(),
        phase: phase.into_iter().map(|p| p as u8).collect(),
        rep: rep.into_iter().map(|p| p as u32).collect(),
        effort: vec![vec![f32::NAN; n]; n_dofs],
        modelled_effort: vec![vec![f32::NAN; n]; n_dofs],
        limb_model_effort: vec![vec![f32::NAN; n]; n_dofs],
        assistance: vec![f32::NAN; n],
    };
    Ok((chunk, extra))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f32_column(v: impl Iterator<Item = f64>) -> Column {
        Column::f32s(v.map(|x| x as f32))
    }

    /// The transform each kind of data is given (the round-trip properties in `codec.rs` make
    /// the same kinds of data, so every transform is checked there).
    #[test]
    fn each_kind_of_data_gets_its_transform() {
        let even: Vec<f64> = (0..1000).map(|i| i as f64 * 1e-3).collect();
        let mut x = 1u64;
        let mut noise = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 5) as f64 - 2.0
        };
        let pick = |col: &Column, time: &[f64], is_time: bool| choose(col, time, is_time).transform;

        let force = f32_column(
            (0..1000).map(|i| (120.0 + (i as f64 * 0.01).sin() * 30.0 + noise()).round() * 0.1),
        );
        assert!(matches!(
            pick(&force, &even, false),
            Transform::Lattice { exact: true, .. }
        ));

        let step = 2.0 * std::f64::consts::PI / 220_000.0;
        let encoder = f32_column(
            (0..1000).map(|i| 1.234 + ((i as f64 * 0.004).sin() * 900.0).round() * step),
        );
        assert!(matches!(
            pick(&encoder, &even, false),
            Transform::Step { .. } | Transform::Lattice { .. }
        ));

        let live: Vec<f64> = (0..1000u64)
            .map(|i| {
                let ns = 9_000_000_000 + i * 1_000_000 + (i * 7919) % 3000;
                std::time::Duration::from_nanos(ns).as_secs_f64() - 8.5
            })
            .collect();
        let t = pick(&Column::time(live.iter().copied()), &[], true);
        assert!(
            matches!(t, Transform::Lattice { .. } | Transform::Step { .. }),
            "{t:?}"
        );

        let reference = f32_column(live.iter().map(|t| 0.02 * (t * 3.0).sin()));
        assert!(matches!(
            pick(&reference, &live, false),
            Transform::Timed { .. }
        ));

        let nan = f32_column((0..1000).map(|_| f64::NAN));
        assert!(matches!(pick(&nan, &even, false), Transform::Constant(_)));
        assert_eq!(
            pick(&Column::ints((0..1000).map(|i| i / 300)), &even, false),
            Transform::Bits
        );
    }

    #[test]
    fn ordered_integers_order_like_the_floats() {
        let values = [
            f32::NEG_INFINITY,
            -1.0,
            -1e-40,
            -0.0,
            0.0,
            1e-40,
            1.0,
            f32::INFINITY,
        ];
        for w in values.windows(2) {
            assert!(ord32(w[0]) < ord32(w[1]), "{} {}", w[0], w[1]);
        }
        for v in values.iter().chain(&[f32::NAN, -f32::NAN]) {
            assert_eq!(from_ord32(ord32(*v)).to_bits(), v.to_bits());
        }
        for v in [f64::MIN, -0.0, 0.0, 5e-324, f64::NAN, f64::MAX] {
            assert_eq!(from_ord64(ord64(v)).to_bits(), v.to_bits());
        }
        for x in [0i64, -1, 1, i64::MIN, i64::MAX] {
            assert_eq!(unzigzag(zigzag(x)), x);
        }
    }
}
