//! Reachable sets of the closed-loop vehicle by conservative linearization (Althoff, Stursberg
//! & Buss 2008; the paper's Sec. IV-A), one step of length `r` per reference sample:
//!
//! 1. Linearize `f(x, w, u)` at `z* = (x*, u*)`: `x*` the set's centre advanced half a step
//!    along the flow, `u*` the noise box's centre. `A = ∂f/∂x`, `B = ∂f/∂u` there.
//! 2. `x' ∈ A x + (f(z*) - A x* - B u*) + B u + L`, with `L` the Lagrange remainder:
//!    `L_i = ½ (z - z*)ᵀ ∇²f_i(ξ) (z - z*)` for some `ξ` between. The Hessians are bounded in
//!    interval arithmetic over the box of the step's states times the noise box; the quadratic
//!    form itself over zonotopes holding the step's states (its parts' sets at low order), in
//!    the Hessian's eigenvectors, so that a form such as `v cos h (Δβ + Δψ)²` is bounded by the
//!    range of `Δβ + Δψ` over the set rather than by the box's corners, and with its sign:
//!    `L` is an interval, not a symmetric bound.
//! 3. The step's states depend on `L` and `L` on them: assume a bound `L̄`, compute the linear
//!    step with `L̄`'s centre as a constant input and its radius as an input box, bound `L`
//!    over the result, and accept when `L ⊆ L̄`; otherwise enlarge `L̄` and repeat (the last
//!    step's `L`, slightly widened, is the first guess: usually confirmed at once). A bound
//!    that keeps growing (a set so large that the Hessians' bounds explode, a speed interval
//!    that reaches 0) is refused, never returned.
//! 4. Order reduction (Girard's choice of generators) boxes in the real eigenbasis of `A`:
//!    there the sides are the closed loop's modes, which it contracts one by one, where an
//!    axis-aligned box of this strongly coupled loop (the yaw acceleration gains 306 rad/s² per
//!    radian of heading error) is re-inflated at every step and the sets diverge within 3 s.

use super::interval::Interval;
use super::jet::Jet;
use super::linear::{LinearError, LinearStep};
use super::vehicle::{NOISE, REFERENCE, STATES, Vehicle};
use super::zonotope::{Frame, SetError, Zonotope, gamma};
use nalgebra::{DMatrix, DVector};

/// Variables of the linearization: the states, then the noise.
const Z: usize = STATES + NOISE;

/// Numerical settings of the set computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Fewest Taylor terms of the exponential.
    pub taylor_terms: usize,
    /// Largest remainder bound of the exponential's series (more terms are taken until it
    /// holds).
    pub max_remainder: f64,
    /// Zonotope order kept after each step (Girard).
    pub order: usize,
    /// Tries of the remainder's bound per step.
    pub max_tries: usize,
    /// Factor by which a failed bound is enlarged.
    pub growth: f64,
    /// Largest `‖A‖∞ h` of a sub-step `h`: each step is cut into enough equal parts (the
    /// closed loop's `‖A‖∞ r` is about 4 at 0.01 s, so 2 parts). Shorter parts enclose the
    /// varying input's within-part deviation more tightly but add generators per step, which
    /// the reduction then boxes.
    pub max_norm_step: f64,
    /// Box in the real eigenbasis of the linearization when reducing (the axes otherwise).
    pub eigen_frame: bool,
    /// Zonotope order of the sets over which the remainder's quadratic form is bounded.
    pub remainder_order: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            taylor_terms: 4,
            max_remainder: 1e-12,
            order: 20,
            max_tries: 12,
            growth: 1.2,
            max_norm_step: 2.0,
            eigen_frame: true,
            remainder_order: 3,
        }
    }
}

/// Why a step could not be bounded.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NonlinearError {
    /// The remainder's bound was not confirmed.
    #[error(
        "step {step} (t = {t:.3} s): the linearization error could not be bounded after {tries} tries \
         ({why}); the set is too large for a linearization: shrink the initial set or the noise"
    )]
    Diverged {
        /// Step index.
        step: usize,
        /// Start time of the step (s).
        t: f64,
        /// Tries made.
        tries: usize,
        /// What grew.
        why: String,
    },
    /// The linear step failed.
    #[error(transparent)]
    Linear(#[from] LinearError),
    /// A set operation failed.
    #[error(transparent)]
    Set(#[from] SetError),
}

/// One step's sets and the remainder bound that held.
#[derive(Clone, Debug)]
pub struct Step {
    /// Every state at the step's end.
    pub time_point: Zonotope,
    /// Every state during each of the step's `substeps` equal parts, in order.
    pub intervals: Vec<Zonotope>,
    /// The confirmed enclosure of `L_i`, per state.
    pub remainder: [Interval; STATES],
    /// The box of every state during the step (the Hessians are bounded over it, the
    /// linearization point and the noise box).
    pub hull: Vec<Interval>,
    /// Zonotopes holding every state during the step, over which `remainder` holds (with the
    /// noise box): the parts' sets at low order.
    pub remainder_sets: Vec<Zonotope>,
    /// The linearization point `z* = (x*, u*)`.
    pub point: [f64; STATES + NOISE],
    /// Tries it took.
    pub tries: usize,
}

/// The closed loop under a reference held over steps of `r` seconds.
pub struct ClosedLoop {
    vehicle: Vehicle,
    noise: [Interval; NOISE],
    r: f64,
    settings: Settings,
}

impl ClosedLoop {
    /// The vehicle, its sensor noise box and the step.
    pub fn new(vehicle: Vehicle, noise: [Interval; NOISE], r: f64, settings: Settings) -> Result<Self, String> {
        vehicle.check().map_err(|p| format!("vehicle parameter `{p}` must be finite and positive"))?;
        if !noise.iter().all(Interval::is_finite) {
            return Err("the noise bounds must be finite".into());
        }
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("the step must be positive, got {r}"));
        }
        Ok(Self { vehicle, noise, r, settings })
    }

    /// The step from the time-point set `r0` (at `t = step r`) under reference `w`, with
    /// `guess` as the first bound of the remainder (the last step's is a good one).
    pub fn step(
        &self,
        step: usize,
        r0: &Zonotope,
        w: &[f64; REFERENCE],
        guess: &[Interval; STATES],
    ) -> Result<Step, NonlinearError> {
        let t = step as f64 * self.r;
        let veh = &self.vehicle;
        let c0: [f64; STATES] = core::array::from_fn(|i| r0.center()[i]);
        let u_star: [f64; NOISE] = core::array::from_fn(|i| self.noise[i].mid());
        let f_c = veh.flow(&c0, w, &u_star);
        let x_star: [f64; STATES] = core::array::from_fn(|i| c0[i] + 0.5 * self.r * f_c[i]);
        // f(z*), A and B from a jet at z*.
        let xj: [Jet<f64, Z>; STATES] = core::array::from_fn(|i| Jet::var(x_star[i], i));
        let uj: [Jet<f64, Z>; NOISE] = core::array::from_fn(|i| Jet::var(u_star[i], STATES + i));
        let fj = veh.flow(&xj, w, &uj);
        let a = DMatrix::from_fn(STATES, STATES, |i, j| fj[i].g[j]);
        let b = DMatrix::from_fn(STATES, NOISE, |i, j| fj[i].g[STATES + j]);
        if !a.iter().chain(b.iter()).all(|x| x.is_finite()) {
            return Err(NonlinearError::Diverged {
                step,
                t,
                tries: 0,
                why: "the Jacobian at the linearization point is not finite".into(),
            });
        }
        let xs = DVector::from_row_slice(&x_star);
        let us = DVector::from_row_slice(&u_star);
        let fz = DVector::from_fn(STATES, |i, _| fj[i].v);
        let u_c = &fz - &a * &xs - &b * &us;
        // The noise about its centre, mapped by B.
        let noise_rad: Vec<Interval> = self.noise.iter().map(|n| Interval::symmetric(n.rad())).collect();
        let w0 = Zonotope::from_intervals(&noise_rad)?.linear_map(&b)?;
        let norm = (0..STATES).map(|i| a.row(i).abs().sum()).fold(0.0, f64::max);
        let parts = ((norm * self.r / self.settings.max_norm_step).ceil() as usize).clamp(1, 1000);
        let h = self.r / parts as f64;
        let lin = LinearStep::with_remainder(&a, h, self.settings.taylor_terms, self.settings.max_remainder)?;
        let frame = if self.settings.eigen_frame { real_eigenbasis(&a).and_then(|t| Frame::new(t).ok()) } else { None };
        let reduce = |z: &Zonotope, order: usize| -> Result<Zonotope, SetError> {
            match &frame {
                Some(f) => z.reduce_girard_in(order, f),
                None => Ok(z.reduce_girard(order)),
            }
        };
        // The last step's remainder, widened a little: usually confirmed at the first try.
        let mut bound: [Interval; STATES] = guess.map(|g| {
            let (m, r) = (g.mid(), g.rad() * self.settings.growth.sqrt());
            Interval { lo: (m - r).next_down(), hi: (m + r).next_up() }
        });
        let mut why = String::new();
        for tries in 1..=self.settings.max_tries {
            // L̄'s centre is a constant input; its radius a varying one.
            let l_mid = DVector::from_fn(STATES, |i, _| bound[i].mid());
            let u_l = &u_c + &l_mid;
            let l_box: Vec<Interval> = (0..STATES)
                .map(|i| {
                    let rad = bound[i].rad() + (u_l[i].abs() * f64::EPSILON).next_up();
                    Interval::symmetric(rad.next_up())
                })
                .collect();
            let inputs = w0.minkowski_sum(&Zonotope::from_intervals(&l_box)?)?;
            let response = lin.input_response(&inputs, frame.as_ref())?;
            let mut z = r0.clone();
            let mut intervals = Vec::with_capacity(parts);
            let mut coarse = Vec::with_capacity(parts);
            let mut hull: Option<Vec<Interval>> = None;
            for _ in 0..parts {
                let sets = lin.advance_with(&z, &u_l, &response)?;
                let hi = sets.time_interval.interval_hull();
                hull = Some(match hull {
                    None => hi,
                    Some(h) => h.iter().zip(&hi).map(|(a, b)| a.hull(b)).collect(),
                });
                coarse.push(reduce(&sets.time_interval, self.settings.remainder_order)?);
                intervals.push(sets.time_interval);
                z = sets.time_point;
            }
            let hull = hull.unwrap_or_else(|| r0.interval_hull());
            match self.remainder(&hull, &coarse, &x_star, &u_star, w) {
                Ok(l) if l.iter().zip(&bound).all(|(l, b)| b.encloses(l)) => {
                    let point = core::array::from_fn(|i| if i < STATES { x_star[i] } else { u_star[i - STATES] });
                    let time_point = reduce(&z, self.settings.order)?;
                    let intervals =
                        intervals.iter().map(|zi| reduce(zi, self.settings.order)).collect::<Result<Vec<_>, _>>()?;
                    return Ok(Step {
                        time_point,
                        intervals,
                        remainder: l,
                        hull,
                        remainder_sets: coarse,
                        point,
                        tries,
                    });
                }
                Ok(l) => {
                    for (b, l) in bound.iter_mut().zip(&l) {
                        let h = b.hull(l);
                        let (m, r) = (h.mid(), h.rad() * self.settings.growth);
                        *b = Interval { lo: (m - r).next_down(), hi: (m + r).next_up() };
                    }
                    why =
                        format!("L reached {:?}", l.map(|x| ((x.lo * 1e6).round() / 1e6, (x.hi * 1e6).round() / 1e6)));
                }
                Err(e) => {
                    why = e;
                    break;
                }
            }
        }
        Err(NonlinearError::Diverged { step, t, tries: self.settings.max_tries, why })
    }

    /// The Lagrange remainder `L_i = ½ Δzᵀ ∇²f_i(ξ) Δz`, `Δz = z - z*`, enclosed per state:
    /// the Hessians bounded in interval arithmetic over `hull` times the noise box
    /// (`H ∈ H_m ± H_r`), and the quadratic form over each of the zonotopes `sets` (every
    /// state of the step lies in one of them) times the noise box: with `Δz = d + G β`,
    /// `β ∈ [-1, 1]^m`, `Δzᵀ H_m Δz = dᵀH_m d + 2 dᵀH_m G β + βᵀ (GᵀH_m G) β`, each `β_j²`
    /// in `[0, 1]` and each cross term in `[-1, 1]`; `|Δzᵀ (H - H_m) Δz| <= |Δz|ᵀ H_r |Δz|`.
    /// Floating-point rounding of the form is bounded and added.
    fn remainder(
        &self,
        hull: &[Interval],
        sets: &[Zonotope],
        x_star: &[f64; STATES],
        u_star: &[f64; NOISE],
        w: &[f64; REFERENCE],
    ) -> Result<[Interval; STATES], String> {
        // The box holds the linearization point too, so that every segment from z* to a state
        // of the step (where the Hessian's argument ξ lies) is inside it.
        let hull: Vec<Interval> = hull.iter().zip(x_star).map(|(h, x)| h.hull(&Interval::point(*x))).collect();
        if hull[3].lo <= 0.0 {
            return Err(format!("the speed interval [{:.3}, {:.3}] m/s reaches 0", hull[3].lo, hull[3].hi));
        }
        let zb: [Interval; Z] = core::array::from_fn(|i| if i < STATES { hull[i] } else { self.noise[i - STATES] });
        let xj: [Jet<Interval, Z>; STATES] = core::array::from_fn(|i| Jet::var(zb[i], i));
        let uj: [Jet<Interval, Z>; NOISE] = core::array::from_fn(|i| Jet::var(zb[STATES + i], STATES + i));
        let fj = self.vehicle.flow(&xj, w, &uj);
        let mut out = [Interval::point(0.0); STATES];
        // Per set: Δz's centre and generators (states, then the noise box about u*).
        let forms: Vec<(DVector<f64>, DMatrix<f64>)> = sets
            .iter()
            .map(|s| {
                let m = s.generators().ncols();
                let mut d = DVector::zeros(Z);
                let mut g = DMatrix::zeros(Z, m + NOISE);
                for i in 0..STATES {
                    // Rounded once (relative u): the form's padding below covers it.
                    d[i] = s.center()[i] - x_star[i];
                    g.row_mut(i).columns_mut(0, m).copy_from(&s.generators().row(i));
                }
                for k in 0..NOISE {
                    d[STATES + k] = self.noise[k].mid() - u_star[k];
                    g[(STATES + k, m + k)] = self.noise[k].rad();
                }
                (d, g)
            })
            .collect();
        for (o, f) in out.iter_mut().zip(&fj) {
            if f.h.iter().flatten().all(Interval::is_zero) {
                continue;
            }
            if !f.h.iter().flatten().all(Interval::is_finite) {
                return Err("the Hessian's bound over the set is unbounded".into());
            }
            let hm = DMatrix::from_fn(Z, Z, |a, b| 0.5 * (f.h[a][b].mid() + f.h[b][a].mid()));
            // |H - H_m| entrywise, with the symmetrization's rounding.
            let hr = DMatrix::from_fn(Z, Z, |a, b| {
                let x = f.h[a][b];
                ((x.hi - hm[(a, b)]).max(hm[(a, b)] - x.lo) * (1.0 + 2.0 * f64::EPSILON)).next_up()
            });
            // H_m = U Λ Uᵀ + E: Δzᵀ H_m Δz = Σ λ_k (u_k·Δz)² + Δzᵀ E Δz, each (u_k·Δz) ranging
            // over an interval the zonotope gives exactly (up to rounding, bounded).
            let eig = nalgebra::SymmetricEigen::new(hm.clone());
            let (u, lam) = (&eig.eigenvectors, &eig.eigenvalues);
            let recon = u * DMatrix::from_diagonal(lam) * u.transpose();
            let ua = u.abs();
            let e =
                (&hm - &recon).abs() + (&ua * DMatrix::from_diagonal(&lam.abs()) * ua.transpose()) * gamma(2 * Z + 2);
            let slack = (&hr + e).map(|x: f64| x.next_up());
            let mut acc: Option<Interval> = None;
            for (d, g) in &forms {
                let ud = u.transpose() * d;
                let ug = u.transpose() * g;
                let wabs = d.abs() + g.abs().column_sum();
                let pads = (&ua.transpose() * &wabs) * gamma(g.ncols() + Z + 2);
                let mut form = Interval::point(0.0);
                for k in 0..Z {
                    let r = (ug.row(k).abs().sum() + pads[k]).next_up();
                    let p = Interval { lo: (ud[k] - r).next_down(), hi: (ud[k] + r).next_up() };
                    form = form + p.sqr() * lam[k];
                }
                let spread = (wabs.dot(&(&slack * &wabs)) * (1.0 + gamma(2 * Z + 2))).next_up();
                let form = Interval { lo: (form.lo - spread).next_down(), hi: (form.hi + spread).next_up() } * 0.5;
                acc = Some(match acc {
                    None => form,
                    Some(a) => a.hull(&form),
                });
            }
            let l = acc.unwrap_or(Interval::point(0.0));
            if !l.is_finite() {
                return Err("the Hessian's bound over the set is unbounded".into());
            }
            *o = l;
        }
        Ok(out)
    }
}

/// Above this `|cos|` of the angle between two real eigenvectors, [`real_eigenbasis`] takes
/// an orthogonal basis of their plane instead.
pub const PARALLEL_COS: f64 = 0.97;

/// A real basis of `a`'s eigenvectors: unit columns for real eigenvalues; for a complex pair
/// the real and imaginary parts of one eigenvector, orthogonal and of one common scale (the
/// longer of unit length). `None` when `a` is defective or the basis is ill-conditioned.
pub fn real_eigenbasis(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    real_eigenbasis_with(a, PARALLEL_COS)
}

/// [`real_eigenbasis`] with the threshold `parallel_cos` (above 1: every real pair kept).
pub fn real_eigenbasis_with(a: &DMatrix<f64>, parallel_cos: f64) -> Option<DMatrix<f64>> {
    use nalgebra::Complex;
    let n = a.nrows();
    let ev = a.complex_eigenvalues();
    let ac = a.map(|x| Complex::new(x, 0.0));
    let mut cols: Vec<DVector<f64>> = Vec::with_capacity(n);
    // Columns of real eigenvalues, for the nearly parallel pairs below.
    let mut real: Vec<usize> = Vec::with_capacity(n);
    for l in ev.iter() {
        if l.im < 0.0 {
            continue;
        }
        let m = &ac - DMatrix::<Complex<f64>>::identity(n, n) * *l;
        let svd = m.svd(false, true);
        let vt = svd.v_t?;
        let (k, _) = svd
            .singular_values
            .iter()
            .enumerate()
            .fold((0, f64::INFINITY), |b, (i, s)| if *s < b.1 { (i, *s) } else { b });
        let v = vt.row(k).map(|c| c.conj()).transpose();
        if l.im == 0.0 {
            let re = v.map(|c| c.re);
            real.push(cols.len());
            cols.push(re.normalize());
        } else {
            // In the basis (p, q) of v = p + i q the pair's block is [[a, b], [-b, a]], whose
            // ∞-log-norm a + |b| is negative when the mode decays faster than it turns. Scaling
            // p and q apart would skew the block (a + |b| s for a ratio s), so both keep one
            // scale; the phase of v is chosen to make p ⊥ q, the best-conditioned pair.
            let (p0, q0) = (v.map(|c| c.re), v.map(|c| c.im));
            let phi = 0.5 * (-2.0 * p0.dot(&q0)).atan2(p0.norm_squared() - q0.norm_squared());
            let (c, s) = (phi.cos(), phi.sin());
            let p = &p0 * c - &q0 * s;
            let q = &p0 * s + &q0 * c;
            let scale = p.norm().max(q.norm());
            cols.push(p / scale);
            cols.push(q / scale);
        }
    }
    if cols.len() != n {
        return None;
    }
    // Two real eigenvalues about to merge into a complex pair have nearly parallel
    // eigenvectors: a box in that skewed frame is as large as the frame is ill-conditioned,
    // and the frame jumps where the pair turns complex (whose parts are orthogonal, above).
    // Such a pair is replaced by the bisector and the difference of its unit vectors: an
    // orthogonal basis of the same plane, which is where the complex pair's parts start.
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (x, &i) in real.iter().enumerate() {
        for &j in &real[x + 1..] {
            let c = cols[i].dot(&cols[j]).abs();
            if c > parallel_cos {
                pairs.push((c, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut used = vec![false; n];
    for (_, i, j) in pairs {
        if used[i] || used[j] {
            continue;
        }
        used[i] = true;
        used[j] = true;
        let (a, mut b) = (cols[i].clone(), cols[j].clone());
        if a.dot(&b) < 0.0 {
            b = -b;
        }
        cols[i] = (&a + &b).normalize();
        cols[j] = (&a - &b).normalize();
    }
    let t = DMatrix::from_columns(&cols);
    // Two equal eigenvectors (a defective matrix) leave a zero difference: no basis.
    if !t.iter().all(|x| x.is_finite()) {
        return None;
    }
    let sv = t.singular_values();
    let cond = sv.max() / sv.min();
    if !(cond.is_finite() && cond < 1e6) {
        return None;
    }
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn paper_noise() -> [Interval; NOISE] {
        [0.088, 0.088, 9.2e-3, 0.0273, 0.088].map(Interval::symmetric)
    }

    fn paper_initial() -> Vec<Interval> {
        let lo = [-0.02, -0.05, -0.3, 14.8, -0.2, -0.5];
        let hi = [0.02, 0.05, 0.3, 15.2, 0.2, -0.1];
        lo.iter().zip(&hi).map(|(l, h)| Interval { lo: *l, hi: *h }).collect()
    }

    /// A lane change at 15 m/s: lateral position `1.75 (1 - cos(π t / 2))` over 2 s, with its
    /// heading and yaw rate.
    fn lane_change(t: f64) -> [f64; REFERENCE] {
        use core::f64::consts::PI;
        let v = 15.0;
        let (y, dy) = if t < 2.0 {
            (1.75 * (1.0 - (PI * t / 2.0).cos()), 1.75 * PI / 2.0 * (PI * t / 2.0).sin())
        } else {
            (3.5, 0.0)
        };
        let ddy = if t < 2.0 { 1.75 * PI * PI / 4.0 * (PI * t / 2.0).cos() } else { 0.0 };
        let psi = (dy / v).atan();
        let dpsi = ddy / v / (1.0 + (dy / v).powi(2));
        [v * t, y, psi, dpsi, v]
    }

    fn rk4(veh: &Vehicle, x: &mut [f64; STATES], w: &[f64; REFERENCE], u: &[f64; NOISE], h: f64) {
        let f = |x: &[f64; STATES]| veh.flow(x, w, u);
        let add = |x: &[f64; STATES], k: &[f64; STATES], s: f64| -> [f64; STATES] {
            core::array::from_fn(|i| x[i] + s * k[i])
        };
        let k1 = f(x);
        let k2 = f(&add(x, &k1, h / 2.0));
        let k3 = f(&add(x, &k2, h / 2.0));
        let k4 = f(&add(x, &k3, h));
        for i in 0..STATES {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }

    /// Every sampled run of the nonlinear closed loop (initial states at the box's vertices
    /// and inside, noise switching at random instants between its bounds) stays inside the
    /// step's time-interval set at every 1 ms substep.
    #[test]
    fn sampled_closed_loop_runs_stay_in_the_sets() {
        let veh = Vehicle::paper();
        let r = 0.01;
        let cl = ClosedLoop::new(veh, paper_noise(), r, Settings::default()).unwrap();
        let x0 = Zonotope::from_intervals(&paper_initial()).unwrap();
        let steps = 150;
        let mut sets = Vec::new();
        let mut z = x0.clone();
        let mut guess = [Interval::point(0.0); STATES];
        for k in 0..steps {
            let s = cl.step(k, &z, &lane_change(k as f64 * r), &guess).unwrap();
            guess = s.remainder;
            z = s.time_point.clone();
            sets.push(s.intervals);
        }
        let hulls: Vec<Vec<Vec<Interval>>> =
            sets.iter().map(|v| v.iter().map(Zonotope::interval_hull).collect()).collect();
        let init = paper_initial();
        let noise = paper_noise();
        let mut rng = SplitMix64::new(99);
        let mut closest = f64::INFINITY;
        let mut spread = vec![[(f64::INFINITY, f64::NEG_INFINITY); STATES]; steps];
        for run in 0..60 {
            let mut x: [f64; STATES] = core::array::from_fn(|i| {
                let b = &init[i];
                if run % 2 == 0 {
                    if rng.next_f64() < 0.5 { b.lo } else { b.hi }
                } else {
                    b.lo + (b.hi - b.lo) * rng.next_f64()
                }
            });
            let mut u: [f64; NOISE] = [0.0; NOISE];
            for k in 0..steps {
                let w = lane_change(k as f64 * r);
                for sub in 0..10 {
                    if rng.next_f64() < 0.3 {
                        u = core::array::from_fn(|i| if rng.next_f64() < 0.5 { noise[i].lo } else { noise[i].hi });
                    }
                    rk4(&veh, &mut x, &w, &u, r / 10.0);
                    for i in 0..STATES {
                        spread[k][i] = (spread[k][i].0.min(x[i]), spread[k][i].1.max(x[i]));
                    }
                    // The part holding the substep's end (the parts split the step evenly).
                    let parts = sets[k].len();
                    let part = ((sub + 1) * parts).div_ceil(10) - 1;
                    for (i, h) in hulls[k][part].iter().enumerate() {
                        assert!(h.contains(x[i]), "run {run}, step {k}, state {i}: {} outside {h:?}", x[i]);
                        closest = closest.min((x[i] - h.lo).min(h.hi - x[i]) / (h.hi - h.lo));
                    }
                    for _ in 0..3 {
                        let d = DVector::from_fn(STATES, |_, _| rng.next_f64() - 0.5);
                        let p: f64 = (0..STATES).map(|i| d[i] * x[i]).sum();
                        assert!(sets[k][part].support(&d) >= p, "run {run}, step {k}: outside in a direction");
                    }
                }
            }
        }
        for k in [0usize, 49, 99, 149] {
            println!(
                "step {k}: set widths {:?}, sampled runs' spread {:?}",
                hulls[k].last().unwrap().iter().map(|h| (h.width() * 1e3).round() / 1e3).collect::<Vec<_>>(),
                spread[k].iter().map(|(a, b)| ((b - a) * 1e3).round() / 1e3).collect::<Vec<_>>()
            );
        }
    }

    /// The linearization's actual error at sampled states of the sets the remainder was
    /// bounded over (their generators at random signs, half the samples at vertices), with
    /// sampled noise, lies within the confirmed remainder, and the bound is not vacuous.
    #[test]
    fn the_remainder_bound_holds_the_sampled_linearization_errors() {
        let veh = Vehicle::paper();
        let cl = ClosedLoop::new(veh, paper_noise(), 0.01, Settings::default()).unwrap();
        let mut z = Zonotope::from_intervals(&paper_initial()).unwrap();
        let mut guess = [Interval::point(0.0); STATES];
        let mut rng = SplitMix64::new(5);
        let mut tightest = [0.0f64; STATES];
        for k in 0..100 {
            let w = lane_change(k as f64 * 0.01);
            let s = cl.step(k, &z, &w, &guess).unwrap();
            let zs = s.point;
            let xj: [Jet<f64, Z>; STATES] = core::array::from_fn(|i| Jet::var(zs[i], i));
            let uj: [Jet<f64, Z>; NOISE] = core::array::from_fn(|i| Jet::var(zs[STATES + i], STATES + i));
            let fj = veh.flow(&xj, &w, &uj);
            let noise = paper_noise();
            for set in &s.remainder_sets {
                for n in 0..100 {
                    let beta = DVector::from_fn(set.generators().ncols(), |_, _| {
                        if n % 2 == 0 {
                            if rng.next_f64() < 0.5 { -1.0 } else { 1.0 }
                        } else {
                            2.0 * rng.next_f64() - 1.0
                        }
                    });
                    let xs = set.center() + set.generators() * beta;
                    let x: [f64; STATES] = core::array::from_fn(|i| xs[i]);
                    let u: [f64; NOISE] = core::array::from_fn(|i| {
                        let b = noise[i];
                        if rng.next_f64() < 0.5 { b.lo } else { b.hi }
                    });
                    let f = veh.flow(&x, &w, &u);
                    for i in 0..STATES {
                        let dz = |a: usize| if a < STATES { x[a] - zs[a] } else { u[a - STATES] - zs[a] };
                        let lin: f64 = fj[i].v + (0..Z).map(|a| fj[i].g[a] * dz(a)).sum::<f64>();
                        let err = f[i] - lin;
                        let l = s.remainder[i];
                        let slack = 1e-9 * l.mag() + 1e-12;
                        assert!(
                            l.lo - slack <= err && err <= l.hi + slack,
                            "step {k}, state {i}: {err} outside [{}, {}]",
                            l.lo,
                            l.hi
                        );
                        if l.mag() > 1e-9 {
                            tightest[i] = tightest[i].max(err.abs() / l.mag());
                        }
                    }
                }
            }
            guess = s.remainder;
            z = s.time_point;
        }
        // Sampled errors reach a fair part of the bound (it is not a huge constant) for the
        // slip rate, the yaw acceleration and both position rates.
        println!("largest sampled error over the bound, per state: {tightest:.3?}");
        for i in [0, 2, 4, 5] {
            assert!(tightest[i] > 0.3, "state {i}: {tightest:?}");
        }
    }

    /// Without the rule for nearly parallel real eigenvectors the basis turns random
    /// matrices block-diagonal: `T⁻¹ A T` has 1 x 1 blocks for real eigenvalues and 2 x 2
    /// ones for complex pairs. With it, every column couples to at most one partner column,
    /// orthogonal to it (a complex pair's phased parts, or a merged real pair's bisector and
    /// difference), so each pair's plane is invariant.
    /// The number of complex pairs among `a`'s eigenvalues.
    fn ev_pairs(a: &DMatrix<f64>) -> usize {
        a.complex_eigenvalues().iter().filter(|l| l.im > 0.0).count()
    }

    #[test]
    fn the_eigenbasis_block_diagonalizes() {
        let mut rng = SplitMix64::new(3);
        let mut found = 0;
        let mut merged = 0;
        for _ in 0..50 {
            let a = DMatrix::from_fn(6, 6, |_, _| rng.next_f64() - 0.5);
            if let Some(t) = real_eigenbasis(&a) {
                let d = t.clone().try_inverse().unwrap() * &a * &t;
                for j in 0..6 {
                    let tol = 1e-9 * (1.0 + a.norm());
                    let partners: Vec<usize> =
                        (0..6).filter(|&i| i != j && (d[(i, j)].abs() > tol || d[(j, i)].abs() > tol)).collect();
                    assert!(partners.len() <= 1, "column {j} couples to {partners:?}: {d:.3}");
                    if let [p] = partners[..] {
                        let c = t.column(j).dot(&t.column(p)) / (t.column(j).norm() * t.column(p).norm());
                        assert!(c.abs() < 1e-9, "columns {j} and {p} not orthogonal: cos {c}");
                    }
                }
                let pairs = ev_pairs(&a);
                let coupled = (0..6).filter(|&j| (0..6).any(|i| i != j && d[(i, j)].abs() > 1e-6)).count() / 2;
                merged += coupled.saturating_sub(pairs);
            }
            let Some(t) = real_eigenbasis_with(&a, f64::INFINITY) else { continue };
            found += 1;
            let d = t.clone().try_inverse().unwrap() * &a * &t;
            let ev = a.complex_eigenvalues();
            // Blocks in the order the basis was built: a real eigenvalue, or a pair.
            let mut block = [0usize; 6];
            let (mut col, mut b) = (0, 0);
            for l in ev.iter().filter(|l| l.im >= 0.0) {
                let w = if l.im == 0.0 { 1 } else { 2 };
                for k in 0..w {
                    block[col + k] = b;
                }
                col += w;
                b += 1;
            }
            for i in 0..6 {
                for j in 0..6 {
                    if block[i] != block[j] {
                        assert!(d[(i, j)].abs() < 1e-9 * (1.0 + a.norm()), "{d:.3}");
                    }
                }
            }
        }
        assert!(found > 40, "{found}");
        // Some random matrices have nearly parallel real eigenvectors: the rule was exercised.
        assert!(merged >= 1, "no real pair was merged");
        // A defective matrix (a Jordan block) has no basis.
        assert!(real_eigenbasis(&DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0])).is_none());
    }

    #[test]
    fn a_set_too_large_to_linearize_is_refused_with_the_reason() {
        let cl = ClosedLoop::new(Vehicle::paper(), paper_noise(), 0.01, Settings::default()).unwrap();
        let mut init = paper_initial();
        init[3] = Interval { lo: 0.5, hi: 30.0 };
        let z = Zonotope::from_intervals(&init).unwrap();
        let mut e = None;
        let mut z = z;
        let mut guess = [Interval::point(0.0); STATES];
        for k in 0..200 {
            match cl.step(k, &z, &[15.0 * k as f64 * 0.01, 0.0, 0.0, 0.0, 15.0], &guess) {
                Ok(s) => {
                    guess = s.remainder;
                    z = s.time_point;
                }
                Err(err) => {
                    e = Some(err);
                    break;
                }
            }
        }
        let msg = e.expect("refused").to_string();
        assert!(msg.contains("could not be bounded") && msg.contains("shrink"), "{msg}");
        assert!(ClosedLoop::new(Vehicle::paper(), paper_noise(), -1.0, Settings::default()).is_err());
    }
}
