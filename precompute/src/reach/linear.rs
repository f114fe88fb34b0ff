//! One step of the reachable set of `x' = A x + u_c + w(t)`, `w(t) ∈ W` (a zonotope centred at
//! the origin, the input already mapped to the state space), over `[0, r]`: the set at `r` and
//! an enclosure of every state in between.
//!
//! With `T = Σ_{i<=η} (A r)^i / i!` and the Lagrange remainder of `e^{A t}` for `t <= r` bounded
//! entrywise by `φ = (‖A‖∞ r)^{η+1} / (η+1)! / (1 - ‖A‖∞ r / (η+2))`, `E = [-φ, φ]`:
//!
//! - time point: `R(r) ⊆ (T + E) R0 ⊕ (Γ + E r) u_c ⊕ P`, `Γ = Σ_{i<=η} A^i r^{i+1} / (i+1)!`,
//!   `P = ⊕_{i<=η} (A^i r^{i+1} / (i+1)!) W ⊕ (E r) W` (each `∫ (r-s)^i w(s) ds` lies in
//!   `r^{i+1} / (i+1) W` since W is convex and holds 0);
//! - time interval: `x(t) ∈ x0 + t/r (T x0 + Γ u_c - x0) + F x0 + F_u u_c + P` for `t ∈ [0, r]`,
//!   so `R([0, r]) ⊆ hull(R0, T R0 ⊕ Γ u_c) ⊕ F R0 ⊕ F_u u_c ⊕ P`, where
//!   `F = Σ_{2<=i<=η} [(i^{-i/(i-1)} - i^{-1/(i-1)}) r^i, 0] A^i / i! + E` bounds `e^{At} - I - t/r
//!   (T - I)` and `F_u = Σ_{2<=i<=η+1} [...] A^{i-1} / i! + E r` bounds `Γ(t) - t/r Γ(r)` (the
//!   bracket is the range of `t^i - t r^{i-1}` over `[0, r]`).
//!
//! This is the method of Althoff's thesis (2010, Sec. 3.2) written out so that each term has
//! its bound; all matrix products are in interval arithmetic, so the sets enclose the exact
//! ones in spite of rounding.

use super::interval::Interval;
use super::zonotope::{Frame, IntervalMatrix, SetError, Zonotope};
use nalgebra::{DMatrix, DVector};

/// Why a linear step cannot be set up.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// The step is not finite and positive.
    #[error("the time step must be finite and positive, got {0}")]
    Step(f64),
    /// The remainder bound needs `‖A‖∞ r < η + 2`.
    #[error("‖A‖∞ r = {norm_r} needs to be below η + 2 = {limit}: use a smaller step or more terms")]
    TooLarge {
        /// `‖A‖∞ r`.
        norm_r: f64,
        /// `η + 2`.
        limit: f64,
    },
    /// `A` is not square, or a set has the wrong dimension, or an entry is not finite.
    #[error(transparent)]
    Set(#[from] SetError),
}

/// The precomputed matrices of one step of length `r` for a fixed `A`.
#[derive(Clone, Debug)]
pub struct LinearStep {
    /// `T`, the truncated exponential (interval: the products are rounded).
    t: IntervalMatrix,
    /// `T + E`.
    phi: IntervalMatrix,
    /// `Γ + E r`.
    gamma_full: IntervalMatrix,
    /// `Γ`.
    gamma: IntervalMatrix,
    /// The varying input's deviation terms `c_i A^i r^{i+1}`, `i = 1..=η`, and `2 E r` last.
    deviation_terms: Vec<IntervalMatrix>,
    /// `F`.
    f: IntervalMatrix,
    /// `F_u`.
    f_u: IntervalMatrix,
}

/// The sets of one step.
#[derive(Clone, Debug)]
pub struct StepSets {
    /// Every state at the step's end.
    pub time_point: Zonotope,
    /// Every state during the step.
    pub time_interval: Zonotope,
}

/// `i!` as an interval (exact for the small `i` used here: below 2^53).
fn factorial(i: usize) -> f64 {
    (1..=i).map(|k| k as f64).product()
}

/// `[(i^{-i/(i-1)} - i^{-1/(i-1)}) r^i, 0]`, outward.
fn bracket(i: usize, r: f64) -> Interval {
    let fi = i as f64;
    let e = 1.0 / (fi - 1.0);
    let low = (fi.powf(-fi * e) - fi.powf(-e)) * r.powi(i as i32);
    // Library powers are not correctly rounded: widen by a relative 1e-14.
    Interval { lo: low * (1.0 + 1e-14) - f64::MIN_POSITIVE, hi: 0.0 }
}

/// `‖A‖∞ r`, rounded up.
fn norm_step(a: &DMatrix<f64>, r: f64) -> f64 {
    let norm = (0..a.nrows()).map(|i| a.row(i).iter().map(|x| x.abs()).sum::<f64>()).fold(0.0, f64::max);
    ((norm * (1.0 + 1e-15 * a.ncols() as f64)).next_up() * r).next_up()
}

/// `φ = (‖A‖ r)^{η+1} / (η+1)! / (1 - ‖A‖ r / (η+2))`, the bound of the series' tail beyond
/// `η` terms, rounded up; an error when `‖A‖ r >= η + 2`.
fn series_remainder(norm_r: f64, eta: usize) -> Result<f64, LinearError> {
    let limit = eta as f64 + 2.0;
    if norm_r >= limit {
        return Err(LinearError::TooLarge { norm_r, limit });
    }
    let num = norm_r.powi(eta as i32 + 1) / factorial(eta + 1);
    Ok((num / (1.0 - norm_r / limit) * (1.0 + 1e-12)).next_up())
}

/// `c_i = ∫₀¹ |x^i / i! - 1 / (i+1)!| dx = 2 x₀ i / ((i+1) (i+1)!)`, `x₀ = (i+1)^{-1/i}` (where
/// the integrand changes sign), widened by a relative 1e-14 for the library's `powf`.
fn deviation(i: usize) -> f64 {
    let fi = i as f64;
    let x0 = (fi + 1.0).powf(-1.0 / fi);
    2.0 * x0 * fi / ((fi + 1.0) * factorial(i + 1)) * (1.0 + 1e-14)
}

impl LinearStep {
    /// The step of length `r` for `A` with `terms` (η) Taylor terms.
    pub fn new(a: &DMatrix<f64>, r: f64, terms: usize) -> Result<Self, LinearError> {
        if !(r.is_finite() && r > 0.0) {
            return Err(LinearError::Step(r));
        }
        let n = a.nrows();
        if a.ncols() != n {
            return Err(SetError::Dimension(format!("A is {} x {}", n, a.ncols())).into());
        }
        if !a.iter().all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("A").into());
        }
        let eta = terms.max(1);
        let norm_r = norm_step(a, r);
        let phi_bound = series_remainder(norm_r, eta)?;
        let e = IntervalMatrix::symmetric(n, n, phi_bound);
        let e_r = IntervalMatrix::symmetric(n, n, (phi_bound * r).next_up().next_up());
        // Powers A^i, i = 0..=η, in interval arithmetic.
        let am = IntervalMatrix::point(a.clone());
        let mut powers = vec![IntervalMatrix::point(DMatrix::identity(n, n))];
        for i in 1..=eta {
            powers.push(powers[i - 1].mul(&am));
        }
        let coef = |x: f64| Interval::point(x);
        let mut t = IntervalMatrix::point(DMatrix::zeros(n, n));
        let mut gamma = IntervalMatrix::point(DMatrix::zeros(n, n));
        let mut deviation_terms = Vec::with_capacity(eta + 1);
        for (i, p) in powers.iter().enumerate() {
            // r^i / i! and r^{i+1} / (i+1)! as intervals (the powers and quotients rounded).
            let ti = Interval::point(r.powi(i as i32)) * coef(1.0).div(&coef(factorial(i)));
            let gi = Interval::point(r.powi(i as i32 + 1)) * coef(1.0).div(&coef(factorial(i + 1)));
            let ti = widen(ti);
            let gi = widen(gi);
            t = t.add(&p.scale(ti));
            gamma = gamma.add(&p.scale(gi));
            if i >= 1 {
                deviation_terms
                    .push(p.scale(widen(Interval::point(r.powi(i as i32 + 1)) * Interval::point(deviation(i)))));
            }
        }
        deviation_terms.push(e_r.scale(Interval::point(2.0)));
        let mut f = e.clone();
        for (i, p) in powers.iter().enumerate().skip(2) {
            f = f.add(&p.scale(widen(bracket(i, r) * coef(1.0).div(&coef(factorial(i))))));
        }
        let mut f_u = e_r.clone();
        for i in 2..=eta + 1 {
            f_u = f_u.add(&powers[i - 1].scale(widen(bracket(i, r) * coef(1.0).div(&coef(factorial(i))))));
        }
        Ok(Self { phi: t.add(&e), gamma_full: gamma.add(&e_r), t, gamma, deviation_terms, f, f_u })
    }

    /// The step with the fewest Taylor terms (from `min_terms` up to 60) whose remainder bound
    /// `φ` is at most `max_remainder`: stiff matrices (`‖A‖∞ r` of several units) need 20 or
    /// more.
    pub fn with_remainder(a: &DMatrix<f64>, r: f64, min_terms: usize, max_remainder: f64) -> Result<Self, LinearError> {
        if !(r.is_finite() && r > 0.0) {
            return Err(LinearError::Step(r));
        }
        if !a.iter().all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("A").into());
        }
        let norm_r = norm_step(a, r);
        let terms = (min_terms.max(1)..=60)
            .find(|&t| series_remainder(norm_r, t).is_ok_and(|phi| phi <= max_remainder))
            .unwrap_or(60);
        Self::new(a, r, terms)
    }

    /// The response to the varying input `w` over one step from rest, `P` (`w` centred at the
    /// origin): `∫₀^r e^{A(r-s)} u(s) ds = Γ ū + ∫₀^r (e^{A(r-s)} - Γ/r) u(s) ds` with
    /// `ū = ∫u / r ∈ w`, and `e^{A(r-s)} - Γ/r = Σ_{i≥1} A^i ((r-s)^i / i! - r^i / (i+1)!)` plus
    /// the series' tails (within `2E`), so that the `i`-th deviation lies in `c_i r^{i+1} A^i w`
    /// ([`deviation`]). The mean term and the first deviation keep their generators; the
    /// higher ones are boxed, in the frame `frame` (columns its axes) where one is given.
    pub fn input_response(&self, w: &Zonotope, frame: Option<&Frame>) -> Result<Zonotope, LinearError> {
        if w.center().iter().any(|x| *x != 0.0) {
            return Err(SetError::Dimension("the varying input's set must be centred at the origin".into()).into());
        }
        let mut rest = Zonotope::point(DVector::zeros(w.dim()));
        for term in self.deviation_terms.iter().skip(1) {
            rest = rest.minkowski_sum(&w.interval_map(term)?)?;
        }
        let rest = match frame {
            Some(f) => rest.reduce_girard_in(1, f)?,
            None => rest.reduce_girard(1),
        };
        let mut p = w.interval_map(&self.gamma_full)?;
        if let Some(first) = self.deviation_terms.first() {
            p = p.minkowski_sum(&w.interval_map(first)?)?;
        }
        Ok(p.minkowski_sum(&rest)?.compact())
    }

    /// `e^{A r} Z ⊕ Γ(r) u_c` enclosed: the step's end without the varying input.
    pub fn propagate(&self, z: &Zonotope, u_c: &DVector<f64>) -> Result<Zonotope, LinearError> {
        let uc = Zonotope::point(u_c.clone());
        Ok(z.interval_map(&self.phi)?.minkowski_sum(&uc.interval_map(&self.gamma_full)?)?.compact())
    }

    /// Every state during the step from `r0` with constant input `u_c`, the varying input's
    /// response `p` ([`Self::input_response`]) added.
    pub fn during(&self, r0: &Zonotope, u_c: &DVector<f64>, p: &Zonotope) -> Result<Zonotope, LinearError> {
        let uc = Zonotope::point(u_c.clone());
        let end = r0.interval_map(&self.t)?.minkowski_sum(&uc.interval_map(&self.gamma)?)?;
        Ok(r0
            .hull_enclosure(&end)?
            .minkowski_sum(&r0.interval_map(&self.f)?)?
            .minkowski_sum(&uc.interval_map(&self.f_u)?)?
            .minkowski_sum(p)?
            .compact())
    }

    /// The sets after one step from `r0` with constant input `u_c` and varying input in `w`
    /// (a zonotope whose centre is the origin; pass a point at the origin for none).
    pub fn advance(
        &self,
        r0: &Zonotope,
        u_c: &DVector<f64>,
        w: &Zonotope,
        frame: Option<&Frame>,
    ) -> Result<StepSets, LinearError> {
        let p = self.input_response(w, frame)?;
        self.advance_with(r0, u_c, &p)
    }

    /// [`Self::advance`] with the varying input's response `p` ([`Self::input_response`])
    /// computed once for several steps under the same input set.
    pub fn advance_with(&self, r0: &Zonotope, u_c: &DVector<f64>, p: &Zonotope) -> Result<StepSets, LinearError> {
        let time_point = self.propagate(r0, u_c)?.minkowski_sum(p)?.compact();
        let time_interval = self.during(r0, u_c, p)?;
        Ok(StepSets { time_point, time_interval })
    }
}

/// A scalar interval widened by a relative 1e-15 (for library functions that are not
/// correctly rounded).
fn widen(x: Interval) -> Interval {
    let pad = 1e-15 * x.mag() + f64::MIN_POSITIVE;
    Interval { lo: x.lo - pad, hi: x.hi + pad }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn support(z: &Zonotope, d: &DVector<f64>) -> f64 {
        z.center().dot(d) + z.generators().column_iter().map(|g| g.dot(d).abs()).sum::<f64>()
    }

    /// `x' = -x + u`, `u ∈ [-1, 1]`, from `[1, 2]`: at time t the reachable set is exactly
    /// `[e^-t - (1 - e^-t), 2 e^-t + (1 - e^-t)]`, and over a step the union of those,
    /// `[lo(t_{k+1}), hi(t_k)]` (both bounds fall with t).
    #[test]
    fn a_scalar_decay_with_bounded_input_matches_its_exact_sets() {
        let r = 0.01;
        let step = LinearStep::new(&DMatrix::from_element(1, 1, -1.0), r, 4).unwrap();
        let w = Zonotope::new(DVector::zeros(1), DMatrix::from_element(1, 1, 1.0)).unwrap();
        let mut z = Zonotope::from_intervals(&[Interval { lo: 1.0, hi: 2.0 }]).unwrap();
        let exact_lo = |t: f64| (-t).exp() - (1.0 - (-t).exp());
        let exact_hi = |t: f64| 2.0 * (-t).exp() + (1.0 - (-t).exp());
        let (mut worst_point, mut worst_interval) = (0.0f64, 0.0f64);
        // The input's radius as the method bounds it: each step maps the last by e^-r and adds
        // the mean input's response |Γ| = 1 - e^-r (exact) and the deviation terms
        // Σ_{i=1}^{4} c_i r^{i+1} (about r² / 4, the price of an input that varies within the
        // step), so it tends to 1 + r / 4, not 1.
        let dev: f64 = (1..=4).map(|i| deviation(i) * r.powi(i as i32 + 1)).sum();
        let mut p = 0.0f64;
        for k in 0..300 {
            let (t0, t1) = (k as f64 * r, (k + 1) as f64 * r);
            let s = step.advance(&z, &DVector::zeros(1), &w, None).unwrap();
            let hp = s.time_point.interval_hull()[0];
            assert!(hp.lo <= exact_lo(t1) && exact_hi(t1) <= hp.hi, "t {t1}: {hp:?}");
            p = (-r).exp() * p + (-(-r).exp_m1()) + dev;
            let bound = Interval { lo: (-t1).exp() - p, hi: 2.0 * (-t1).exp() + p };
            worst_point = worst_point.max((hp.lo - bound.lo).abs().max((hp.hi - bound.hi).abs()));
            let hi_ = s.time_interval.interval_hull()[0];
            assert!(hi_.lo <= exact_lo(t1) && exact_hi(t0) <= hi_.hi, "[{t0}, {t1}]: {hi_:?}");
            worst_interval = worst_interval.max((exact_lo(t1) - hi_.lo).max(hi_.hi - exact_hi(t0)));
            z = s.time_point;
        }
        // The time-point sets are that recurrence up to the remainder and rounding (so about
        // r / 4 wider than exact: 0.0025 at t = 3). The interval sets hold the whole step's
        // input response at every instant of the step as well, so at its start they are up
        // to that plus `(1 - e^-r) |u|` wider than the exact union.
        assert!(worst_point < 1e-9, "{worst_point}");
        assert!(worst_interval < 2.0 * (-(-r).exp_m1()) + r / 4.0 + 1e-4, "{worst_interval}");
    }

    /// An input that must switch inside a step to reach the set's edge: `x1' = x2`,
    /// `x2' = -x1 + u`, `u ∈ [-1, 1]`, from the origin, steps of 0.5 s (a twelfth of a
    /// period). The exact support in direction `d` at `T` is `∫₀^T |dᵀ e^{As} b| ds` (a
    /// bang-bang input switching where `dᵀ e^{A(T-s)} b` changes sign), here by a 2·10⁵-point
    /// midpoint rule. The sets must reach it in every direction (the per-step mean input alone
    /// falls short by the within-step switches, by 0.10) and stay within 20 % of it (16 %
    /// at this coarse step).
    #[test]
    fn an_input_switching_within_a_step_is_enclosed() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        let r = 0.5;
        let step = LinearStep::new(&a, r, 8).unwrap();
        let w = Zonotope::new(DVector::zeros(2), DMatrix::from_column_slice(2, 1, &[0.0, 1.0])).unwrap();
        let mut z = Zonotope::point(DVector::zeros(2));
        let steps = 20;
        for _ in 0..steps {
            z = step.advance(&z, &DVector::zeros(2), &w, None).unwrap().time_point;
        }
        let t_end = steps as f64 * r;
        let (mut short, mut over) = (f64::INFINITY, 0.0f64);
        for k in 0..64 {
            let th = k as f64 * core::f64::consts::TAU / 64.0;
            let (c, sn) = (th.cos(), th.sin());
            // e^{As} b = (sin s, cos s).
            let n = 200_000;
            let h = t_end / n as f64;
            let exact: f64 = (0..n)
                .map(|i| (c * ((i as f64 + 0.5) * h).sin() + sn * ((i as f64 + 0.5) * h).cos()).abs())
                .sum::<f64>()
                * h;
            let got = z.support(&DVector::from_vec(vec![c, sn]));
            short = short.min(got - exact);
            over = over.max(got / exact);
        }
        println!("support minus exact at least {short:.2e}, at most {over:.4} of it");
        assert!(short > -1e-6, "{short}");
        assert!(over < 1.20, "{over}");
    }

    /// A rotation `x' = (x2, -x1)` turns a box rigidly: the time-point sets have the rotated
    /// box's support, and the interval sets hold the box at every instant between.
    #[test]
    fn a_rotating_box_is_enclosed_pointwise_and_between() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        let r = 0.05;
        let step = LinearStep::new(&a, r, 6).unwrap();
        let none = Zonotope::point(DVector::zeros(2));
        let x0 = Zonotope::from_intervals(&[Interval { lo: 1.0, hi: 2.0 }, Interval { lo: -0.5, hi: 0.5 }]).unwrap();
        let mut z = x0.clone();
        let mut rng = SplitMix64::new(1);
        let rot = |t: f64| DMatrix::from_row_slice(2, 2, &[t.cos(), t.sin(), -t.sin(), t.cos()]);
        let mut worst_point = 0.0f64;
        for k in 0..60 {
            let s = step.advance(&z, &DVector::zeros(2), &none, None).unwrap();
            let t1 = (k + 1) as f64 * r;
            let exact = x0.linear_map(&rot(t1)).unwrap();
            for _ in 0..50 {
                let th = rng.next_f64() * core::f64::consts::TAU;
                let d = DVector::from_vec(vec![th.cos(), th.sin()]);
                let (got, want) = (s.time_point.support(&d), support(&exact, &d));
                assert!(got >= want - 1e-12, "t {t1}");
                worst_point = worst_point.max(got - want);
                // An instant inside the step.
                let t = k as f64 * r + rng.next_f64() * r;
                let inside = x0.linear_map(&rot(t)).unwrap();
                assert!(s.time_interval.support(&d) >= support(&inside, &d) - 1e-12, "t {t}");
            }
            z = s.time_point.reduce_girard(20);
        }
        // Exact up to the remainder bound and rounding, accumulated over 60 steps.
        assert!(worst_point < 1e-9, "{worst_point}");
    }

    /// Random stable 3D systems with a constant and a bounded varying input: trajectories from
    /// sampled initial states under random piecewise-constant inputs (RK4, 100 substeps) stay
    /// in the interval sets at every substep.
    #[test]
    fn sampled_trajectories_stay_in_the_sets() {
        let mut rng = SplitMix64::new(9);
        for sys in 0..5 {
            let a = DMatrix::from_fn(3, 3, |i, j| if i == j { -1.0 } else { 0.0 } + 1.5 * (rng.next_f64() - 0.5));
            let u_c = DVector::from_fn(3, |_, _| rng.next_f64() - 0.5);
            let wg = DMatrix::from_fn(3, 2, |_, _| 0.3 * (rng.next_f64() - 0.5));
            let w = Zonotope::new(DVector::zeros(3), wg.clone()).unwrap();
            let r = 0.02;
            let step = LinearStep::new(&a, r, 5).unwrap();
            let x0 = Zonotope::new(DVector::from_vec(vec![1.0, 0.0, -1.0]), DMatrix::identity(3, 3) * 0.2).unwrap();
            let mut sets = Vec::new();
            let mut z = x0.clone();
            for _ in 0..50 {
                let s = step.advance(&z, &u_c, &w, None).unwrap();
                z = s.time_point.reduce_girard(10);
                sets.push(s.time_interval.reduce_girard(10));
            }
            for run in 0..40 {
                let beta = DVector::from_fn(3, |_, _| {
                    if run % 2 == 0 {
                        if rng.next_f64() < 0.5 { -1.0 } else { 1.0 }
                    } else {
                        2.0 * rng.next_f64() - 1.0
                    }
                });
                let mut x = x0.center() + x0.generators() * beta;
                let f = |x: &DVector<f64>, wv: &DVector<f64>| &a * x + &u_c + wv;
                for (k, set) in sets.iter().enumerate() {
                    // A new input every half step, at a vertex of W or inside.
                    let mut wv = DVector::zeros(3);
                    let h = r / 100.0;
                    for sub in 0..100 {
                        if sub % 50 == 0 {
                            let b = DVector::from_fn(2, |_, _| if rng.next_f64() < 0.5 { -1.0 } else { 1.0 });
                            wv = &wg * b;
                        }
                        let k1 = f(&x, &wv);
                        let k2 = f(&(&x + &k1 * (h / 2.0)), &wv);
                        let k3 = f(&(&x + &k2 * (h / 2.0)), &wv);
                        let k4 = f(&(&x + &k3 * h), &wv);
                        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                        let hull = set.interval_hull();
                        assert!(
                            hull.iter().zip(x.iter()).all(|(i, v)| i.lo - 1e-9 <= *v && *v <= i.hi + 1e-9),
                            "system {sys}, run {run}, step {k}"
                        );
                        for _ in 0..4 {
                            let d = DVector::from_fn(3, |_, _| rng.next_f64() - 0.5);
                            assert!(set.support(&d) >= x.dot(&d) - 1e-9, "system {sys}, run {run}, step {k}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_step_beyond_the_remainder_bound_is_refused() {
        let a = DMatrix::from_element(2, 2, 10.0);
        assert!(matches!(LinearStep::new(&a, 1.0, 4), Err(LinearError::TooLarge { .. })));
        assert!(matches!(LinearStep::new(&a, f64::NAN, 4), Err(LinearError::Step(_))));
        assert!(LinearStep::new(&DMatrix::zeros(2, 3), 0.1, 4).is_err());
    }
}
