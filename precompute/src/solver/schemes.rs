//! One-sided derivative approximations for Hamilton–Jacobi equations (Osher & Fedkiw, ch. 3):
//! first-order upwind, ENO2, ENO3 and WENO5. Each takes the seven values φ(i-3..=i+3) along an
//! axis and the inverse spacing, and returns the left (D⁻) and right (D⁺) derivative at i.
//! Written branch-free (selects, not jumps) so row loops vectorize.

use crate::spec::SchemeSpec;

/// Values φ(i-3), ..., φ(i+3).
pub type Window = [f32; 7];

/// Ghost cells each side a scheme needs (all schemes here read at most 3).
pub const HALO: usize = 3;

#[inline(always)]
fn pick(cond: bool, a: f32, b: f32) -> f32 {
    if cond { a } else { b }
}

/// First differences d[m] = (φ(m+1) - φ(m)) / dx for m = i-3 ..= i+2.
#[inline(always)]
fn diffs(w: &Window, inv_dx: f32) -> [f32; 6] {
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
pub fn upwind1(w: &Window, inv_dx: f32) -> (f32, f32) {
    ((w[3] - w[2]) * inv_dx, (w[4] - w[3]) * inv_dx)
}

/// Second-order ENO: the first difference plus the smaller-magnitude second-difference
/// correction (O&F eq. 3.23–3.27).
#[inline(always)]
pub fn eno2(w: &Window, inv_dx: f32) -> (f32, f32) {
    let d = diffs(w, inv_dx);
    // Second differences (per dx^2, times dx/2 below): s[m] = d[m] - d[m-1].
    let s = |m: usize| d[m] - d[m - 1];
    // D⁻ at i: base d[2] (φ_i - φ_{i-1}); corrections from s at i-1 (d[2]-d[1]) or i (d[3]-d[2]).
    let (a, b) = (s(2), s(3));
    let left = d[2] + 0.5 * pick(a.abs() <= b.abs(), a, b);
    // D⁺ at i: base d[3] (φ_{i+1} - φ_i); corrections at i (d[3]-d[2]) or i+1 (d[4]-d[3]), minus.
    let (a, b) = (s(3), s(4));
    let right = d[3] - 0.5 * pick(a.abs() <= b.abs(), a, b);
    (left, right)
}

/// Third-order ENO by Newton divided differences (O&F section 3.3): the stencil grows toward
/// the smaller divided difference at each level. `k` is the first stencil node (i-1 for D⁻,
/// i for D⁺); `k*` the start after the second level.
#[inline(always)]
pub fn eno3(w: &Window, inv_dx: f32) -> (f32, f32) {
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
        let use_low = d2[k - 1].abs() <= d2[k].abs();
        let c2 = pick(use_low, d2[k - 1], d2[k]);
        let q2 = c2 * (2.0 * (3.0 - k as f32) - 1.0) * 0.5;
        let kstar_low = use_low;
        let lo3 = pick(kstar_low, d3[k - 2], d3[k - 1]);
        let hi3 = pick(kstar_low, d3[k - 1], d3[k]);
        let c3 = pick(lo3.abs() <= hi3.abs(), lo3, hi3);
        let m = 3.0 - (k as f32 - pick(kstar_low, 1.0, 0.0));
        let q3 = c3 * (3.0 * m * m - 6.0 * m + 2.0) / 6.0;
        d1[k] + q2 + q3
    };
    (side(2), side(3))
}

/// The WENO5 combination of five consecutive differences v1..v5 (O&F eq. 3.28–3.39), with
/// the scale-aware epsilon 1e-6 max(v_k^2) + 1e-12. The floor keeps 0.6 / eps^2 finite in
/// `f32` where the data are flat (a smaller floor gives inf / inf = NaN there).
#[inline(always)]
fn weno_combine(v1: f32, v2: f32, v3: f32, v4: f32, v5: f32) -> f32 {
    let phi1 = v1 / 3.0 - 7.0 / 6.0 * v2 + 11.0 / 6.0 * v3;
    let phi2 = -v2 / 6.0 + 5.0 / 6.0 * v3 + v4 / 3.0;
    let phi3 = v3 / 3.0 + 5.0 / 6.0 * v4 - v5 / 6.0;
    let s1 = 13.0 / 12.0 * (v1 - 2.0 * v2 + v3).powi(2) + 0.25 * (v1 - 4.0 * v2 + 3.0 * v3).powi(2);
    let s2 = 13.0 / 12.0 * (v2 - 2.0 * v3 + v4).powi(2) + 0.25 * (v2 - v4).powi(2);
    let s3 = 13.0 / 12.0 * (v3 - 2.0 * v4 + v5).powi(2) + 0.25 * (3.0 * v3 - 4.0 * v4 + v5).powi(2);
    let vmax = (v1 * v1).max(v2 * v2).max(v3 * v3).max(v4 * v4).max(v5 * v5);
    let eps = 1e-6 * vmax + 1e-12;
    let a1 = 0.1 / (s1 + eps).powi(2);
    let a2 = 0.6 / (s2 + eps).powi(2);
    let a3 = 0.3 / (s3 + eps).powi(2);
    (a1 * phi1 + a2 * phi2 + a3 * phi3) / (a1 + a2 + a3)
}

/// Fifth-order WENO.
#[inline(always)]
pub fn weno5(w: &Window, inv_dx: f32) -> (f32, f32) {
    let d = diffs(w, inv_dx);
    let left = weno_combine(d[0], d[1], d[2], d[3], d[4]);
    let right = weno_combine(d[5], d[4], d[3], d[2], d[1]);
    (left, right)
}

/// A scheme as a type, so row loops are monomorphized per scheme and fully inlined.
pub trait Scheme {
    /// Left and right derivatives at the window's centre.
    fn derivatives(w: &Window, inv_dx: f32) -> (f32, f32);
}

macro_rules! scheme_type {
    ($(#[$doc:meta])* $name:ident, $f:ident) => {
        $(#[$doc])*
        pub struct $name;
        impl Scheme for $name {
            #[inline(always)]
            fn derivatives(w: &Window, inv_dx: f32) -> (f32, f32) {
                $f(w, inv_dx)
            }
        }
    };
}
scheme_type!(/// [`upwind1`].
    Upwind1, upwind1);
scheme_type!(/// [`eno2`].
    Eno2, eno2);
scheme_type!(/// [`eno3`].
    Eno3, eno3);
scheme_type!(/// [`weno5`].
    Weno5, weno5);

/// Dispatches on the scheme once, outside the loops.
#[inline(always)]
pub fn derivative(scheme: SchemeSpec, w: &Window, inv_dx: f32) -> (f32, f32) {
    match scheme {
        SchemeSpec::Upwind1 => upwind1(w, inv_dx),
        SchemeSpec::Eno2 => eno2(w, inv_dx),
        SchemeSpec::Eno3 => eno3(w, inv_dx),
        SchemeSpec::Weno5 => weno5(w, inv_dx),
    }
}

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
        let cases: [(&str, SchemeFn, usize); 4] =
            [("upwind1", upwind1, 1), ("eno2", eno2, 2), ("eno3", eno3, 3), ("weno5", weno5, 3)];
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
        let cases: [(&str, SchemeFn, f64); 4] =
            [("upwind1", upwind1, 0.9), ("eno2", eno2, 1.8), ("eno3", eno3, 2.7), ("weno5", weno5, 4.0)];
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
        for scheme in [upwind1 as fn(&Window, f32) -> (f32, f32), eno2, eno3, weno5] {
            assert_eq!(scheme(&[2.5; 7], 1e3), (0.0, 0.0));
            assert_eq!(scheme(&[0.0; 7], 1e3), (0.0, 0.0));
        }
    }

    /// Near a kink, WENO and ENO choose the smooth side: left derivative of |x| at x = h.
    #[test]
    fn non_oscillatory_near_a_kink() {
        let h = 0.1;
        let w = window(|x| x.abs(), h, h);
        for (name, scheme) in [("eno2", eno2 as fn(&Window, f32) -> (f32, f32)), ("eno3", eno3), ("weno5", weno5)] {
            let (_, r) = scheme(&w, 10.0);
            assert!((r - 1.0).abs() < 1e-3, "{name}: right derivative {r} should be 1 (smooth side)");
        }
    }
}
