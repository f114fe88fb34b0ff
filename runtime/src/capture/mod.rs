//! Hidden-mode capture sets at an intersection (Verma & Del Vecchio): the exact, sample-time
//! computation of the paper. No allocation and no table lookup: the sequences are advanced from
//! the state itself, at most `(hi - p) / (dT vmin) + 1` steps per vehicle (72 from 2 m before
//! the area with the paper's numbers), so membership is exact at every state, not only at
//! grid nodes. On it build the swept ([`Timing::Swept`]) and delay-aware sets
//! ([`Intersection::in_capture_after`]), the [`ModeEstimator`], the least-restrictive
//! [`Override`], and [`CaptureTable`], which reads the parameters a capture-set table records
//! (docs/intersection.md).
//!
//! An [`Intersection`] comes from [`Intersection::new`], which checks the plain
//! [`IntersectionParams`] (finite, ordered, and of magnitudes whose sums cannot overflow);
//! a [`CaptureTable`] from [`CaptureTable::new`] or its stored parameters. Their fields are
//! private, so every query runs on checked parameters: none panics for any state or input,
//! and a state with a NaN or infinite coordinate is answered on the unsafe side (inside the
//! set, in the bad set, overridden and captured; a broken position makes the estimator fault).
//!
//! Two vehicles approach a shared conflict area along their own paths; `p_i` is measured
//! along path `i` from the start of the shared section, so the bad set is
//! `[lo, hi]_1 x [lo, hi]_2` in `(p1, p2)`, any speeds. Each vehicle is a double integrator
//! sampled with forward Euler at step `dT`, its speed saturated in `[vmin, vmax]`:
//!
//! ```text
//! p' = p + dT v            (the speed at the start of the step)
//! v' = clamp(v + dT a, vmin, vmax)
//! ```
//!
//! (the paper's `γ(v, a)` is the acceleration that lands on the limit). Vehicle 1 (autonomous)
//! holds an input `u` in `[uL, uH]`; vehicle 2 (human) accelerates in the band of its mode
//! estimate: `[βq - γq d̄, βq + γq d̄]` for a known mode `q`, the hull of both bands for
//! `{A, B}`.
//!
//! Both updates are order preserving (a larger speed or acceleration never gives a smaller
//! position later), so from `(p, v)` vehicle 2's positions `k` steps on fill
//! `[p + S^k(v, a_min), p + S^k(v, a_max)]`, with `S^k(v, a)` the displacement after `k` steps
//! at constant `a`. The paper's sequences `L^k = lo - S^k`, `U^k = hi - S^k` bound the current
//! positions from which the vehicle can be in the bad interval at step `k`, and
//!
//! ```text
//! Pre(q̂, Bad)_u = { x : some k >= 0 has L1^k <= p1 <= U1^k and L2^k <= p2 <= U2^k }
//! C(q̂) = Pre(q̂, Bad)_uL ∩ Pre(q̂, Bad)_uH
//! ```
//!
//! where vehicle 1's sequences use `S^k(v1, u)` and vehicle 2's `S^k(v2, a_max)` (in `L2`) and
//! `S^k(v2, a_min)` (in `U2`). Outside `Pre_u`, holding `u` forever avoids the bad set against
//! every acceleration sequence of vehicle 2 in its band; inside `C`, every input sequence of
//! vehicle 1 lies between the `uL` and `uH` ones and some vehicle-2 sequence meets it. Each
//! step moves a vehicle by at least `dT vmin > 0`, so the sequences strictly decrease and the
//! search over `k` stops once `U1^k < p1` or `U2^k < p2`.

mod estimator;
mod feedback;
mod table;

pub use estimator::ModeEstimator;
pub use feedback::{Decision, MAX_DELAY, MAX_PREDICT, Override, Rule};
pub use table::{CAPTURE_PARAMS, CaptureTable, CaptureTableError, MAX_WINDOW};

/// The most samples the membership test advances the sequences; a state that would need more
/// (a vehicle more than `MAX_STEPS dT vmin` before the end of the area: 350 m with the paper's
/// numbers) is answered inside, so a wild measurement cannot make a query run long.
pub const MAX_STEPS: usize = 10_000;

/// The mode estimate of vehicle 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Estimate {
    /// Not yet known: accelerate (A) or brake (B).
    AB,
    /// Accelerating.
    A,
    /// Braking.
    B,
}

impl Estimate {
    /// All three, widest first.
    pub const ALL: [Estimate; 3] = [Estimate::AB, Estimate::A, Estimate::B];

    /// The name in specs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Estimate::AB => "AB",
            Estimate::A => "A",
            Estimate::B => "B",
        }
    }

    /// From a name (`AB`, `A`, `B`; case-insensitive).
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name().eq_ignore_ascii_case(s))
    }
}

/// When the bad set counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Timing {
    /// At the samples only, as in the paper: between samples the vehicles can overlap in the
    /// conflict area unseen (by up to `vmax dT` of travel).
    Sampled,
    /// Over every step: a step counts when both vehicles' position intervals swept during it
    /// touch their bad intervals. Conservative (the two need not be there at the same instant)
    /// and certain: outside its sets, the vehicles never overlap in continuous time under the
    /// piecewise-constant-speed motion of the sampled model.
    Swept,
}

impl Timing {
    /// The name in specs and on the command line: `sampled` or `swept`.
    pub fn name(self) -> &'static str {
        match self {
            Timing::Sampled => "sampled",
            Timing::Swept => "swept",
        }
    }

    /// From a name.
    pub fn from_name(s: &str) -> Option<Self> {
        [Timing::Sampled, Timing::Swept].into_iter().find(|t| t.name().eq_ignore_ascii_case(s))
    }
}

/// One mode's acceleration model `a2 = β + γ d`, `|d| <= d̄`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    /// Mean acceleration β (mm/s²).
    pub beta: f64,
    /// Gain γ on the bounded deviation.
    pub gamma: f64,
}

/// Parameters of the intersection (units mm, s), as given: plain data that
/// [`Intersection::new`] checks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntersectionParams {
    /// Sample period dT (s).
    pub dt: f64,
    /// Speed limits of both vehicles (mm/s).
    pub vmin: f64,
    /// Upper speed limit (mm/s).
    pub vmax: f64,
    /// Vehicle 1's input bounds uL < uH (mm/s²).
    pub u_low: f64,
    /// Upper input bound.
    pub u_high: f64,
    /// Mode A (accelerate).
    pub mode_a: Mode,
    /// Mode B (brake).
    pub mode_b: Mode,
    /// Deviation bound d̄.
    pub d_bar: f64,
    /// Bad interval on each path `[lo, hi]` (mm): vehicle 1, vehicle 2.
    pub bad: [[f64; 2]; 2],
}

/// The intersection, its parameters checked by [`Intersection::new`]: every query on it
/// returns for any state and input without panicking, and its arithmetic stays finite for the
/// states of the model. [`Intersection::params`] and the accessors read the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intersection {
    p: IntersectionParams,
}

/// Why parameters are unusable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntersectionError {
    /// A parameter is out of range.
    Param {
        /// The parameter.
        name: &'static str,
        /// What is wrong.
        why: &'static str,
    },
}

impl core::fmt::Display for IntersectionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Param { name, why } => write!(f, "{name}: {why}"),
        }
    }
}

impl core::error::Error for IntersectionError {}

/// Steps of travel at `vmax` that the checks allow for: the membership test's [`MAX_STEPS`]
/// and two more (its last swept step, and rounding).
const REACH_STEPS: f64 = (MAX_STEPS + 2) as f64;

impl IntersectionParams {
    /// From the order a capture-set table stores them: `[dt, vmin, vmax, u_low, u_high,
    /// beta_a, gamma_a, beta_b, gamma_b, d_bar, bad1_lo, bad1_hi, bad2_lo, bad2_hi]`
    /// (unchecked, as every `IntersectionParams`).
    pub const fn from_array(p: [f64; 14]) -> Self {
        let [dt, vmin, vmax, u_low, u_high, ba, ga, bb, gb, d_bar, l1, h1, l2, h2] = p;
        Self {
            dt,
            vmin,
            vmax,
            u_low,
            u_high,
            mode_a: Mode { beta: ba, gamma: ga },
            mode_b: Mode { beta: bb, gamma: gb },
            d_bar,
            bad: [[l1, h1], [l2, h2]],
        }
    }

    /// The checks of [`Intersection::new`].
    fn check(&self) -> Result<(), IntersectionError> {
        let fail = |name: &'static str, why: &'static str| Err(IntersectionError::Param { name, why });
        let [[lo1, hi1], [lo2, hi2]] = self.bad;
        let (a, b) = (self.mode_a, self.mode_b);
        let named = [
            ("dt", self.dt),
            ("vmin", self.vmin),
            ("vmax", self.vmax),
            ("u_low", self.u_low),
            ("u_high", self.u_high),
            ("mode_a.beta", a.beta),
            ("mode_a.gamma", a.gamma),
            ("mode_b.beta", b.beta),
            ("mode_b.gamma", b.gamma),
            ("d_bar", self.d_bar),
            ("bad[0][0]", lo1),
            ("bad[0][1]", hi1),
            ("bad[1][0]", lo2),
            ("bad[1][1]", hi2),
        ];
        if let Some((name, _)) = named.iter().find(|(_, v)| !v.is_finite()) {
            return fail(name, "must be finite");
        }
        if self.dt <= 0.0 {
            return fail("dt", "must be positive");
        }
        if !(self.dt * self.dt).is_normal() {
            return fail(
                "dt",
                "dt * dt must be a normal f64, the estimator divides by it (dt from about 1.5e-154 to 1.3e154 s)",
            );
        }
        if !(self.vmin > 0.0 && self.vmin < self.vmax) {
            return fail("vmin", "need 0 < vmin < vmax (a positive vmin is what bounds the search over steps)");
        }
        if !(self.dt * self.vmin).is_normal() {
            return fail("vmin", "dt * vmin must be a normal f64: each step must move a vehicle");
        }
        let reach = REACH_STEPS * (self.dt * self.vmax);
        if !reach.is_finite() {
            return fail(
                "vmax",
                "(MAX_STEPS + 2) * dt * vmax must be finite: the farthest the membership test moves a vehicle",
            );
        }
        for (name, lo, hi) in [("bad[0]", lo1, hi1), ("bad[1]", lo2, hi2)] {
            if lo >= hi {
                return fail(name, "the bad interval needs lo < hi");
            }
            if !(lo.abs().max(hi.abs()) + reach).is_finite() {
                return fail(
                    name,
                    "|lo| and |hi| plus (MAX_STEPS + 2) * dt * vmax must be finite: the sequences L^k = lo - S^k, U^k = hi - S^k",
                );
            }
        }
        if self.u_low >= self.u_high {
            return fail("u_low", "need u_low < u_high");
        }
        if !(self.u_high - self.u_low).is_finite() {
            return fail("u_high", "u_high - u_low must be finite");
        }
        if self.d_bar < 0.0 {
            return fail("d_bar", "must be non-negative");
        }
        for (name, gamma, m) in [("mode_a", "mode_a.gamma", a), ("mode_b", "mode_b.gamma", b)] {
            if m.gamma < 0.0 {
                return fail(gamma, "must be non-negative");
            }
            // At most half the largest f64: the band's ends, and the sum of any two of them
            // (the middle of the band the paper's rule predicts at), are finite.
            let w = m.gamma * self.d_bar;
            let small = |v: f64| v.abs() <= 0.5 * f64::MAX;
            if !(small(w) && small(m.beta - w) && small(m.beta + w)) {
                return fail(name, "the band's ends beta ± gamma * d_bar must be at most f64::MAX / 2 in magnitude");
            }
        }
        Ok(())
    }
}

impl Intersection {
    /// The paper's experiment: βA = 350.5, βB = -282.7, γA = 139.6,
    /// γB = 106.6, d̄ = 3, speeds in [350, 1100] mm/s, dT = 0.1 s, u in [-400, 400] mm/s²,
    /// bad set [0, 500]² mm. It passes the checks of [`Intersection::new`] (tested).
    pub const fn paper() -> Self {
        Self {
            p: IntersectionParams {
                dt: 0.1,
                vmin: 350.0,
                vmax: 1100.0,
                u_low: -400.0,
                u_high: 400.0,
                mode_a: Mode { beta: 350.5, gamma: 139.6 },
                mode_b: Mode { beta: -282.7, gamma: 106.6 },
                d_bar: 3.0,
                bad: [[0.0, 500.0], [0.0, 500.0]],
            },
        }
    }

    /// Checks the parameters and gives the intersection. Every parameter must be finite, and:
    ///
    /// - `dt > 0`, with `dt * dt` a normal `f64` (the estimator divides by it);
    /// - `0 < vmin < vmax`, with `dt * vmin` a normal `f64` (each step moves a vehicle);
    /// - `(MAX_STEPS + 2) dt vmax` finite, and each bad interval `lo < hi` with
    ///   `max(|lo|, |hi|) + (MAX_STEPS + 2) dt vmax` finite, so that no displacement sum of the
    ///   membership test, nor its difference with an end of the bad set, overflows;
    /// - `u_low < u_high`, with `u_high - u_low` finite;
    /// - `d̄ >= 0`, `γ >= 0`, and each band end `β ± γ d̄` at most `f64::MAX / 2` in magnitude.
    ///
    /// The error names the first parameter that fails and what is wrong with it.
    pub fn new(p: IntersectionParams) -> Result<Self, IntersectionError> {
        p.check()?;
        Ok(Self { p })
    }

    /// The parameters (what [`Intersection::new`] was given).
    pub const fn params(&self) -> IntersectionParams {
        self.p
    }

    /// Sample period dT (s).
    pub const fn dt(&self) -> f64 {
        self.p.dt
    }

    /// Lower speed limit (mm/s).
    pub const fn vmin(&self) -> f64 {
        self.p.vmin
    }

    /// Upper speed limit (mm/s).
    pub const fn vmax(&self) -> f64 {
        self.p.vmax
    }

    /// Vehicle 1's lower input bound uL (mm/s²).
    pub const fn u_low(&self) -> f64 {
        self.p.u_low
    }

    /// Vehicle 1's upper input bound uH (mm/s²).
    pub const fn u_high(&self) -> f64 {
        self.p.u_high
    }

    /// Mode A (accelerate).
    pub const fn mode_a(&self) -> Mode {
        self.p.mode_a
    }

    /// Mode B (brake).
    pub const fn mode_b(&self) -> Mode {
        self.p.mode_b
    }

    /// Deviation bound d̄.
    pub const fn d_bar(&self) -> f64 {
        self.p.d_bar
    }

    /// Bad interval on each path `[lo, hi]` (mm): vehicle 1, vehicle 2.
    pub const fn bad(&self) -> [[f64; 2]; 2] {
        self.p.bad
    }

    /// Vehicle 2's acceleration band for an estimate (finite ends).
    pub fn band(&self, e: Estimate) -> [f64; 2] {
        let of = |m: Mode| [m.beta - m.gamma * self.p.d_bar, m.beta + m.gamma * self.p.d_bar];
        let (a, b) = (of(self.p.mode_a), of(self.p.mode_b));
        match e {
            Estimate::A => a,
            Estimate::B => b,
            Estimate::AB => [a[0].min(b[0]), a[1].max(b[1])],
        }
    }

    /// One sampled step of a vehicle: `(p, v)` to `(p + dT v, clamp(v + dT a))`.
    ///
    /// For finite `v` and `a` the new speed lies in `[vmin, vmax]` (an update that overflows
    /// clamps as its exact value would); the new position is `p + dT v` as rounded, infinite
    /// only where that sum lies beyond the range of `f64`. A NaN coordinate or input gives
    /// NaN where it enters, and an infinite one gives the limit it tends to; never a panic.
    pub fn step(&self, p: f64, v: f64, a: f64) -> (f64, f64) {
        (p + self.p.dt * v, (v + self.p.dt * a).clamp(self.p.vmin, self.p.vmax))
    }

    /// Whether `x = (p1, v1, p2, v2)` is in `Pre(q̂, Bad)_u`: vehicle 1 holding `u`, vehicle 2
    /// anywhere in the band of `estimate`, they can be in the bad set at the same sample (the
    /// paper's set: [`Timing::Sampled`], no inputs in flight).
    ///
    /// Speeds are meant to lie in `[vmin, vmax]`; a positive one outside is used for the first
    /// step and clamped after it, as the update does. A state with a non-finite coordinate, a
    /// non-finite `u`, a speed <= 0, a speed so large that the displacement sums could
    /// overflow, or one farther than [`MAX_STEPS`] samples from the area, is answered `true`
    /// (never optimistic).
    pub fn in_pre(&self, x: [f64; 4], u: f64, estimate: Estimate) -> bool {
        self.in_pre_after(x, &[], u, estimate, Timing::Sampled)
    }

    /// Whether `x` is in `Pre(q̂, Bad)` for vehicle 1 applying the inputs `first` in order (the
    /// inputs already in flight under a delay, then perhaps a candidate) and holding `hold`
    /// after them, vehicle 2 anywhere in the band of `estimate`; with [`Timing::Swept`] a step
    /// counts when both vehicles' position intervals over that step touch their bad intervals
    /// (an over-approximation of overlap in continuous time).
    ///
    /// Outside this set, that input sequence keeps the pair out of the bad set against every
    /// acceleration sequence in the band, and the state one step on is outside the set of the
    /// remaining sequence (the conditions from there are the later steps' conditions from
    /// here), whatever vehicle 2 did: the invariance the supervisor relies on.
    ///
    /// Answered `true` (inside, never optimistic): a non-finite coordinate of `x`, a
    /// non-finite `hold` or input among the first [`MAX_STEPS`] of `first` (the later ones are
    /// never reached), a speed <= 0, a speed above `vmax` so large that the displacement sums
    /// could overflow, and a state farther than [`MAX_STEPS`] samples from the area. Inputs
    /// in `first` outside `[uL, uH]` are applied as given (the speed is clamped). `first` may
    /// have any length; at most [`MAX_STEPS`] samples are advanced.
    pub fn in_pre_after(&self, x: [f64; 4], first: &[f64], hold: f64, estimate: Estimate, timing: Timing) -> bool {
        if x.iter().any(|c| !c.is_finite()) || !hold.is_finite() || first.iter().take(MAX_STEPS).any(|u| !u.is_finite())
        {
            return true;
        }
        // The stopping rule needs displacements that grow every step: a speed <= 0 (outside
        // the model) is answered inside, never optimistic.
        if x[1] <= 0.0 || x[3] <= 0.0 {
            return true;
        }
        let [p1, v1_0, p2, v2_0] = x;
        // The checks of `new` keep every sum below finite for speeds up to vmax; a larger first
        // speed adds `dT v` once, and one that could overflow them is answered inside.
        let fast = v1_0.max(v2_0);
        if fast > self.p.vmax && !(self.p.dt * fast + self.extent()).is_finite() {
            return true;
        }
        let [amin, amax] = self.band(estimate);
        let [[lo1, hi1], [lo2, hi2]] = self.p.bad;
        let swept = matches!(timing, Timing::Swept);
        let dt = self.p.dt;
        // Displacements S^k of vehicle 1 (on its input sequence) and of vehicle 2 (at its band's
        // ends); `w_*` and `v1` are the speeds during step k.
        let (mut s1, mut v1) = (0.0, v1_0);
        let (mut s2lo, mut w_lo) = (0.0, v2_0);
        let (mut s2hi, mut w_hi) = (0.0, v2_0);
        for k in 0..MAX_STEPS {
            // U1^k = hi1 - S1^k < p1 or U2^k = hi2 - S2^k(amin) < p2: no later step can meet.
            if hi1 - s1 < p1 || hi2 - s2lo < p2 {
                return false;
            }
            // Sampled: the positions at step k reach the bad intervals' lower ends; swept: the
            // positions at step k + 1 do (the step's interval then touches [lo, hi]).
            let (reach1, reach2) = if swept { (s1 + dt * v1, s2hi + dt * w_hi) } else { (s1, s2hi) };
            if lo1 - reach1 <= p1 && lo2 - reach2 <= p2 {
                return true;
            }
            let u = first.get(k).copied().unwrap_or(hold);
            (s1, v1) = self.step(s1, v1, u);
            (s2lo, w_lo) = self.step(s2lo, w_lo, amin);
            (s2hi, w_hi) = self.step(s2hi, w_hi, amax);
        }
        // Farther than MAX_STEPS samples from the area: inside (never optimistic).
        true
    }

    /// `(MAX_STEPS + 2) dT vmax` plus the largest magnitude of an end of the bad set: bounds
    /// every displacement sum after the first step and its difference with an end (finite by
    /// the checks of [`Intersection::new`]).
    fn extent(&self) -> f64 {
        let [[lo1, hi1], [lo2, hi2]] = self.p.bad;
        REACH_STEPS * (self.p.dt * self.p.vmax) + lo1.abs().max(hi1.abs()).max(lo2.abs()).max(hi2.abs())
    }

    /// Whether `x` is in the capture set `C(q̂) = Pre_uL ∩ Pre_uH` (the paper's, sampled).
    /// The states [`Intersection::in_pre`] answers inside (a non-finite coordinate among them)
    /// are inside.
    pub fn in_capture(&self, x: [f64; 4], estimate: Estimate) -> bool {
        self.in_capture_after(x, &[], estimate, Timing::Sampled)
    }

    /// Whether `x`, with the inputs `in_flight` still to be applied, is in the capture set of
    /// `timing`: after them neither holding `uL` nor holding `uH` is certain to avoid the bad
    /// set. With no inputs in flight and [`Timing::Sampled`] this is the paper's `C(q̂)`; with
    /// `D` inputs it is the capture set of the state augmented with the `D` inputs a delay
    /// keeps in flight. The states and inputs [`Intersection::in_pre_after`] answers inside
    /// (a non-finite coordinate or input in flight among them) are inside.
    pub fn in_capture_after(&self, x: [f64; 4], in_flight: &[f64], estimate: Estimate, timing: Timing) -> bool {
        self.in_pre_after(x, in_flight, self.p.u_low, estimate, timing)
            && self.in_pre_after(x, in_flight, self.p.u_high, estimate, timing)
    }

    /// Whether `(p1, p2)` is in the bad set; a non-finite coordinate is answered `true`
    /// (never optimistic).
    pub fn is_bad(&self, p1: f64, p2: f64) -> bool {
        let [[lo1, hi1], [lo2, hi2]] = self.p.bad;
        !(p1.is_finite() && p2.is_finite()) || (lo1 <= p1 && p1 <= hi1 && lo2 <= p2 && p2 <= hi2)
    }
}
