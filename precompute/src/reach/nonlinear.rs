//! Reachable sets of the closed-loop vehicle by conservative linearization (Althoff, Stursberg
//! & Buss 2008; the paper's Sec. IV-A), one step of length `r` per reference sample:
//!
//! 1. Linearize `f(x, w, u)` at `z* = (x*, u*)`: `x*` the set's centre advanced half a step
//!    along the flow, `u*` the noise box's centre. `A = ∂f/∂x`, `B = ∂f/∂u` there.
//! 2. `x' ∈ A x + (f(z*) - A x* - B u*) + B u + L`, with `L` the Lagrange remainder:
//!    `L_i = ½ (z - z*)ᵀ ∇²f_i(ξ) (z - z*)` for some `ξ` between, enclosed with the Hessians
//!    bounded in interval arithmetic over the box of the step's states times the noise box.
//! 3. The step's states depend on `L` and `L` on them: assume a bound `L̄`, compute the linear
//!    step with `L̄` as an extra input box, bound `L` over the result, and accept when `L ⊆ L̄`;
//!    otherwise enlarge `L̄` and repeat. A bound that keeps growing (a set so large that the
//!    Hessians' bounds explode, a speed interval that reaches 0) is refused, never returned.

use super::interval::Interval;
use super::jet::Jet;
use super::linear::{LinearError, LinearStep};
use super::vehicle::{NOISE, REFERENCE, STATES, Vehicle};
use super::zonotope::{SetError, Zonotope};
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
    /// Largest `‖A‖∞ h` of a sub-step `h`: each step is cut into enough equal parts. The
    /// varying input's response is enclosed term by term of the series, which overshoots by
    /// about `(e^x - 1) / x` at `x = ‖A‖∞ h`; the closed loop's `‖A‖∞ r` is about 4 at 0.01 s.
    pub max_norm_step: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self { taylor_terms: 4, max_remainder: 1e-12, order: 50, max_tries: 12, growth: 1.2, max_norm_step: 0.5 }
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
    /// The confirmed bound of `|L_i|`, per state.
    pub remainder: [f64; STATES],
    /// The box of every state during the step (over which `remainder` holds, with the noise).
    pub hull: Vec<Interval>,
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
        guess: &[f64; STATES],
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
        let mut bound: [f64; STATES] = *guess;
        let mut why = String::new();
        for tries in 1..=self.settings.max_tries {
            let l_box: Vec<Interval> = bound.iter().map(|b| Interval::symmetric(*b)).collect();
            let inputs = w0.minkowski_sum(&Zonotope::from_intervals(&l_box)?)?;
            let mut z = r0.clone();
            let mut intervals = Vec::with_capacity(parts);
            let mut hull: Option<Vec<Interval>> = None;
            for _ in 0..parts {
                let sets = lin.advance(&z, &u_c, &inputs)?;
                let zi = sets.time_interval.reduce_girard(self.settings.order);
                let hi = zi.interval_hull();
                hull = Some(match hull {
                    None => hi,
                    Some(h) => h.iter().zip(&hi).map(|(a, b)| a.hull(b)).collect(),
                });
                intervals.push(zi);
                z = sets.time_point;
            }
            let hull = hull.unwrap_or_else(|| r0.interval_hull());
            match self.remainder(&hull, &x_star, &u_star, w) {
                Ok(l) if l.iter().zip(&bound).all(|(l, b)| l <= b) => {
                    let point = core::array::from_fn(|i| if i < STATES { x_star[i] } else { u_star[i - STATES] });
                    let time_point = z.reduce_girard(self.settings.order);
                    return Ok(Step { time_point, intervals, remainder: l, hull, point, tries });
                }
                Ok(l) => {
                    for (b, l) in bound.iter_mut().zip(&l) {
                        *b = b.max(*l) * self.settings.growth;
                    }
                    why = format!("|L| reached {:?}", l.map(|x| (x * 1e6).round() / 1e6));
                }
                Err(e) => {
                    why = e;
                    break;
                }
            }
        }
        Err(NonlinearError::Diverged { step, t, tries: self.settings.max_tries, why })
    }

    /// `|L_i|` bounded over the box of `set` times the noise box, about `z*`.
    fn remainder(
        &self,
        hull: &[Interval],
        x_star: &[f64; STATES],
        u_star: &[f64; NOISE],
        w: &[f64; REFERENCE],
    ) -> Result<[f64; STATES], String> {
        if hull[3].lo <= 0.0 {
            return Err(format!("the speed interval [{:.3}, {:.3}] m/s reaches 0", hull[3].lo, hull[3].hi));
        }
        let zb: [Interval; Z] = core::array::from_fn(|i| if i < STATES { hull[i] } else { self.noise[i - STATES] });
        let zs: [f64; Z] = core::array::from_fn(|i| if i < STATES { x_star[i] } else { u_star[i - STATES] });
        let xj: [Jet<Interval, Z>; STATES] = core::array::from_fn(|i| Jet::var(zb[i], i));
        let uj: [Jet<Interval, Z>; NOISE] = core::array::from_fn(|i| Jet::var(zb[STATES + i], STATES + i));
        let fj = self.vehicle.flow(&xj, w, &uj);
        let d: [Interval; Z] = core::array::from_fn(|i| zb[i] - Interval::point(zs[i]));
        let mut out = [0.0; STATES];
        for (o, f) in out.iter_mut().zip(&fj) {
            let mut s = Interval::point(0.0);
            for a in 0..Z {
                s = s + f.h[a][a] * d[a].sqr();
                for b in a + 1..Z {
                    s = s + f.h[a][b] * d[a] * d[b] * 2.0;
                }
            }
            let l = s * 0.5;
            if !l.is_finite() {
                return Err("the Hessian's bound over the set is unbounded".into());
            }
            *o = l.mag().next_up();
        }
        Ok(out)
    }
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
        let mut guess = [0.0; STATES];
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

    /// The linearization's actual error at sampled states of the step's box (and its
    /// corners), with sampled noise, lies within the confirmed remainder bound, and the bound
    /// is not vacuous.
    #[test]
    fn the_remainder_bound_holds_the_sampled_linearization_errors() {
        let veh = Vehicle::paper();
        let cl = ClosedLoop::new(veh, paper_noise(), 0.01, Settings::default()).unwrap();
        let mut z = Zonotope::from_intervals(&paper_initial()).unwrap();
        let mut guess = [0.0; STATES];
        let mut rng = SplitMix64::new(5);
        let mut tightest = 0.0f64;
        for k in 0..100 {
            let w = lane_change(k as f64 * 0.01);
            let s = cl.step(k, &z, &w, &guess).unwrap();
            let zs = s.point;
            let xj: [Jet<f64, Z>; STATES] = core::array::from_fn(|i| Jet::var(zs[i], i));
            let uj: [Jet<f64, Z>; NOISE] = core::array::from_fn(|i| Jet::var(zs[STATES + i], STATES + i));
            let fj = veh.flow(&xj, &w, &uj);
            let noise = paper_noise();
            let mut worst = [0.0f64; STATES];
            for n in 0..200 {
                let zz: [f64; Z] = core::array::from_fn(|i| {
                    let b = if i < STATES { s.hull[i] } else { noise[i - STATES] };
                    if n % 2 == 0 {
                        if rng.next_f64() < 0.5 { b.lo } else { b.hi }
                    } else {
                        b.lo + (b.hi - b.lo) * rng.next_f64()
                    }
                });
                let x: [f64; STATES] = core::array::from_fn(|i| zz[i]);
                let u: [f64; NOISE] = core::array::from_fn(|i| zz[STATES + i]);
                let f = veh.flow(&x, &w, &u);
                for i in 0..STATES {
                    let lin: f64 = fj[i].v + (0..Z).map(|a| fj[i].g[a] * (zz[a] - zs[a])).sum::<f64>();
                    let err = (f[i] - lin).abs();
                    assert!(
                        err <= s.remainder[i] * (1.0 + 1e-9) + 1e-12,
                        "step {k}, state {i}: {err} above {}",
                        s.remainder[i]
                    );
                    worst[i] = worst[i].max(err);
                }
            }
            // The bound over the speed and positions, against the largest sampled error.
            tightest = tightest.max(worst[0] / s.remainder[0]);
            guess = s.remainder;
            z = s.time_point;
        }
        // Sampled errors reach a fair part of the bound somewhere (it is not a huge constant).
        println!("largest sampled error over the bound (slip rate): {tightest:.3}");
        assert!(tightest > 0.05, "{tightest}");
    }

    #[test]
    fn a_set_too_large_to_linearize_is_refused_with_the_reason() {
        let cl = ClosedLoop::new(Vehicle::paper(), paper_noise(), 0.01, Settings::default()).unwrap();
        let mut init = paper_initial();
        init[3] = Interval { lo: 0.5, hi: 30.0 };
        let z = Zonotope::from_intervals(&init).unwrap();
        let mut e = None;
        let mut z = z;
        let mut guess = [0.0; STATES];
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
