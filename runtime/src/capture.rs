//! Hidden-mode capture sets at an intersection (Verma & Del Vecchio): the exact, sample-time
//! computation of the paper. No allocation and no table lookup: the sequences are advanced from
//! the state itself, at most `(hi - p) / (dT vmin) + 1` steps per vehicle (72 from 2 m before
//! the area with the paper's numbers), so membership is exact at every state, not only at
//! grid nodes. (The estimator, the override map and the tables that record these parameters
//! build on it: issue #6.)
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

/// One mode's acceleration model `a2 = β + γ d`, `|d| <= d̄`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    /// Mean acceleration β (mm/s²).
    pub beta: f64,
    /// Gain γ on the bounded deviation.
    pub gamma: f64,
}

/// Parameters of the intersection (units mm, s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intersection {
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

impl Intersection {
    /// The paper's experiment (and issue #6's numbers): βA = 350.5, βB = -282.7, γA = 139.6,
    /// γB = 106.6, d̄ = 3, speeds in [350, 1100] mm/s, dT = 0.1 s, u in [-400, 400] mm/s²,
    /// bad set [0, 500]² mm.
    pub fn paper() -> Self {
        Self {
            dt: 0.1,
            vmin: 350.0,
            vmax: 1100.0,
            u_low: -400.0,
            u_high: 400.0,
            mode_a: Mode { beta: 350.5, gamma: 139.6 },
            mode_b: Mode { beta: -282.7, gamma: 106.6 },
            d_bar: 3.0,
            bad: [[0.0, 500.0], [0.0, 500.0]],
        }
    }

    /// Checks the parameters: finite, `dt > 0`, `0 < vmin < vmax`, `uL < uH`, `d̄ >= 0`,
    /// `γ >= 0`, non-empty bad intervals.
    pub fn validate(&self) -> Result<(), IntersectionError> {
        let bad = |name: &'static str, why: &'static str| Err(IntersectionError::Param { name, why });
        let all = [
            self.dt,
            self.vmin,
            self.vmax,
            self.u_low,
            self.u_high,
            self.mode_a.beta,
            self.mode_a.gamma,
            self.mode_b.beta,
            self.mode_b.gamma,
            self.d_bar,
            self.bad[0][0],
            self.bad[0][1],
            self.bad[1][0],
            self.bad[1][1],
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return bad("intersection", "every parameter must be finite");
        }
        if self.dt <= 0.0 {
            return bad("dt", "must be positive");
        }
        if !(self.vmin > 0.0 && self.vmin < self.vmax) {
            return bad("vmin", "need 0 < vmin < vmax (a positive vmin is what bounds the search over steps)");
        }
        if self.u_low >= self.u_high {
            return bad("u_low", "need u_low < u_high");
        }
        if self.d_bar < 0.0 || self.mode_a.gamma < 0.0 || self.mode_b.gamma < 0.0 {
            return bad("d_bar", "d_bar and both gammas must be non-negative");
        }
        if self.bad.iter().any(|b| b[0] >= b[1]) {
            return bad("bad", "each bad interval needs lo < hi");
        }
        Ok(())
    }

    /// Vehicle 2's acceleration band for an estimate.
    pub fn band(&self, e: Estimate) -> [f64; 2] {
        let of = |m: Mode| [m.beta - m.gamma * self.d_bar, m.beta + m.gamma * self.d_bar];
        let (a, b) = (of(self.mode_a), of(self.mode_b));
        match e {
            Estimate::A => a,
            Estimate::B => b,
            Estimate::AB => [a[0].min(b[0]), a[1].max(b[1])],
        }
    }

    /// One sampled step of a vehicle: `(p, v)` to `(p + dT v, clamp(v + dT a))`.
    pub fn step(&self, p: f64, v: f64, a: f64) -> (f64, f64) {
        (p + self.dt * v, (v + self.dt * a).clamp(self.vmin, self.vmax))
    }

    /// Whether `x = (p1, v1, p2, v2)` is in `Pre(q̂, Bad)_u`: vehicle 1 holding `u`, vehicle 2
    /// anywhere in the band of `estimate`, they can be in the bad set at the same sample.
    ///
    /// Speeds are meant to lie in `[vmin, vmax]`; one outside is used for the first step and
    /// clamped after it, as the update does. A state with a non-finite coordinate is answered
    /// `true` (never optimistic).
    pub fn in_pre(&self, x: [f64; 4], u: f64, estimate: Estimate) -> bool {
        if x.iter().any(|c| !c.is_finite()) || !u.is_finite() {
            return true;
        }
        let [amin, amax] = self.band(estimate);
        let [[lo1, hi1], [lo2, hi2]] = self.bad;
        let [p1, v1_0, p2, v2_0] = x;
        // Displacements S^k of vehicle 1 (at u) and of vehicle 2 (at its band's ends).
        let (mut s1, mut v1) = (0.0, v1_0);
        let (mut s2lo, mut w_lo) = (0.0, v2_0);
        let (mut s2hi, mut w_hi) = (0.0, v2_0);
        loop {
            // U1^k = hi1 - S1^k < p1 or U2^k = hi2 - S2^k(amin) < p2: no later step can meet.
            if hi1 - s1 < p1 || hi2 - s2lo < p2 {
                return false;
            }
            let one = lo1 - s1 <= p1;
            let two = lo2 - s2hi <= p2;
            if one && two {
                return true;
            }
            (s1, v1) = self.step(s1, v1, u);
            (s2lo, w_lo) = self.step(s2lo, w_lo, amin);
            (s2hi, w_hi) = self.step(s2hi, w_hi, amax);
        }
    }

    /// Whether `x` is in the capture set `C(q̂) = Pre_uL ∩ Pre_uH`.
    pub fn in_capture(&self, x: [f64; 4], estimate: Estimate) -> bool {
        self.in_pre(x, self.u_low, estimate) && self.in_pre(x, self.u_high, estimate)
    }

    /// Whether `(p1, p2)` is in the bad set.
    pub fn is_bad(&self, p1: f64, p2: f64) -> bool {
        let [[lo1, hi1], [lo2, hi2]] = self.bad;
        lo1 <= p1 && p1 <= hi1 && lo2 <= p2 && p2 <= hi2
    }
}

/// The mode estimator: the mean measured acceleration over the last `W - 2` samples (from the
/// last `W` positions after the decision point, by second differences), and the modes it
/// rules out (`|β̂ - βq| > γq d̄ + tolerance`). The estimate starts at `{A, B}` and narrows to
/// `{A}` or `{B}` when exactly one mode stays consistent; the narrowed estimate is kept (the
/// driver does not change mode after the decision point). Evidence against every mode, or
/// against the narrowed one, sets [`ModeEstimator::fault`] and leaves the estimate as it is
/// (the capture sets of a wider estimate contain the narrower ones, so staying is safe).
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
    /// accounts for). `W` must be at least 3.
    pub const fn new(tolerance: f64) -> Self {
        Self { positions: [0.0; W], len: 0, head: 0, estimate: Estimate::AB, fault: false, tolerance }
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        self.estimate
    }

    /// Whether the samples contradicted every mode, or the narrowed one.
    pub fn fault(&self) -> bool {
        self.fault
    }

    /// The position `k` samples back from the newest (`k < len`).
    fn back(&self, k: usize) -> f64 {
        let i = (self.head + W - 1 - k) % W;
        self.positions.get(i).copied().unwrap_or(f64::NAN)
    }

    /// The mean measured acceleration over the window, once the buffer is full.
    pub fn mean_accel(&self, m: &Intersection) -> Option<f64> {
        if W < 3 || self.len < W {
            return None;
        }
        // Σ (p[k+1] - 2 p[k] + p[k-1]) over the window telescopes to the last minus the first
        // position difference.
        let last = self.back(0) - self.back(1);
        let first = self.back(W - 2) - self.back(W - 1);
        Some((last - first) / (m.dt * m.dt * (W - 2) as f64))
    }

    /// Records the next position sample of vehicle 2 (one per `dT`, after the decision
    /// point) and returns the estimate.
    pub fn push(&mut self, m: &Intersection, position: f64) -> Estimate {
        if let Some(slot) = self.positions.get_mut(self.head) {
            *slot = position;
        }
        self.head = (self.head + 1) % W.max(1);
        self.len = (self.len + 1).min(W);
        let Some(beta) = self.mean_accel(m) else {
            return self.estimate;
        };
        let fits = |q: Mode| (beta - q.beta).abs() <= q.gamma * m.d_bar + self.tolerance;
        let (a, b) = (fits(m.mode_a), fits(m.mode_b));
        match (self.estimate, a, b) {
            (Estimate::AB, true, false) => self.estimate = Estimate::A,
            (Estimate::AB, false, true) => self.estimate = Estimate::B,
            (Estimate::AB, false, false) | (Estimate::A, false, _) | (Estimate::B, _, false) => self.fault = true,
            _ => {}
        }
        self.estimate
    }
}
