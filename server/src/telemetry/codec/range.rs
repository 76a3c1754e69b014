//! The entropy coder of codec version 2: a binary adaptive range coder (LZMA's carry-less
//! scheme: 32-bit range, 15-bit probabilities) and [`IntModel`], which codes a stream of
//! unsigned integers (zigzagged residuals) with it.
//!
//! Every probability adapts at a rate that starts fast (a first observation moves it halfway)
//! and settles at 1/16 after four: chunks are short (a second of telemetry per stream) and
//! the measured data compress best with fast adaptation. Encoder and decoder run the same
//! integer arithmetic, so the stream is portable.

const PROB_BITS: u32 = 15;
const PROB_ONE: u16 = 1 << PROB_BITS;
/// Probabilities stay this far from 0 and 1 (a near-certain bit still costs ~0.0014 bit).
const PROB_MARGIN: u16 = 32;
const ADAPT_START: u8 = 1;
const ADAPT_MAX: u8 = 4;
const TOP: u32 = 1 << 24;

/// The probability that the next bit is 0, and how fast it adapts.
#[derive(Debug, Clone, Copy)]
struct Prob {
    p: u16,
    shift: u8,
}

const FRESH: Prob = Prob {
    p: PROB_ONE / 2,
    shift: ADAPT_START,
};

impl Prob {
    #[inline]
    fn update(&mut self, bit: bool) {
        if bit {
            self.p -= self.p >> self.shift;
        } else {
            self.p += (PROB_ONE - self.p) >> self.shift;
        }
        if self.shift < ADAPT_MAX {
            self.shift += 1;
        }
        self.p = self.p.clamp(PROB_MARGIN, PROB_ONE - PROB_MARGIN);
    }

    /// The part of `range` given to a 0 (never 0 nor all of it, as `range` ≥ 2²⁴).
    #[inline]
    fn bound(&self, range: u32) -> u32 {
        (range >> PROB_BITS) * u32::from(self.p)
    }
}

#[derive(Debug)]
pub(super) struct Encoder {
    low: u64,
    range: u32,
    cache: u8,
    cache_size: u64,
    out: Vec<u8>,
}

impl Encoder {
    /// Appends the coded stream to `out`.
    pub(super) fn new(out: Vec<u8>) -> Self {
        Self {
            low: 0,
            range: u32::MAX,
            cache: 0,
            cache_size: 1,
            out,
        }
    }

    fn shift_low(&mut self) {
        if (self.low as u32) < 0xFF00_0000 || (self.low >> 32) != 0 {
            let carry = (self.low >> 32) as u8;
            let mut byte = self.cache;
            loop {
                self.out.push(byte.wrapping_add(carry));
                byte = 0xFF;
                self.cache_size -= 1;
                if self.cache_size == 0 {
                    break;
                }
            }
            self.cache = (self.low >> 24) as u8;
        }
        self.cache_size += 1;
        self.low = (self.low & 0x00FF_FFFF) << 8;
    }

    #[inline]
    fn normalize(&mut self) {
        while self.range < TOP {
            self.range <<= 8;
            self.shift_low();
        }
    }

    #[inline]
    fn bit(&mut self, prob: &mut Prob, bit: bool) {
        let bound = prob.bound(self.range);
        if bit {
            self.low += u64::from(bound);
            self.range -= bound;
        } else {
            self.range = bound;
        }
        prob.update(bit);
        self.normalize();
    }

    /// The low `bits` bits of `value`, each with probability ½.
    #[inline]
    fn direct(&mut self, value: u64, bits: u32) {
        for i in (0..bits).rev() {
            self.range >>= 1;
            if (value >> i) & 1 == 1 {
                self.low += u64::from(self.range);
            }
            self.normalize();
        }
    }

    /// Flushes the coder; the bytes written so far.
    pub(super) fn finish(mut self) -> Vec<u8> {
        for _ in 0..5 {
            self.shift_low();
        }
        self.out
    }
}

/// The coded stream ended before the values it promised.
#[derive(Debug, PartialEq)]
pub(super) struct Truncated;

#[derive(Debug)]
pub(super) struct Decoder<'a> {
    bytes: &'a [u8],
    pos: usize,
    range: u32,
    code: u32,
}

impl<'a> Decoder<'a> {
    pub(super) fn new(bytes: &'a [u8]) -> Result<Self, Truncated> {
        let mut d = Self {
            bytes,
            pos: 0,
            range: u32::MAX,
            code: 0,
        };
        for _ in 0..5 {
            d.code = (d.code << 8) | u32::from(d.next()?);
        }
        Ok(d)
    }

    #[inline]
    fn next(&mut self) -> Result<u8, Truncated> {
        let b = *self.bytes.get(self.pos).ok_or(Truncated)?;
        self.pos += 1;
        Ok(b)
    }

    #[inline]
    fn normalize(&mut self) -> Result<(), Truncated> {
        while self.range < TOP {
            self.range <<= 8;
            self.code = (self.code << 8) | u32::from(self.next()?);
        }
        Ok(())
    }

    #[inline]
    fn bit(&mut self, prob: &mut Prob) -> Result<bool, Truncated> {
        let bound = prob.bound(self.range);
        let bit = if self.code < bound {
            self.range = bound;
            false
        } else {
            self.code -= bound;
            self.range -= bound;
            true
        };
        prob.update(bit);
        self.normalize()?;
        Ok(bit)
    }

    #[inline]
    fn direct(&mut self, bits: u32) -> Result<u64, Truncated> {
        let mut v = 0u64;
        for _ in 0..bits {
            self.range >>= 1;
            let bit = self.code >= self.range;
            if bit {
                self.code -= self.range;
            }
            v = (v << 1) | u64::from(bit);
            self.normalize()?;
        }
        Ok(v)
    }
}

/// Contexts: the size class (bit length) of the previous value, in buckets.
const CONTEXTS: usize = 8;
/// Mantissa bits under the leading one that are modelled; the rest go raw.
const MANTISSA_MODELLED: u32 = 3;

fn bucket(class: u32) -> usize {
    match class {
        0..=2 => class as usize,
        3..=4 => 3,
        5..=7 => 4,
        8..=11 => 5,
        12..=17 => 6,
        _ => 7,
    }
}

/// Adaptive model of a stream of `u64`: per value a zero flag, then its bit length − 1 (a
/// 6-bit binary tree) and the top [`MANTISSA_MODELLED`] bits under its leading one, all in the
/// context of the previous value's bit length; the remaining low bits raw.
#[derive(Debug)]
pub(super) struct IntModel {
    zero: [Prob; CONTEXTS],
    length: [[Prob; 64]; CONTEXTS],
    mantissa: [[Prob; 1 << MANTISSA_MODELLED]; 65],
    prev_class: u32,
}

impl IntModel {
    pub(super) fn new() -> Self {
        Self {
            zero: [FRESH; CONTEXTS],
            length: [[FRESH; 64]; CONTEXTS],
            mantissa: [[FRESH; 1 << MANTISSA_MODELLED]; 65],
            prev_class: 0,
        }
    }

    pub(super) fn encode(&mut self, e: &mut Encoder, u: u64) {
        let ctx = bucket(self.prev_class);
        let class = 64 - u.leading_zeros();
        e.bit(&mut self.zero[ctx], class != 0);
        if class != 0 {
            let length = class - 1;
            let tree = &mut self.length[ctx];
            let mut node = 1usize;
            for i in (0..6).rev() {
                let b = (length >> i) & 1 == 1;
                e.bit(&mut tree[node], b);
                node = (node << 1) | usize::from(b);
            }
            let below = class - 1;
            let modelled = below.min(MANTISSA_MODELLED);
            let probs = &mut self.mantissa[class as usize];
            let mut node = 1usize;
            for i in 0..modelled {
                let b = (u >> (below - 1 - i)) & 1 == 1;
                e.bit(&mut probs[node], b);
                node = (node << 1) | usize::from(b);
            }
            let raw = below - modelled;
            if raw > 0 {
                e.direct(u & ((1u64 << raw) - 1), raw);
            }
        }
        self.prev_class = class;
    }

    pub(super) fn decode(&mut self, d: &mut Decoder) -> Result<u64, Truncated> {
        let ctx = bucket(self.prev_class);
        let mut u = 0u64;
        let mut class = 0;
        if d.bit(&mut self.zero[ctx])? {
            let tree = &mut self.length[ctx];
            let mut node = 1usize;
            for _ in 0..6 {
                let b = d.bit(&mut tree[node])?;
                node = (node << 1) | usize::from(b);
            }
            class = (node - 64) as u32 + 1;
            let below = class - 1;
            let modelled = below.min(MANTISSA_MODELLED);
            let probs = &mut self.mantissa[class as usize];
            let mut node = 1usize;
            for _ in 0..modelled {
                let b = d.bit(&mut probs[node])?;
                node = (node << 1) | usize::from(b);
            }
            // `node` is the leading one and the modelled bits.
            let raw = below - modelled;
            u = (node as u64) << raw;
            if raw > 0 {
                u |= d.direct(raw)?;
            }
        }
        self.prev_class = class;
        Ok(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_integers_round_trip_and_a_cut_stream_is_truncated() {
        let mut values: Vec<u64> = vec![0, 1, 2, 3, u64::MAX, u64::MAX - 1, 1 << 63, 12345];
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..2000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            values.push(if i % 3 == 0 { x } else { x >> (x % 64) });
        }
        let mut e = Encoder::new(vec![0xAB]);
        let mut m = IntModel::new();
        for &v in &values {
            m.encode(&mut e, v);
        }
        let bytes = e.finish();
        assert_eq!(bytes[0], 0xAB, "appends");
        let mut d = Decoder::new(&bytes[1..]).unwrap();
        let mut m = IntModel::new();
        for &v in &values {
            assert_eq!(m.decode(&mut d).unwrap(), v);
        }
        let cut = &bytes[1..bytes.len() - 8];
        let mut d = Decoder::new(cut).unwrap();
        let mut m = IntModel::new();
        let r: Result<Vec<u64>, Truncated> = values.iter().map(|_| m.decode(&mut d)).collect();
        assert_eq!(r, Err(Truncated));
    }

    #[test]
    fn a_constant_stream_costs_next_to_nothing() {
        let mut e = Encoder::new(Vec::new());
        let mut m = IntModel::new();
        for _ in 0..10_000 {
            m.encode(&mut e, 0);
        }
        assert!(e.finish().len() < 20);
    }
}
