//! Safe-distance adaptive cruise control (Magdici & Althoff, IFAC 2017): the safe distance in
//! closed form, the table that stores it ([`SafeDistanceTable`]) and the emergency switch
//! ([`switch`]). No allocation, no table needed for the closed form.
//!
//! A host vehicle follows a leader on one lane; both only move forward. From now (`t = 0`):
//!
//! - the **leader** brakes at `lead_min_accel` (`-b_L`) until it stands still: the worst a
//!   leader whose acceleration is at least `-b_L` can do, at every time;
//! - the **host** may still accelerate at `host_max_accel` (`A >= 0`) for `reaction_time`
//!   (`ρ`), then brakes with its emergency profile until it stands still:
//!   - full: `host_min_accel` (`-b_H`) at once;
//!   - mixed: `a(τ) = 1 - c^τ` (`τ` from the end of the reaction) until it reaches `-b_H` at
//!     `τ_H = ln(1 + b_H) / ln c`, then `-b_H`. Its jerk is `-ln(c) c^τ`: gentle at first,
//!     largest (`ln(c) (1 + b_H)`) just before full braking.
//!
//! With `D(t) = s_host(t) - s_lead(t)` (how much of the gap the motion uses up),
//!
//! ```text
//! d_safe(v_host, v_lead) = margin + max(0, sup_{t >= 0} D(t))
//! ```
//!
//! is the smallest gap (front of host to rear of leader) from which the host, starting its
//! emergency profile now, keeps at least `margin` to every leader whose acceleration stays at
//! least `-b_L`: such a leader is never behind the fully braking one.
//!
//! **The closed form.** `D' = v_host - v_lead` is continuous, so the supremum is at `t = 0`
//! (`D = 0`), at the end (both at rest), or where the speeds become equal with the host
//! getting slower than the leader. Between the profile's breakpoints (end of the reaction,
//! start of full braking, either vehicle's stop) the speed difference is
//!
//! - increasing during the reaction (`A + b_L > 0`): no such crossing;
//! - concave in the exponential phase while the leader brakes, largest where the host's
//!   deceleration equals `b_L` (`τ* = ln(1 + b_L) / ln c`): at most one crossing, on the
//!   decreasing side; this is the paper's Lambert-W point, solved here by Newton's method from
//!   the right end of the piece, which for a concave decreasing function approaches the root
//!   monotonically from the right (at most [`MAX_NEWTON`] iterations, with the remaining
//!   error bounded and added, see `exp_crossing`);
//! - linear with slope `b_L - b_H` in full braking while the leader brakes: an explicit root
//!   when `b_H > b_L`;
//! - never decreasing through zero once either vehicle is at rest.
//!
//! `D` is evaluated at `t = 0`, at every breakpoint, at the crossings and at the end; the
//! largest is the supremum. [`SafeDistance::worst`] says which case gave it ([`Case`]).
//!
//! **Monotone in both speeds.** The host's speed at every time is `max(0, v_host + φ(t))`
//! with `φ` fixed by the profile, so its position at every time never falls when `v_host`
//! rises; the leader's likewise in `v_lead`. So `D(t)` rises with `v_host` and falls with
//! `v_lead` at every `t`, and so does `d_safe`: over a cell `[h0, h1] x [l0, l1]` of speeds,
//! `d_safe <= d_safe(h1, l0)`, the cell's worst corner. [`SafeDistanceTable`] reads that
//! corner, so a query between nodes is never below the exact value.

pub mod switch;
mod table;

pub use table::{ACC_PARAMS, SafeDistanceTable, SafeDistanceTableError, f32_up};

// f64 math: libm through the trait when no crate links std, the inherent methods otherwise.
#[allow(unused_imports)]
use crate::models::Float;

/// The most Newton iterations of a root search (host standstill, equal speeds); each roughly
/// doubles the correct digits once close, so 64 leave only the bounded rest, added.
pub const MAX_NEWTON: usize = 64;

/// The largest speed (m/s) a query accepts; beyond it the answer is an error.
pub const MAX_SPEED: f64 = 1000.0;

/// The host's emergency profile after its reaction time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Profile {
    /// `host_min_accel` at once.
    Full,
    /// `1 - c^τ` until `host_min_accel`, then `host_min_accel`.
    Mixed {
        /// `c > 1`, the exponential's base (1/s in the exponent: `c^τ` with `τ` in seconds).
        base: f64,
    },
}

impl Profile {
    /// `"full"` or `"mixed"`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::Mixed { .. } => "mixed",
        }
    }
}

/// The parameters of a safe distance, in SI units (m, s, m/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafeDistanceParams {
    /// The leader's braking (< 0, m/s²).
    pub lead_min_accel: f64,
    /// The host's full braking (< 0, m/s²).
    pub host_min_accel: f64,
    /// The host's acceleration during its reaction time (>= 0, m/s²).
    pub host_max_accel: f64,
    /// Time (>= 0, s) before the emergency profile acts.
    pub reaction_time: f64,
    /// Gap kept at the closest approach (>= 0, m).
    pub margin: f64,
    /// The host's emergency profile.
    pub profile: Profile,
}

/// Why parameters or speeds are refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccError {
    /// A parameter is out of range.
    Param {
        /// Its name.
        name: &'static str,
        /// The rule it breaks.
        why: &'static str,
    },
    /// A speed is NaN, infinite, negative or above [`MAX_SPEED`].
    Speed,
    /// The host's speed is above the table's range (no conservative value exists there).
    OutOfDomain,
}

impl core::fmt::Display for AccError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Param { name, why } => write!(f, "{name}: {why}"),
            Self::Speed => write!(f, "a speed must be finite, >= 0 and <= {MAX_SPEED} m/s"),
            Self::OutOfDomain => write!(f, "the host's speed is above the table's range"),
        }
    }
}

impl core::error::Error for AccError {}

/// The host's phase at a time of its emergency trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Within the reaction time (accelerating at `host_max_accel`).
    Reaction,
    /// The mixed profile's exponential part.
    Exponential,
    /// Full braking.
    Full,
    /// At rest.
    Stopped,
}

impl Phase {
    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Reaction => "reaction",
            Self::Exponential => "exponential",
            Self::Full => "full",
            Self::Stopped => "stopped",
        }
    }
}

/// Where the closest approach happens (the paper's Table 1 cases, told apart by what decides
/// the supremum).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Case {
    /// The host never gets closer than now: `d_safe = margin`.
    Apart,
    /// Closest with both at rest; the host comes to rest in the given phase (the paper's
    /// cases (b) full and (c) exponential).
    Standstill(Phase),
    /// Closest while both move, at equal speeds, the leader braking and the host in the given
    /// phase (the paper's (a) full and (d) exponential, its Lambert-W point).
    EqualSpeeds(Phase),
}

impl Case {
    /// A short name (`apart`, `standstill_full`, `equal_speeds_exponential`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Apart => "apart",
            Self::Standstill(Phase::Exponential) => "standstill_exponential",
            Self::Standstill(Phase::Full) => "standstill_full",
            Self::Standstill(_) => "standstill",
            Self::EqualSpeeds(Phase::Exponential) => "equal_speeds_exponential",
            Self::EqualSpeeds(Phase::Full) => "equal_speeds_full",
            Self::EqualSpeeds(_) => "equal_speeds",
        }
    }
}

/// The safe distance at one pair of speeds and how it arises.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Worst {
    /// `d_safe` (m).
    pub d_safe: f64,
    /// Time (s) of the closest approach (0 when [`Case::Apart`]).
    pub time: f64,
    /// Which case decides it.
    pub case: Case,
}

/// A vehicle's position, speed and acceleration at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Position (m) since `t = 0`.
    pub s: f64,
    /// Speed (m/s).
    pub v: f64,
    /// Acceleration (m/s²).
    pub a: f64,
}

/// Checked safe-distance parameters and the closed form ([`SafeDistance::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafeDistance {
    p: SafeDistanceParams,
    b_l: f64,
    b_h: f64,
    /// `ln c` (0 with the full profile).
    ln_c: f64,
    /// Duration of the exponential part (0 with the full profile).
    tau_h: f64,
    /// `exp_dv(tau_h)`, `exp_ds(tau_h)`: what the whole exponential part does to a speed
    /// and a position (0 with the full profile).
    dv_h: f64,
    ds_h: f64,
    /// `τ* = ln(1 + b_L) / ln c` and `exp_dv(τ*)` (0 with the full profile).
    tau_star: f64,
    dv_star: f64,
}

/// The host's emergency trajectory from one speed: its breakpoints.
#[derive(Clone, Copy, Debug)]
struct Host {
    v0: f64,
    /// Speed and position at the end of the reaction.
    v1: f64,
    s1: f64,
    /// Time the exponential part ends (full braking starts, or the host stops in it).
    t_f: f64,
    /// Speed and position at `t_f`.
    v2: f64,
    s2: f64,
    /// Whether the host stopped within the exponential part (then `t_f` is its stop).
    stopped_in_exp: bool,
    /// Time and position at rest.
    t_stop: f64,
    s_stop: f64,
}

impl SafeDistance {
    /// Checks the parameters: braking decelerations in `(0, 100]` m/s², `host_max_accel` in
    /// `[0, 100]`, `reaction_time` in `[0, 10]` s, `margin` in `[0, 1000]` m, the mixed
    /// profile's base `c` in `[1.001, 1000]` (its exponential part lasts at most about 4600 s
    /// and its largest jerk is `ln(c) (1 + b_H)`).
    pub fn new(p: SafeDistanceParams) -> Result<Self, AccError> {
        let within = |v: f64, lo: f64, hi: f64| v.is_finite() && v >= lo && v <= hi;
        let param = |name, why| Err(AccError::Param { name, why });
        if !(within(-p.lead_min_accel, 0.0, 100.0) && p.lead_min_accel < 0.0) {
            return param("lead_min_accel", "must be in [-100, 0) m/s²");
        }
        if !(within(-p.host_min_accel, 0.0, 100.0) && p.host_min_accel < 0.0) {
            return param("host_min_accel", "must be in [-100, 0) m/s²");
        }
        if !within(p.host_max_accel, 0.0, 100.0) {
            return param("host_max_accel", "must be in [0, 100] m/s²");
        }
        if !within(p.reaction_time, 0.0, 10.0) {
            return param("reaction_time", "must be in [0, 10] s");
        }
        if !within(p.margin, 0.0, 1000.0) {
            return param("margin", "must be in [0, 1000] m");
        }
        let b_h = -p.host_min_accel;
        let (ln_c, tau_h) = match p.profile {
            Profile::Full => (0.0, 0.0),
            Profile::Mixed { base } => {
                if !within(base, 1.001, 1000.0) {
                    return param("exp_base", "must be in [1.001, 1000]");
                }
                let l = base.ln();
                (l, (1.0 + b_h).ln() / l)
            }
        };
        let b_l = -p.lead_min_accel;
        let mut sd = Self { p, b_l, b_h, ln_c, tau_h, dv_h: 0.0, ds_h: 0.0, tau_star: 0.0, dv_star: 0.0 };
        if ln_c > 0.0 {
            sd.dv_h = sd.exp_dv(tau_h);
            sd.ds_h = sd.exp_ds(tau_h);
            sd.tau_star = (1.0 + b_l).ln() / ln_c;
            sd.dv_star = sd.exp_dv(sd.tau_star);
        }
        Ok(sd)
    }

    /// The parameters.
    pub fn params(&self) -> &SafeDistanceParams {
        &self.p
    }

    /// Duration (s) of the mixed profile's exponential part, `ln(1 + b_H) / ln c` (0 when
    /// full).
    pub fn exponential_duration(&self) -> f64 {
        self.tau_h
    }

    /// The largest jerk magnitude (m/s³) of the profile's smooth part: `ln(c) (1 + b_H)`
    /// just before full braking (0 when full: its jerk is a step at engagement).
    pub fn peak_jerk(&self) -> f64 {
        self.ln_c * (1.0 + self.b_h)
    }

    /// `d_safe` (m) for the speeds (m/s).
    pub fn d_safe(&self, v_host: f64, v_lead: f64) -> Result<f64, AccError> {
        self.worst(v_host, v_lead).map(|w| w.d_safe)
    }

    /// `d_safe` (m) with the time and the case of the closest approach.
    pub fn worst(&self, v_host: f64, v_lead: f64) -> Result<Worst, AccError> {
        let ok = |v: f64| v.is_finite() && (0.0..=MAX_SPEED).contains(&v);
        if !(ok(v_host) && ok(v_lead)) {
            return Err(AccError::Speed);
        }
        let h = self.host(v_host);
        let t_lead = v_lead / self.b_l;
        let d = |t: f64| self.host_at(&h, t).s - self.lead_at(v_lead, t).s;
        // The supremum's candidates: (D, time, case); start with t = 0 and the end.
        let mut best = (0.0, 0.0, Case::Apart);
        let mut consider = |dv: f64, t: f64, case: Case| {
            if dv > best.0 {
                best = (dv, t, case);
            }
        };
        let end = h.t_stop.max(t_lead);
        let rest = if h.stopped_in_exp { Phase::Exponential } else { Phase::Full };
        consider(h.s_stop - v_lead * v_lead / (2.0 * self.b_l), end, Case::Standstill(rest));
        // The breakpoints (never above the supremum; they catch a crossing on a boundary).
        for t in [self.p.reaction_time, h.t_f, t_lead, h.t_stop] {
            if t < end {
                let case = match self.phase_at(&h, t) {
                    Phase::Stopped => Case::Standstill(rest),
                    phase => Case::EqualSpeeds(phase),
                };
                consider(d(t), t, case);
            }
        }
        // The exponential part while the leader brakes.
        let rho = self.p.reaction_time;
        if self.tau_h > 0.0 && t_lead > rho {
            let tau_end = (h.t_f - rho).min(t_lead - rho);
            if let Some((t, bound)) = self.exp_crossing(&h, v_lead, tau_end) {
                consider(d(t) + bound, t, Case::EqualSpeeds(Phase::Exponential));
            }
        }
        // Full braking while the leader brakes: w(t) = v2 - b_H (t - t_f) - (v_L - b_L t).
        if !h.stopped_in_exp && self.b_h > self.b_l {
            let t_end = h.t_stop.min(t_lead);
            let w0 = h.v2 - (v_lead - self.b_l * h.t_f);
            let w1 = (h.v2 - self.b_h * (t_end - h.t_f)) - (v_lead - self.b_l * t_end);
            if h.t_f < t_end && w0 >= 0.0 && w1 < 0.0 {
                let t = (h.t_f + w0 / (self.b_h - self.b_l)).min(t_end);
                consider(d(t), t, Case::EqualSpeeds(Phase::Full));
            }
        }
        let (dmax, time, case) = best;
        Ok(Worst { d_safe: self.p.margin + dmax, time, case })
    }

    /// The host's emergency trajectory from `v_host` (m/s) at time `t` (s) after engagement:
    /// reaction, profile, rest.
    pub fn host_motion(&self, v_host: f64, t: f64) -> Motion {
        self.host_at(&self.host(v_host.max(0.0)), t.max(0.0))
    }

    /// The host's emergency acceleration (m/s²) at time `t` after engagement, while it moves.
    pub fn profile_accel(&self, t: f64) -> f64 {
        let rho = self.p.reaction_time;
        if t < rho {
            self.p.host_max_accel
        } else if t - rho < self.tau_h {
            -(self.ln_c * (t - rho)).exp_m1()
        } else {
            -self.b_h
        }
    }

    /// The braking leader from `v_lead` (m/s) at time `t` (s).
    pub fn lead_motion(&self, v_lead: f64, t: f64) -> Motion {
        self.lead_at(v_lead.max(0.0), t.max(0.0))
    }

    /// The host's stopping distance (m) and time (s) along its emergency trajectory.
    pub fn host_stop(&self, v_host: f64) -> (f64, f64) {
        let h = self.host(v_host.max(0.0));
        (h.s_stop, h.t_stop)
    }

    fn lead_at(&self, v: f64, t: f64) -> Motion {
        let t_stop = v / self.b_l;
        if t >= t_stop {
            Motion { s: v * v / (2.0 * self.b_l), v: 0.0, a: 0.0 }
        } else {
            Motion { s: v * t - 0.5 * self.b_l * t * t, v: v - self.b_l * t, a: -self.b_l }
        }
    }

    /// Speed gained by the exponential part after `tau`: `tau - (c^tau - 1) / ln c`.
    fn exp_dv(&self, tau: f64) -> f64 {
        tau - (self.ln_c * tau).exp_m1() / self.ln_c
    }

    /// Distance gained beyond `v1 tau` by the exponential part after `tau`:
    /// `tau²/2 - (c^tau - 1 - tau ln c) / ln² c`.
    fn exp_ds(&self, tau: f64) -> f64 {
        let x = self.ln_c * tau;
        0.5 * tau * tau - (x.exp_m1() - x) / (self.ln_c * self.ln_c)
    }

    fn host(&self, v0: f64) -> Host {
        let (rho, a) = (self.p.reaction_time, self.p.host_max_accel);
        let v1 = v0 + a * rho;
        let s1 = v0 * rho + 0.5 * a * rho * rho;
        let mut h = Host { v0, v1, s1, t_f: rho, v2: v1, s2: s1, stopped_in_exp: false, t_stop: 0.0, s_stop: 0.0 };
        if self.tau_h > 0.0 {
            let v_end = v1 + self.dv_h;
            if v_end > 0.0 {
                h.t_f = rho + self.tau_h;
                h.v2 = v_end;
                h.s2 = s1 + v1 * self.tau_h + self.ds_h;
            } else {
                // Stops within the exponential part: v(τ) = v1 + exp_dv(τ) is concave and
                // decreasing, so Newton from τ_H stays right of the root and approaches it.
                let mut tau = self.tau_h;
                let mut v = v_end;
                if v1 > 0.0 {
                    for _ in 0..MAX_NEWTON {
                        let slope = -(self.ln_c * tau).exp_m1();
                        if slope >= 0.0 {
                            break;
                        }
                        let next = tau - v / slope;
                        if next >= tau || next.is_nan() {
                            break;
                        }
                        tau = next;
                        v = v1 + self.exp_dv(tau);
                        if v >= 0.0 {
                            break;
                        }
                    }
                } else {
                    tau = 0.0;
                    v = 0.0;
                }
                // Right of the root the formula's position runs backward at speed |v| <= |v(τ)|:
                // adding |v(τ)| τ bounds what the iteration left.
                h.t_f = rho + tau;
                h.v2 = 0.0;
                h.s2 = s1 + v1 * tau + self.exp_ds(tau) + v.abs() * tau;
                h.stopped_in_exp = true;
                h.t_stop = h.t_f;
                h.s_stop = h.s2;
                return h;
            }
        }
        h.t_stop = h.t_f + h.v2 / self.b_h;
        h.s_stop = h.s2 + h.v2 * h.v2 / (2.0 * self.b_h);
        h
    }

    fn host_at(&self, h: &Host, t: f64) -> Motion {
        let rho = self.p.reaction_time;
        if t >= h.t_stop {
            return Motion { s: h.s_stop, v: 0.0, a: 0.0 };
        }
        if t < rho {
            let a = self.p.host_max_accel;
            return Motion { s: h.v0 * t + 0.5 * a * t * t, v: h.v0 + a * t, a };
        }
        if t < h.t_f {
            let tau = t - rho;
            return Motion {
                s: h.s1 + h.v1 * tau + self.exp_ds(tau),
                v: (h.v1 + self.exp_dv(tau)).max(0.0),
                a: -(self.ln_c * tau).exp_m1(),
            };
        }
        let u = t - h.t_f;
        Motion { s: h.s2 + h.v2 * u - 0.5 * self.b_h * u * u, v: (h.v2 - self.b_h * u).max(0.0), a: -self.b_h }
    }

    fn phase_at(&self, h: &Host, t: f64) -> Phase {
        if t >= h.t_stop {
            Phase::Stopped
        } else if t < self.p.reaction_time {
            Phase::Reaction
        } else if t < h.t_f {
            Phase::Exponential
        } else {
            Phase::Full
        }
    }

    /// The time where the speeds become equal in the exponential part (`τ` in `[0, tau_end]`
    /// after the reaction) with the host getting slower, and a bound on what the iteration
    /// left of `D` there; `None` if there is no such crossing.
    ///
    /// `w(τ) = v1 + exp_dv(τ) - (v_L - b_L (ρ + τ))` is concave, largest at `τ*`. If `w >= 0`
    /// there and `w(tau_end) < 0`, Newton from `tau_end` stays right of the root `r` and
    /// approaches it; at the iterate `x`, `D(r) - D(x) = ∫ -w` over `[r, x]` with `|w| <=
    /// |w(x)|` there (w decreasing), so `D(r) <= D(x) + |w(x)| (x - τ*)`.
    fn exp_crossing(&self, h: &Host, v_lead: f64, tau_end: f64) -> Option<(f64, f64)> {
        let rho = self.p.reaction_time;
        let w = |tau: f64| h.v1 + self.exp_dv(tau) - (v_lead - self.b_l * (rho + tau));
        let star = self.tau_star.clamp(0.0, tau_end.max(0.0));
        let w_star =
            if star == self.tau_star { h.v1 + self.dv_star - (v_lead - self.b_l * (rho + star)) } else { w(star) };
        if !(w_star >= 0.0 && w(tau_end) < 0.0) {
            return None;
        }
        let mut x = tau_end;
        let mut wx = w(x);
        for _ in 0..MAX_NEWTON {
            let slope = self.b_l - (self.ln_c * x).exp_m1();
            if slope >= 0.0 || slope.is_nan() {
                break;
            }
            let next = x - wx / slope;
            if next >= x || next < star || next.is_nan() {
                break;
            }
            x = next;
            wx = w(x);
            if wx >= 0.0 {
                break;
            }
        }
        Some((rho + x, wx.abs() * (x - star)))
    }
}

/// `margin + max(0, max over the steps of s_host - s_lead)`, stepping both vehicles with step
/// `h` (s) from the speeds (m/s): the host's profile written out from the parameters, each
/// step's acceleration taken at its midpoint and a stop within a step landed exactly; the
/// leader braking exactly. An independent check of the closed form's case analysis (it
/// shares nothing with it but the parameters), used by `solve` and the tests; at most
/// `10⁴ s / h` steps.
/// Speeds as [`SafeDistance::d_safe`] takes them; a step in `[1e-6, 1]` s.
pub fn simulate(sd: &SafeDistance, v_host: f64, v_lead: f64, h: f64) -> Result<f64, AccError> {
    let p = sd.params();
    let fine = |v: f64| v.is_finite() && (0.0..=MAX_SPEED).contains(&v);
    if !(fine(v_host) && fine(v_lead)) {
        return Err(AccError::Speed);
    }
    if !(1e-6..=1.0).contains(&h) {
        return Err(AccError::Param { name: "h", why: "the step must be in [1e-6, 1] s" });
    }
    let (b_l, b_h) = (-p.lead_min_accel, -p.host_min_accel);
    let accel = |t: f64| {
        if t < p.reaction_time {
            p.host_max_accel
        } else {
            match p.profile {
                Profile::Full => -b_h,
                Profile::Mixed { base } => (1.0 - base.powf(t - p.reaction_time)).max(-b_h),
            }
        }
    };
    let (mut sh, mut vh, mut sl, mut vl, mut t) = (0.0f64, v_host, 0.0f64, v_lead, 0.0f64);
    let mut worst = 0.0f64;
    // Ends when both are at rest after the reaction; bounded by the slowest possible stop.
    let limit = p.reaction_time + (v_host + p.host_max_accel * p.reaction_time) / b_h + 10_000.0;
    while (vh > 0.0 || vl > 0.0 || t < p.reaction_time) && t < limit {
        let a = accel(t + 0.5 * h);
        if vh > 0.0 || a > 0.0 {
            if vh + a * h <= 0.0 {
                sh += vh * vh / (2.0 * -a);
                vh = 0.0;
            } else {
                sh += vh * h + 0.5 * a * h * h;
                vh += a * h;
            }
        }
        if vl > 0.0 {
            if vl - b_l * h <= 0.0 {
                sl += vl * vl / (2.0 * b_l);
                vl = 0.0;
            } else {
                sl += vl * h - 0.5 * b_l * h * h;
                vl -= b_l * h;
            }
        }
        t += h;
        worst = worst.max(sh - sl);
    }
    Ok(p.margin + worst)
}
