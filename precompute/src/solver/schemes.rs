//! One-sided derivative approximations for Hamilton–Jacobi equations (Osher & Fedkiw, ch. 3):
//! first-order upwind, ENO2, ENO3 and WENO5. Each takes the seven values φ(i-3..=i+3) along an
//! axis and the inverse spacing, and returns the left (D⁻) and right (D⁺) derivative at i.
//! Generic over [`Num`]: the same code runs on one `f32` and on a block of eight nodes
//! (`Lanes`), with selects instead of branches.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Values φ(i-3), ..., φ(i+3) of one node.
pub type Window = [f32; 7];

/// Ghost cells each side a scheme needs (all schemes here read at most 3).
pub const HALO: usize = 3;

/// The arithmetic the schemes use: a field with `abs`, `max` and a magnitude select.
pub trait Num:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// A constant in every lane.
    fn splat(v: f32) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// The larger.
    fn max(self, other: Self) -> Self;
    /// Per lane: `x` where `|a| <= |b|`, else `y` (ENO's stencil choice).
    fn pick_abs_le(a: Self, b: Self, x: Self, y: Self) -> Self;
    /// `self * b + c` with one rounding (IEEE fused multiply-add). Correctly rounded on every
    /// target, so the SIMD builds and the portable one agree bit for bit; the portable x86-64
    /// build (CPUs without FMA, before 2013) gets it from libm in software, about 20x slower.
    fn fma(self, b: Self, c: Self) -> Self;
}

impl Num for f32 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    /// Not `f32::max`: its NaN rule costs two extra instructions per lane, and a NaN here
    /// reaches the result through the other terms anyway.
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        if self > other { self } else { other }
    }
    #[inline(always)]
    fn pick_abs_le(a: Self, b: Self, x: Self, y: Self) -> Self {
        if a.abs() <= b.abs() { x } else { y }
    }
    #[inline(always)]
    fn fma(self, b: Self, c: Self) -> Self {
        self.mul_add(b, c)
    }
}

/// First differences d[m] = (φ(m+1) - φ(m)) / dx for m = i-3 ..= i+2.
#[inline(always)]
fn diffs<T: Num>(w: &[T; 7], inv_dx: T) -> [T; 6] {
    [
        (w[1] - w[0]) * inv_dx,
        (w[2] - w[1]) * inv_dx,
        (w[3] - w[2]) * inv_dx,
        (w[4] - w[3]) * inv_dx,
        (w[5] - w[4]) * inv_dx,
        (w[6] - w[5]) * inv_dx,
    ]
}

/// First order: D⁻ = (φ_i - φ_{i-1})/dx, D⁺ = (φ_{i+1} - φ_i)/dx.
#[inline(always)]
pub fn upwind1<T: Num>(w: &[T; 7], inv_dx: T) -> (T, T) {
    ((w[3] - w[2]) * inv_dx, (w[4] - w[3]) * inv_dx)
}

/// Second-order ENO: the first difference plus the smaller-magnitude second-difference
/// correction (O&F eq. 3.23–3.27).
#[inline(always)]
pub fn eno2<T: Num>(w: &[T; 7], inv_dx: T) -> (T, T) {
    let d = diffs(w, inv_dx);
    let half = T::splat(0.5);
    // Second differences s[m] = d[m] - d[m-1].
    let (s2, s3, s4) = (d[2] - d[1], d[3] - d[2], d[4] - d[3]);
    // D⁻ at i: base φ_i - φ_{i-1}; correction from the stencil ending at i or centred at i.
    let left = d[2] + half * T::pick_abs_le(s2, s3, s2, s3);
    // D⁺ at i: base φ_{i+1} - φ_i; correction centred at i or starting at i.
    let right = d[3] - half * T::pick_abs_le(s3, s4, s3, s4);
    (left, right)
}

/// Third-order ENO by Newton divided differences (O&F section 3.3): the stencil grows toward
/// the smaller divided difference at each level. `k` is the first stencil node (i-1 for D⁻,
/// i for D⁺); `k*` the start after the second level.
#[inline(always)]
pub fn eno3<T: Num>(w: &[T; 7], inv_dx: T) -> (T, T) {
    // In units that fold the 1/(2dx), 1/(6dx^2) factors into the final coefficients:
    // d1[m] = D1 at m+1/2, d2[m] = 2dx D2 at node m+1, d3[m] = 6dx^2 D3 at m+3/2 (window
    // nodes 0..=6, i = 3).
    let d1 = diffs(w, inv_dx);
    let d2 = [d1[1] - d1[0], d1[2] - d1[1], d1[3] - d1[2], d1[4] - d1[3], d1[5] - d1[4]];
    let d3 = [d2[1] - d2[0], d2[2] - d2[1], d2[3] - d2[2], d2[4] - d2[3]];
    // One side: first difference d1[k], level-2 candidates d2[k-1] (k* = k-1) or d2[k]
    // (k* = k), level-3 candidates d3[k*-1] or d3[k*]; Q2' = c (2(i-k) - 1)/2,
    // Q3' = c* (3m^2 - 6m + 2)/6 with m = i - k*.
    let side = |k: usize| {
        let (a, b) = (d2[k - 1], d2[k]);
        let c2 = T::pick_abs_le(a, b, a, b);
        let q2 = c2 * T::splat((2.0 * (3.0 - k as f32) - 1.0) * 0.5);
        // Level 3 candidates after each level-2 choice.
        let lo3 = T::pick_abs_le(a, b, d3[k - 2], d3[k - 1]);
        let hi3 = T::pick_abs_le(a, b, d3[k - 1], d3[k]);
        let c3 = T::pick_abs_le(lo3, hi3, lo3, hi3);
        // m = i - k* is 4 - k where the lower level-2 stencil was taken, else 3 - k.
        let coef = |m: f32| (3.0 * m * m - 6.0 * m + 2.0) / 6.0;
        let kc = T::pick_abs_le(a, b, T::splat(coef(4.0 - k as f32)), T::splat(coef(3.0 - k as f32)));
        d1[k] + q2 + c3 * kc
    };
    (side(2), side(3))
}

/// The WENO5 weighting (O&F eq. 3.28–3.39) of candidates `phi` with smoothness indicators
/// `s`, `vmax = max(v_k^2)` of the five differences and the epsilon's absolute floor `floor`:
/// eps = 1e-6 max(v_k^2) + floor. Everything is in the units of [`weno5`]'s raw differences,
/// and `s` is 4 times O&F's indicators (the weights are invariant under a common scale of the
/// indicators and epsilon, so epsilon is scaled by 4 too). The indicators are divided by
/// z = max(v_k^2) + floor first, so the weights need one division instead of three and the
/// products below stay within f32 range for any data (on spacings above about 1e-16, where
/// the floor is still a nonzero f32): s/z <= 132 and eps/z lies in [4e-6, 4]. The ideal
/// weights 0.1, 0.6, 0.3 are scaled by 10 (the same invariance).
#[inline(always)]
fn weno_weights<T: Num>(s: [T; 3], phi: [T; 3], vmax: T, floor: T) -> T {
    let c = T::splat;
    let sq = |x: T| x * x;
    let z = vmax + floor;
    let inv_z = c(1.0) / z;
    let eps = c(4e-6).fma(vmax, floor * c(4.0)) * inv_z;
    let q1 = sq(s[0].fma(inv_z, eps));
    let q2 = sq(s[1].fma(inv_z, eps));
    let q3 = sq(s[2].fma(inv_z, eps));
    // w_k ∝ c_k / q_k  =  c_k q_j q_l / (q1 q2 q3).
    let a1 = q2 * q3;
    let a2 = (q1 * q3) * c(6.0);
    let a3 = (q1 * q2) * c(3.0);
    a1.fma(phi[0], a2.fma(phi[1], a3 * phi[2])) / (a1 + a2 + a3)
}

/// Fifth-order WENO. The left derivative combines the differences d0..d4, the right one
/// d5..d1 (mirrored); both are computed together so their shared terms are computed once:
/// two of the three curvature terms, two candidate stencils and the middle of `max(v_k^2)`.
/// The arithmetic runs on the raw differences φ(m+1) - φ(m) and scales the two results by
/// 1/dx at the end (two products instead of six); the epsilon's floor, 1e-12 in derivative
/// units, is 1e-12 dx^2 in these (a constant of the axis).
#[inline(always)]
pub fn weno5<T: Num>(w: &[T; 7], inv_dx: T) -> (T, T) {
    let (d0, d1, d2, d3, d4, d5) = (w[1] - w[0], w[2] - w[1], w[3] - w[2], w[4] - w[3], w[5] - w[4], w[6] - w[5]);
    let c = T::splat;
    let floor = c(1e-12) / (inv_dx * inv_dx);
    // 4 x 13/12 (a - 2b + c)^2 = (13/3) t^2 over consecutive differences, t in index order.
    let t = |a: T, b: T, e: T| b.fma(c(-2.0), a + e);
    let (t012, t123, t234, t345) = (t(d0, d1, d2), t(d1, d2, d3), t(d2, d3, d4), t(d3, d4, d5));
    let k = |t: T| t * c(13.0 / 3.0);
    let (k012, k123, k234, k345) = (k(t012), k(t123), k(t234), k(t345));
    // 4 x (13/12 t^2 + 1/4 x^2) = (13/3) t^2 + x^2.
    let ind = |x: T, kt: T, t: T| kt.fma(t, x * x);
    // Candidate stencil values; `mid_lo` is the left's second and the right's third, `mid_hi`
    // the left's third and the right's second.
    let mid_lo = d1.fma(c(-1.0 / 6.0), d2.fma(c(5.0 / 6.0), d3 * c(1.0 / 3.0)));
    let mid_hi = d2.fma(c(1.0 / 3.0), d3.fma(c(5.0 / 6.0), d4 * c(-1.0 / 6.0)));
    let left_phi1 = d0.fma(c(1.0 / 3.0), d1.fma(c(-7.0 / 6.0), d2 * c(11.0 / 6.0)));
    let right_phi1 = d5.fma(c(1.0 / 3.0), d4.fma(c(-7.0 / 6.0), d3 * c(11.0 / 6.0)));
    let left_s = [
        ind(d2.fma(c(3.0), d1.fma(c(-4.0), d0)), k012, t012),
        ind(d1 - d3, k123, t123),
        ind(d3.fma(c(-4.0), d2 * c(3.0)) + d4, k234, t234),
    ];
    let right_s = [
        ind(d3.fma(c(3.0), d4.fma(c(-4.0), d5)), k345, t345),
        ind(d4 - d2, k234, t234),
        ind(d2.fma(c(-4.0), d3 * c(3.0)) + d1, k123, t123),
    ];
    let sq = |x: T| x * x;
    let middle = sq(d1).max(sq(d2)).max(sq(d3).max(sq(d4)));
    let left = weno_weights(left_s, [left_phi1, mid_lo, mid_hi], middle.max(sq(d0)), floor);
    let right = weno_weights(right_s, [right_phi1, mid_hi, mid_lo], middle.max(sq(d5)), floor);
    (left * inv_dx, right * inv_dx)
}

/// A finite-difference scheme as a type, so row loops are monomorphized per scheme and fully inlined.
pub trait Stencil {
    /// Whether row sweeps should run in whole vector blocks (with an overlapping last block)
    /// rather than one loop with remainder epilogues: worth it where the arithmetic per node is
    /// heavy (measured for WENO5: 1.03x-1.05x; for upwind1 and ENO3 the plain loop was faster).
    const BLOCKED: bool;
    /// Left and right derivatives at the window's centre.
    fn derivatives<T: Num>(w: &[T; 7], inv_dx: T) -> (T, T);
}

macro_rules! scheme_type {
    ($(#[$doc:meta])* $name:ident, $f:ident, $blocked:expr) => {
        $(#[$doc])*
        pub struct $name;
        impl Stencil for $name {
            const BLOCKED: bool = $blocked;
            #[inline(always)]
            fn derivatives<T: Num>(w: &[T; 7], inv_dx: T) -> (T, T) {
                $f(w, inv_dx)
            }
        }
    };
}
scheme_type!(/// [`upwind1`].
    Upwind1, upwind1, false);
scheme_type!(/// [`eno2`].
    Eno2, eno2, false);
scheme_type!(/// [`eno3`].
    Eno3, eno3, false);
scheme_type!(/// [`weno5`].
    Weno5, weno5, true);

#[cfg(test)]
mod tests {
    use super::*;

    type SchemeFn = fn(&Window, f32) -> (f32, f32);

    /// Samples f at x = (i - 3 + offset) h.
    fn window(f: impl Fn(f64) -> f64, x0: f64, h: f64) -> Window {
        std::array::from_fn(|k| f(x0 + (k as f64 - 3.0) * h) as f32)
    }

    /// Every scheme reproduces polynomials up to its order exactly (up to f32 rounding).
    #[test]
    fn exact_on_polynomials_of_their_order() {
        let h = 0.1f64;
        let cases: [(&str, SchemeFn, usize); 4] = [
            ("upwind1", upwind1::<f32>, 1),
            ("eno2", eno2::<f32>, 2),
            ("eno3", eno3::<f32>, 3),
            ("weno5", weno5::<f32>, 3),
        ];
        for (name, scheme, order) in cases {
            for p in 0..=order {
                let f = |x: f64| (1.0 + x).powi(p as i32);
                let df = |x: f64| {
                    if p == 0 { 0.0 } else { p as f64 * (1.0 + x).powi(p as i32 - 1) }
                };
                let x0 = 0.37;
                let (l, r) = scheme(&window(f, x0, h), (1.0 / h) as f32);
                let want = df(x0) as f32;
                assert!((l - want).abs() < 2e-3, "{name} degree {p}: left {l} want {want}");
                assert!((r - want).abs() < 2e-3, "{name} degree {p}: right {r} want {want}");
            }
        }
    }

    /// Observed order on a smooth function: error ratio under halving h.
    #[test]
    fn observed_orders_match_the_schemes() {
        let f = |x: f64| (2.0 * x).sin() + 0.3 * x * x;
        let df = |x: f64| 2.0 * (2.0 * x).cos() + 0.6 * x;
        let x0 = 0.4;
        let cases: [(&str, SchemeFn, f64); 4] = [
            ("upwind1", upwind1::<f32>, 0.9),
            ("eno2", eno2::<f32>, 1.8),
            ("eno3", eno3::<f32>, 2.7),
            ("weno5", weno5::<f32>, 4.0),
        ];
        for (name, scheme, min_order) in cases {
            // f64 evaluation through f32 windows limits the finest h; stay coarse enough.
            let err = |h: f64| {
                let (l, r) = scheme(&window(f, x0, h), (1.0 / h) as f32);
                ((l as f64 - df(x0)).abs()).max((r as f64 - df(x0)).abs())
            };
            let (e1, e2) = (err(0.2), err(0.1));
            let order = (e1 / e2).log2();
            assert!(order >= min_order, "{name}: observed order {order:.2} (errors {e1:.2e}, {e2:.2e})");
        }
    }

    /// Flat data give zero derivatives, not NaN (the weights' epsilon floor).
    #[test]
    fn flat_data_give_zero() {
        for scheme in [upwind1::<f32> as SchemeFn, eno2::<f32>, eno3::<f32>, weno5::<f32>] {
            assert_eq!(scheme(&[2.5; 7], 1e3), (0.0, 0.0));
            assert_eq!(scheme(&[0.0; 7], 1e3), (0.0, 0.0));
        }
    }

    /// WENO5's weights stay finite across the scales its doc states (spacings from 1e-12 to
    /// 1e6, slopes from 1e-6 to 1e6): flat data give exactly 0, linear data their slope to
    /// f32 rounding (relative 1e-4), and a kink the smooth side's slope (relative 1e-3) where
    /// the slope is well above epsilon's floor (1e-12 in squared-derivative units: at slope
    /// 1e-6 the floor equals max(v_k^2) and the weights tend to the ideal ones, by design).
    #[test]
    fn weno5_is_finite_and_exact_on_linear_data_at_extreme_scales() {
        for h in [1e-12f64, 1e-6, 1e-2, 1.0, 1e6] {
            let inv = (1.0 / h) as f32;
            assert_eq!(weno5(&[7.0; 7], inv), (0.0, 0.0), "flat, h = {h}");
            for slope in [1e-6f64, 1.0, 1e6] {
                let lin = window(|x| slope * x, 0.0, h);
                let (l, r) = weno5(&lin, inv);
                for (side, v) in [("left", l), ("right", r)] {
                    let rel = ((v as f64 - slope) / slope).abs();
                    assert!(rel < 1e-4, "linear, h = {h}, slope {slope}: {side} {v} (relative error {rel:.1e})");
                }
                if slope < 1e-3 {
                    continue;
                }
                // |x| scaled: kink one cell left of the node, so D+ sees only the slope.
                let kink = window(|x| slope * (x + h).abs(), 0.0, h);
                let (_, r) = weno5(&kink, inv);
                let rel = ((r as f64 - slope) / slope).abs();
                assert!(r.is_finite() && rel < 1e-3, "kink, h = {h}, slope {slope}: right {r}");
            }
        }
    }

    /// Near a kink, WENO and ENO choose the smooth side: left derivative of |x| at x = h.
    #[test]
    fn non_oscillatory_near_a_kink() {
        let h = 0.1;
        let w = window(|x| x.abs(), h, h);
        for (name, scheme) in [("eno2", eno2::<f32> as SchemeFn), ("eno3", eno3::<f32>), ("weno5", weno5::<f32>)] {
            let (_, r) = scheme(&w, 10.0);
            assert!((r - 1.0).abs() < 1e-3, "{name}: right derivative {r} should be 1 (smooth side)");
        }
    }
}
