//! Fixed-size Gaussian elimination for the 5×5 bottom closure matrices.
//!
//! nalgebra computes the determinant of a matrix larger than 3×3 through `LU::new` and its
//! inverse through `lu::try_invert_to`, both generic over dynamic views (≈ 100 ns and 160 ns
//! for a 5×5 here). The functions below perform **the same floating-point operations in the
//! same order** (partial pivoting by the first largest `|a|`, `1 / diag` times the column,
//! `a_rk + (−a_ik) l_r` updates, unit-lower then upper triangular solves; `x − y` is `x + (−y)`
//! and `x / 1` is `x` exactly), on fixed-size
//! storage, so they return bit-for-bit the values nalgebra does (tested below against
//! nalgebra itself), once for both the determinant and the inverse.

use nalgebra::SMatrix;

/// The eliminated matrix (unit `L` below the diagonal, `U` on and above it) and what is needed
/// to finish either the determinant or the inverse.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Elimination<const N: usize> {
    lu: SMatrix<f64, N, N>,
    /// Row exchanged with row `i` at step `i` (`i` itself when none).
    pivots: [usize; N],
    /// Number of actual row exchanges.
    swaps: usize,
    /// A zero pivot was met (nalgebra's `LU::new` skips that step; `try_inverse` fails).
    zero_pivot: bool,
}

impl<const N: usize> Elimination<N> {
    /// `LU::new(m)` of nalgebra, operation for operation.
    #[inline]
    pub(crate) fn new(mut m: SMatrix<f64, N, N>) -> Self {
        let mut pivots = [0; N];
        let mut swaps = 0;
        let mut zero_pivot = false;
        for i in 0..N {
            // icamax over rows i.. of column i: the first index of the largest |a|.
            let mut piv = i;
            let mut max = m[(i, i)].abs();
            for r in i + 1..N {
                let v = m[(r, i)].abs();
                if v > max {
                    max = v;
                    piv = r;
                }
            }
            pivots[i] = i;
            let diag = m[(piv, i)];
            if diag == 0.0 {
                zero_pivot = true;
                continue;
            }
            if piv != i {
                pivots[i] = piv;
                swaps += 1;
                m.swap_rows(i, piv);
            }
            let inv_diag = 1.0 / diag;
            for r in i + 1..N {
                m[(r, i)] *= inv_diag;
            }
            for k in i + 1..N {
                let a = -m[(i, k)];
                for r in i + 1..N {
                    m[(r, k)] += a * m[(r, i)];
                }
            }
        }
        Self {
            lu: m,
            pivots,
            swaps,
            zero_pivot,
        }
    }

    /// `LU::determinant` (equal to nalgebra's `Matrix::determinant` for `N > 3`).
    #[inline]
    pub(crate) fn determinant(&self) -> f64 {
        let mut res = 1.0;
        for i in 0..N {
            res *= self.lu[(i, i)];
        }
        if self.swaps.is_multiple_of(2) {
            res
        } else {
            -res
        }
    }

    /// `Matrix::try_inverse` (nalgebra's `lu::try_invert_to` for `N > 4`); `None` where a
    /// pivot is zero.
    #[inline]
    pub(crate) fn inverse(&self) -> Option<SMatrix<f64, N, N>> {
        if self.zero_pivot {
            return None;
        }
        let mut out = SMatrix::<f64, N, N>::identity();
        for i in 0..N {
            if self.pivots[i] != i {
                out.swap_rows(i, self.pivots[i]);
            }
        }
        let lu = &self.lu;
        // The columns of `out` are solved independently (nalgebra solves them one after the
        // other); the loops below interleave them so the divisions of different columns
        // overlap — the operations on each column, and their order, are nalgebra's.
        // Unit lower triangular solve (`solve_lower_triangular_with_diag_mut`, diag 1).
        for i in 0..N - 1 {
            for k in 0..N {
                let coeff = -out[(i, k)];
                for r in i + 1..N {
                    out[(r, k)] += coeff * lu[(r, i)];
                }
            }
        }
        // Upper triangular solve (`solve_upper_triangular_vector_mut`).
        for i in (0..N).rev() {
            let diag = lu[(i, i)];
            if diag == 0.0 {
                return None;
            }
            for k in 0..N {
                let coeff = out[(i, k)] / diag;
                out[(i, k)] = coeff;
                for r in 0..i {
                    out[(r, k)] -= coeff * lu[(r, i)];
                }
            }
        }
        Some(out)
    }
}

/// `d · b` for a diagonal `d` given as a vector, equal to nalgebra's `b * from_diagonal(d)`
/// for finite `b` (every other product is `±0`); falls back to that product otherwise.
#[inline]
pub(crate) fn scale_columns<const N: usize>(
    b: &SMatrix<f64, N, N>,
    d: &nalgebra::SVector<f64, N>,
) -> SMatrix<f64, N, N> {
    if b.iter().all(|x| x.is_finite()) {
        let mut out = *b;
        for c in 0..N {
            for r in 0..N {
                out[(r, c)] *= d[c];
            }
        }
        out
    } else {
        b * SMatrix::<f64, N, N>::from_diagonal(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (xorshift), so the test needs no extra crates.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a == 0.0 && b == 0.0) || (a.is_nan() && b.is_nan())
    }

    fn check(m: SMatrix<f64, 5, 5>) {
        let e = Elimination::new(m);
        assert!(
            same(e.determinant(), m.determinant()),
            "{m} {} {}",
            e.determinant(),
            m.determinant()
        );
        match (e.inverse(), m.try_inverse()) {
            (Some(a), Some(b)) => {
                for (x, y) in a.iter().zip(b.iter()) {
                    assert!(same(*x, *y), "{m}: {a} vs {b}");
                }
            }
            (None, None) => {}
            (a, b) => panic!("{m}: {a:?} vs {b:?}"),
        }
    }

    #[test]
    fn elimination_is_bitwise_nalgebra() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for n in 0..20_000 {
            let mut m = SMatrix::<f64, 5, 5>::from_fn(|_, _| rng.next());
            // Some with zeros, repeated magnitudes (pivot ties), rank deficiency and scale.
            match n % 6 {
                1 => {
                    for k in 0..5 {
                        if rng.next() > 0.3 {
                            m[(k, (k + 2) % 5)] = 0.0;
                        }
                    }
                }
                2 => {
                    let r = m.row(0).into_owned();
                    m.set_row(3, &(r * 2.0));
                }
                3 => m = m.map(|x| (x * 4.0).round() / 4.0),
                4 => m *= 1e-6,
                5 => {
                    m.set_column(1, &nalgebra::SVector::<f64, 5>::zeros());
                }
                _ => {}
            }
            check(m);
        }
        check(SMatrix::<f64, 5, 5>::zeros());
        check(SMatrix::<f64, 5, 5>::identity());
        let mut nan = SMatrix::<f64, 5, 5>::identity();
        nan[(2, 3)] = f64::NAN;
        check(nan);
    }

    #[test]
    fn column_scaling_is_the_diagonal_product() {
        let mut rng = Rng(12345);
        for _ in 0..1000 {
            let b = SMatrix::<f64, 5, 5>::from_fn(|_, _| rng.next());
            let d = nalgebra::SVector::<f64, 5>::from_fn(|_, _| rng.next());
            assert_eq!(
                scale_columns(&b, &d),
                b * SMatrix::<f64, 5, 5>::from_diagonal(&d)
            );
        }
    }
}
