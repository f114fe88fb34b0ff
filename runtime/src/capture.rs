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
    /// The paper's experiment (and issue #6's numbers): βA = 350.5, βB = -282.7, γA = 139.6,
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

/// The mode estimator: the mean measured acceleration over the last `W - 2` samples (from the
/// last `W` positions after the decision point, by second differences), and the modes it
/// rules out (`|β̂ - βq| > γq d̄ + tolerance`). The estimate starts at `{A, B}` and narrows to
/// `{A}` or `{B}` when exactly one mode stays consistent; the narrowed estimate is kept (the
/// driver does not change mode after the decision point). Evidence against every mode, or
/// against the narrowed one, means the driver left the model: it sets
/// [`ModeEstimator::fault`] and the estimate falls back to `{A, B}` for good, the widest (most
/// cautious) sets. Nothing is guaranteed for a driver outside the model; the caller should
/// treat a fault as such. A position that is NaN or infinite (a broken measurement), and a
/// mean acceleration that is not finite, count as such evidence: they never narrow the
/// estimate.
///
/// `W` is the ring buffer's capacity: the paper's window of N = 20 accelerations needs
/// `W = 22` positions. No allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeEstimator<const W: usize> {
    positions: [f64; W],
    len: usize,
    head: usize,
    estimate: Estimate,
    fault: bool,
    tolerance: f64,
}

impl<const W: usize> ModeEstimator<W> {
    /// An empty estimator; `tolerance` (mm/s², >= 0) widens each band so that a driver who
    /// sits exactly on an edge is not ruled out by rounding (or by sensor noise the caller
    /// accounts for). A negative or NaN tolerance could rule out the driver's true mode: such
    /// an estimator starts with [`ModeEstimator::fault`] set and never narrows. `W` must be at
    /// least 3 for the estimate to narrow (a smaller `W` stays `{A, B}`).
    pub const fn new(tolerance: f64) -> Self {
        let fault = tolerance.is_nan() || tolerance < 0.0;
        Self { positions: [0.0; W], len: 0, head: 0, estimate: Estimate::AB, fault, tolerance }
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        self.estimate
    }

    /// Whether the samples contradicted every mode or the narrowed one, a position was not
    /// finite, or the tolerance was negative or NaN: the estimate is then `{A, B}` for good.
    pub fn fault(&self) -> bool {
        self.fault
    }

    /// The position `k` samples back from the newest (`k < len`).
    fn back(&self, k: usize) -> f64 {
        let i = (self.head + W - 1 - k) % W;
        self.positions.get(i).copied().unwrap_or(f64::NAN)
    }

    /// The mean measured acceleration over the window, once the buffer is full (`None`
    /// before, and always when `W < 3`). It is NaN or infinite when a position it uses is, or
    /// when the positions' differences overflow.
    pub fn mean_accel(&self, m: &Intersection) -> Option<f64> {
        if W < 3 || self.len < W {
            return None;
        }
        // Σ (p[k+1] - 2 p[k] + p[k-1]) over the window telescopes to the last minus the first
        // position difference.
        let last = self.back(0) - self.back(1);
        let first = self.back(W - 2) - self.back(W - 1);
        Some((last - first) / (m.p.dt * m.p.dt * (W - 2) as f64))
    }

    /// Records the next position sample of vehicle 2 (one per `dT`, after the decision
    /// point) and returns the estimate. A position that is NaN or infinite sets
    /// [`ModeEstimator::fault`]: the estimate is `{A, B}` from then on.
    pub fn push(&mut self, m: &Intersection, position: f64) -> Estimate {
        if let Some(slot) = self.positions.get_mut(self.head) {
            *slot = position;
        }
        self.head = (self.head + 1) % W.max(1);
        self.len = (self.len + 1).min(W);
        if !position.is_finite() {
            // Only the window's first two and last two positions enter the mean: a broken one
            // anywhere must not go unseen.
            self.fault = true;
            self.estimate = Estimate::AB;
            return self.estimate;
        }
        let Some(beta) = self.mean_accel(m) else {
            return self.estimate;
        };
        // A NaN mean fits neither mode: a fault.
        let fits = |q: Mode| (beta - q.beta).abs() <= q.gamma * m.p.d_bar + self.tolerance;
        let (a, b) = (fits(m.p.mode_a), fits(m.p.mode_b));
        if self.fault {
            return self.estimate;
        }
        match (self.estimate, a, b) {
            (Estimate::AB, true, false) => self.estimate = Estimate::A,
            (Estimate::AB, false, true) => self.estimate = Estimate::B,
            (Estimate::AB, false, false) | (Estimate::A, false, _) | (Estimate::B, _, false) => {
                // The driver left the model: fall back to the widest estimate for good.
                self.fault = true;
                self.estimate = Estimate::AB;
            }
            _ => {}
        }
        self.estimate
    }
}

/// The most inputs an [`Override`] keeps in flight (its delay, in samples).
pub const MAX_DELAY: usize = 8;
/// The most samples the paper's rule predicts ahead.
pub const MAX_PREDICT: usize = 16;

/// How the override decides that the nominal input must give way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// Certain and delay-aware: the nominal input passes when, after the inputs in flight and
    /// it, holding `uL` or holding `uH` is still certain to avoid the bad set (the state stays
    /// outside the capture set of the state augmented with the inputs in flight, whatever
    /// vehicle 2 does in its band); otherwise the escape input that is certain.
    Exact,
    /// The paper's: predict `steps` samples ahead (vehicle 1 at the nominal input, vehicle 2 at
    /// either end or the middle of its estimate's band); when a predicted state is in the
    /// capture set,
    /// override with `uH` where braking would be caught (`x ∈ Pre_uL`) and `uL` where
    /// accelerating would be. It ignores the inputs already in flight.
    Predict {
        /// Samples ahead, 1 to [`MAX_PREDICT`].
        steps: usize,
    },
}

/// What the override decided at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The input vehicle 1 applies over this step (decided `delay` samples ago).
    pub applied: f64,
    /// The input decided now (applied `delay` samples from now).
    pub commanded: f64,
    /// Whether the nominal input was replaced.
    pub overridden: bool,
    /// Whether no escape was certain any more (the state, with the inputs in flight, was in
    /// the capture set): the command is then `uL`.
    pub captured: bool,
}

/// The override of Verma & Del Vecchio for vehicle 1 (nominal input unless it would give up
/// every certain escape), with the inputs a delay of `delay` samples keeps in flight. Fixed
/// size, no allocation.
///
/// With [`Rule::Exact`] the pair never meets (in the sense of its [`Timing`]) once started
/// outside the capture set of its delay and timing, as long as vehicle 2 accelerates inside
/// the band of each estimate given: the certain escape it keeps is, after one step, still
/// certain from the new state, whatever vehicle 2 did, and narrowing the estimate only shrinks
/// the sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Override {
    model: Intersection,
    timing: Timing,
    rule: Rule,
    delay: usize,
    in_flight: [f64; MAX_DELAY],
}

impl Override {
    /// An override for `model` whose commands take effect `delay` samples after they are
    /// decided (0 to [`MAX_DELAY`]); the inputs in flight at the start are `initial` (the
    /// input vehicle 1 was applying, finite), clamped into `[uL, uH]`. A [`Rule::Predict`]
    /// takes 1 to [`MAX_PREDICT`] steps.
    pub fn new(
        model: Intersection,
        timing: Timing,
        rule: Rule,
        delay: usize,
        initial: f64,
    ) -> Result<Self, IntersectionError> {
        if delay > MAX_DELAY {
            return Err(IntersectionError::Param { name: "delay_steps", why: "at most 8 samples" });
        }
        if let Rule::Predict { steps } = rule
            && !(1..=MAX_PREDICT).contains(&steps)
        {
            return Err(IntersectionError::Param { name: "predict", why: "1 to 16 samples" });
        }
        if !initial.is_finite() {
            return Err(IntersectionError::Param { name: "initial", why: "must be finite" });
        }
        let u0 = initial.clamp(model.p.u_low, model.p.u_high);
        Ok(Self { model, timing, rule, delay, in_flight: [u0; MAX_DELAY] })
    }

    /// The inputs in flight, the next one first.
    pub fn in_flight(&self) -> &[f64] {
        self.in_flight.get(..self.delay).unwrap_or(&[])
    }

    /// Whether `x` with the inputs now in flight is in the capture set of this override's
    /// timing and delay for `estimate`; a state with a non-finite coordinate is inside
    /// (see [`Intersection::in_capture_after`]).
    pub fn in_capture(&self, x: [f64; 4], estimate: Estimate) -> bool {
        self.model.in_capture_after(x, self.in_flight(), estimate, self.timing)
    }

    /// Decides the input for `delay` samples from now at the measured state `x` and the
    /// current estimate, and returns it with the input to apply over this step. A non-finite
    /// nominal input is overridden; a finite one is clamped into `[uL, uH]` first. A state
    /// the capture sets answer inside without computing (a non-finite coordinate, a speed
    /// <= 0; see [`Intersection::in_pre_after`]) has no certain escape: the decision is
    /// overridden and captured, commanding `uL`.
    pub fn decide(&mut self, x: [f64; 4], estimate: Estimate, nominal: f64) -> Decision {
        let (commanded, overridden, captured) = self.choose(x, estimate, nominal);
        let applied = match self.in_flight.get_mut(..self.delay) {
            Some(q) if !q.is_empty() => {
                let first = q.first().copied().unwrap_or(commanded);
                q.rotate_left(1);
                if let Some(last) = q.last_mut() {
                    *last = commanded;
                }
                first
            }
            _ => commanded,
        };
        Decision { applied, commanded, overridden, captured }
    }

    fn choose(&self, x: [f64; 4], estimate: Estimate, nominal: f64) -> (f64, bool, bool) {
        let m = &self.model;
        let (lo, hi) = (m.p.u_low, m.p.u_high);
        let nominal_ok = nominal.is_finite();
        let u_nom = if nominal_ok { nominal.clamp(lo, hi) } else { lo };
        // The in-flight inputs, then one more.
        let d = self.delay;
        let mut seq = [0.0; MAX_DELAY + 1];
        if let (Some(dst), Some(src)) = (seq.get_mut(..d), self.in_flight.get(..d)) {
            dst.copy_from_slice(src);
        }
        let with = |seq: &mut [f64; MAX_DELAY + 1], u: f64| {
            if let Some(s) = seq.get_mut(d) {
                *s = u;
            }
        };
        let escape_after = |seq: &[f64; MAX_DELAY + 1], hold: f64| {
            !m.in_pre_after(x, seq.get(..=d).unwrap_or(&[]), hold, estimate, self.timing)
        };
        match self.rule {
            Rule::Exact => {
                with(&mut seq, u_nom);
                if nominal_ok && (escape_after(&seq, lo) || escape_after(&seq, hi)) {
                    return (u_nom, false, false);
                }
                let mut best: Option<f64> = None;
                for u in [lo, hi] {
                    with(&mut seq, u);
                    if escape_after(&seq, u) && best.is_none_or(|b| (u - u_nom).abs() < (b - u_nom).abs()) {
                        best = Some(u);
                    }
                }
                match best {
                    Some(u) => (u, true, false),
                    None => (lo, true, true),
                }
            }
            Rule::Predict { steps } => {
                let [amin, amax] = m.band(estimate);
                let mut threat = false;
                for a2 in [amin, 0.5 * (amin + amax), amax] {
                    let [mut p1, mut v1, mut p2, mut v2] = x;
                    for _ in 0..=steps {
                        if m.in_capture_after([p1, v1, p2, v2], &[], estimate, self.timing) {
                            threat = true;
                            break;
                        }
                        (p1, v1) = m.step(p1, v1, u_nom);
                        (p2, v2) = m.step(p2, v2, a2);
                    }
                }
                if nominal_ok && !threat {
                    return (u_nom, false, false);
                }
                // uH where braking is caught, uL where accelerating is; the one nearer the
                // nominal input where neither is.
                let free = |u: f64| !m.in_pre_after(x, &[], u, estimate, self.timing);
                match (free(lo), free(hi)) {
                    (true, true) => (if (lo - u_nom).abs() <= (hi - u_nom).abs() { lo } else { hi }, true, false),
                    (false, true) => (hi, true, false),
                    (true, false) => (lo, true, false),
                    (false, false) => (lo, true, true),
                }
            }
        }
    }
}

/// Number of parameters a capture-set table stores (see [`CaptureTable::to_params`]).
pub const CAPTURE_PARAMS: usize = 18;

/// Why a table is not a usable capture-set table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaptureTableError {
    /// The table is of another kind.
    WrongKind,
    /// The table's parameters are not those of a capture set.
    Params {
        /// What is wrong.
        why: &'static str,
    },
    /// The stored intersection is unusable.
    Model(IntersectionError),
    /// The estimator's ring buffer does not hold the table's window.
    Window {
        /// Positions the table's window needs (its window + 2).
        needs: usize,
    },
}

impl core::fmt::Display for CaptureTableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::WrongKind => write!(f, "not a capture-set table"),
            Self::Params { why } => write!(f, "capture-set parameters: {why}"),
            Self::Model(e) => write!(f, "capture-set parameters: {e}"),
            Self::Window { needs } => write!(f, "the estimator needs a ring buffer of {needs} positions"),
        }
    }
}

impl core::error::Error for CaptureTableError {}

/// The longest estimator window (accelerations) a capture-set table may record.
pub const MAX_WINDOW: usize = 1_000_000;

/// A capture-set table: the intersection, the timing of its sets, the delay they account
/// for, and the estimator's window and tolerance, checked ([`CaptureTable::new`]). Membership
/// is computed from these exactly (see the module docs), so nothing per node is stored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CaptureTable {
    model: Intersection,
    timing: Timing,
    delay: usize,
    window: usize,
    tolerance: f64,
}

impl CaptureTable {
    /// A capture-set table for `model`, its sets of `timing`, accounting for `delay` inputs in
    /// flight (0 to [`MAX_DELAY`] samples), with the estimator's window (1 to [`MAX_WINDOW`]
    /// accelerations) and band tolerance (finite, >= 0, mm/s²).
    pub fn new(
        model: Intersection,
        timing: Timing,
        delay: usize,
        window: usize,
        tolerance: f64,
    ) -> Result<Self, CaptureTableError> {
        if delay > MAX_DELAY {
            return Err(CaptureTableError::Params { why: "delay_steps must be 0 to 8 samples" });
        }
        if !(1..=MAX_WINDOW).contains(&window) {
            return Err(CaptureTableError::Params { why: "window must be 1 to 1 000 000 samples" });
        }
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(CaptureTableError::Params { why: "tolerance must be finite and >= 0" });
        }
        Ok(Self { model, timing, delay, window, tolerance })
    }

    /// The intersection's parameters.
    pub fn model(&self) -> &Intersection {
        &self.model
    }

    /// When the bad set counts.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// The delay (samples) the sets account for: their states carry this many inputs in
    /// flight.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// The estimator's window N (accelerations).
    pub fn window(&self) -> usize {
        self.window
    }

    /// The estimator's band tolerance (mm/s²).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Reads the parameters of a capture-set table (kind, count and ranges checked).
    pub fn from_table(t: &reachtab_tables::Table<'_>) -> Result<Self, CaptureTableError> {
        if t.kind() != reachtab_tables::TableKind::CaptureSet {
            return Err(CaptureTableError::WrongKind);
        }
        let p: &[f64; CAPTURE_PARAMS] =
            t.params().try_into().map_err(|_| CaptureTableError::Params { why: "expected 18 parameters" })?;
        let c = Self::from_params(p)?;
        if t.axes().len() != 4 + c.delay {
            return Err(CaptureTableError::Params { why: "expected 4 axes plus one per input in flight" });
        }
        Ok(c)
    }

    /// From the stored parameters: `[dt, vmin, vmax, u_low, u_high, beta_a, gamma_a, beta_b,
    /// gamma_b, d_bar, bad1_lo, bad1_hi, bad2_lo, bad2_hi, timing (0 sampled, 1 swept),
    /// delay_steps, window, tolerance]`; the checks of [`Intersection::new`] and
    /// [`CaptureTable::new`], and whole numbers of samples for the delay and the window.
    pub fn from_params(p: &[f64; CAPTURE_PARAMS]) -> Result<Self, CaptureTableError> {
        let [dt, vmin, vmax, u_low, u_high, ba, ga, bb, gb, d_bar, l1, h1, l2, h2, timing, delay, window, tol] = *p;
        let model = Intersection::new(IntersectionParams {
            dt,
            vmin,
            vmax,
            u_low,
            u_high,
            mode_a: Mode { beta: ba, gamma: ga },
            mode_b: Mode { beta: bb, gamma: gb },
            d_bar,
            bad: [[l1, h1], [l2, h2]],
        })
        .map_err(CaptureTableError::Model)?;
        let timing = match timing {
            0.0 => Timing::Sampled,
            1.0 => Timing::Swept,
            _ => return Err(CaptureTableError::Params { why: "timing must be 0 (sampled) or 1 (swept)" }),
        };
        // A whole number in [0, max]: the cast is then exact (NaN fails the range).
        let whole = |v: f64, max: usize| (0.0..=max as f64).contains(&v) && v == (v as u64) as f64;
        if !whole(delay, MAX_DELAY) {
            return Err(CaptureTableError::Params { why: "delay_steps must be a whole number of samples, 0 to 8" });
        }
        if !whole(window, MAX_WINDOW) || window < 1.0 {
            return Err(CaptureTableError::Params { why: "window must be a whole number of samples, 1 to 1 000 000" });
        }
        Self::new(model, timing, delay as usize, window as usize, tol)
    }

    /// The parameters as stored (inverse of [`CaptureTable::from_params`]).
    pub fn to_params(&self) -> [f64; CAPTURE_PARAMS] {
        let m = self.model.params();
        let [[l1, h1], [l2, h2]] = m.bad;
        [
            m.dt,
            m.vmin,
            m.vmax,
            m.u_low,
            m.u_high,
            m.mode_a.beta,
            m.mode_a.gamma,
            m.mode_b.beta,
            m.mode_b.gamma,
            m.d_bar,
            l1,
            h1,
            l2,
            h2,
            match self.timing {
                Timing::Sampled => 0.0,
                Timing::Swept => 1.0,
            },
            self.delay as f64,
            self.window as f64,
            self.tolerance,
        ]
    }

    /// Whether `x` with `in_flight` (as many inputs as the table's delay) is in the table's
    /// capture set for `estimate`; a wrong number of inputs in flight, a non-finite
    /// coordinate or input, and the other states [`Intersection::in_pre_after`] answers
    /// inside are answered `true` (never optimistic).
    pub fn in_capture(&self, x: [f64; 4], in_flight: &[f64], estimate: Estimate) -> bool {
        in_flight.len() != self.delay || self.model.in_capture_after(x, in_flight, estimate, self.timing)
    }

    /// The exact, delay-aware override for this table (`initial`: the input in flight at the
    /// start, finite).
    pub fn exact_override(&self, initial: f64) -> Result<Override, CaptureTableError> {
        Override::new(self.model, self.timing, Rule::Exact, self.delay, initial).map_err(CaptureTableError::Model)
    }

    /// The table's mode estimator; `W` must be the window + 2.
    pub fn estimator<const W: usize>(&self) -> Result<ModeEstimator<W>, CaptureTableError> {
        if W != self.window.saturating_add(2) {
            return Err(CaptureTableError::Window { needs: self.window.saturating_add(2) });
        }
        Ok(ModeEstimator::new(self.tolerance))
    }
}
