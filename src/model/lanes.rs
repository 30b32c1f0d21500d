//! Four `f64` lanes, so that a likelihood kernel evaluates four parameter points in one
//! pass over the data.
//!
//! A multi-start fit needs the likelihood at several points of the same data (the grid,
//! then several Newton runs side by side: [`crate::model::optimize::multi_start_lanes`]).
//! Written once over [`F4`] instead of `f64`, a kernel's recursions and per-step algebra
//! run on four points at once and the compiler turns each operation into SIMD
//! instructions: two 2-lane SSE2 operations on any x86-64, one 4-lane operation where
//! AVX2 is available (see [`avx2_dispatch`]). A single point costs about what it did in
//! scalar code, so the same kernel serves both.
//!
//! Every operation is the IEEE operation of each lane, in the same order: no fused
//! multiply-add, no reassociation. A kernel therefore gives bit-identical results with
//! and without AVX2, on any machine.

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Number of lanes.
pub(crate) const LANES: usize = 4;

/// Four `f64` values operated on element-wise.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
pub(crate) struct F4(pub [f64; LANES]);

impl F4 {
    /// All lanes `0.0`.
    pub const ZERO: F4 = F4([0.0; LANES]);
    /// All lanes `1.0`.
    pub const ONE: F4 = F4([1.0; LANES]);

    /// The same value in every lane.
    #[inline(always)]
    pub const fn splat(v: f64) -> F4 {
        F4([v; LANES])
    }

    /// Square root per lane.
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        F4(self.0.map(f64::sqrt))
    }

    /// Whether every lane is `> 0` (false for a NaN lane).
    #[inline(always)]
    pub fn all_positive(self) -> bool {
        self.0.iter().all(|v| *v > 0.0)
    }

    /// The smaller of the two per lane (`o` where either is NaN).
    #[inline(always)]
    pub fn min(self, o: F4) -> F4 {
        let (a, b) = (self.0, o.0);
        F4(std::array::from_fn(|i| if a[i] < b[i] { a[i] } else { b[i] }))
    }

    /// Lane `i` of each of `points` (`points[i][k]` for every `i`), the last point repeated
    /// into lanes without one.
    #[inline(always)]
    pub fn gather(points: &[&[f64]], k: usize) -> F4 {
        let last = points.len() - 1;
        F4(std::array::from_fn(|i| points[i.min(last)][k]))
    }
}

/// `sum ln v` per lane, as the logarithm of running products: the logarithm dominated
/// the cost of the likelihoods. All lanes take their logarithm together, as soon as the
/// product of one of them leaves [1e-150, 1e150] (variances and determinants within the
/// optimisers' bounds take many steps to get there). A product of a few hundred factors
/// carries a relative rounding error of about 1e-13, far below any tolerance here.
pub(crate) struct LaneLogSum {
    product: F4,
    sum: F4,
}

impl Default for LaneLogSum {
    fn default() -> Self {
        LaneLogSum { product: F4::ONE, sum: F4::ZERO }
    }
}

impl LaneLogSum {
    #[inline(always)]
    pub fn add(&mut self, v: F4) {
        self.product *= v;
        if !self.product.0.iter().all(|p| *p > 1e-150 && *p < 1e150) {
            self.sum += F4(self.product.0.map(f64::ln));
            self.product = F4::ONE;
        }
    }

    /// The sums so far, per lane.
    pub fn totals(&self) -> F4 {
        self.sum + F4(self.product.0.map(f64::ln))
    }
}

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt, $assign:ident, $amethod:ident) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, o: F4) -> F4 {
                let (a, b) = (self.0, o.0);
                F4(std::array::from_fn(|i| a[i] $op b[i]))
            }
        }
        impl $trait<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, o: f64) -> F4 {
                self $op F4::splat(o)
            }
        }
        impl $assign for F4 {
            #[inline(always)]
            fn $amethod(&mut self, o: F4) {
                *self = *self $op o;
            }
        }
    };
}

lanewise!(Add, add, +, AddAssign, add_assign);
lanewise!(Sub, sub, -, SubAssign, sub_assign);
lanewise!(Mul, mul, *, MulAssign, mul_assign);

impl Div for F4 {
    type Output = F4;
    #[inline(always)]
    fn div(self, o: F4) -> F4 {
        let (a, b) = (self.0, o.0);
        F4(std::array::from_fn(|i| a[i] / b[i]))
    }
}

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        F4(self.0.map(|v| -v))
    }
}

/// Defines `$name`, which runs the `#[inline(always)]` kernel `$kernel` compiled for AVX2
/// when the processor has it (checked once per call: `std` caches the answer), and as
/// compiled for the baseline otherwise. Both give the same bits (see the module docs).
macro_rules! avx2_dispatch {
    ($(#[$doc:meta])* fn $name:ident<$(const $g:ident),*> = $kernel:ident ( $($arg:ident : $ty:ty),* ) -> $ret:ty) => {
        $(#[$doc])*
        fn $name<$(const $g: usize),*>($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2<$(const $g: usize),*>($($arg: $ty),*) -> $ret {
                    $kernel::<$($g),*>($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the processor supports AVX2, checked just above
                    return unsafe { avx2::<$($g),*>($($arg),*) };
                }
            }
            $kernel::<$($g),*>($($arg),*)
        }
    };
}
pub(crate) use avx2_dispatch;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operations_are_per_lane() {
        let a = F4([1.0, 2.0, 3.0, 4.0]);
        let b = F4([4.0, 3.0, 2.0, 1.0]);
        assert_eq!(a + b, F4::splat(5.0));
        assert_eq!(a * b, F4([4.0, 6.0, 6.0, 4.0]));
        assert_eq!(a / b, F4([0.25, 2.0 / 3.0, 1.5, 4.0]));
        assert_eq!((a - b) * 2.0, F4([-6.0, -2.0, 2.0, 6.0]));
        assert_eq!(-a, F4([-1.0, -2.0, -3.0, -4.0]));
        assert!(a.all_positive() && !(a - 1.0).all_positive());
        assert!(!F4([1.0, f64::NAN, 1.0, 1.0]).all_positive());
        assert_eq!(a.min(b), F4([1.0, 2.0, 2.0, 1.0]));
        assert_eq!(F4([f64::NAN, 1.0, 1.0, 1.0]).min(F4::ZERO).0[0], 0.0);
        let (p, q) = ([1.0, 2.0], [3.0, 4.0]);
        assert_eq!(F4::gather(&[&p, &q], 1), F4([2.0, 4.0, 4.0, 4.0]));
        assert_eq!(F4::splat(16.0).sqrt(), F4::splat(4.0));
    }
}
