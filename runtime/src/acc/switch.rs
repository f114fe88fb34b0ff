//! The emergency switch of the safe ACC: the nominal input (a jerk) is applied for the next
//! step only if it provably leaves the emergency profile available at the step's end and
//! keeps the gap at every instant of the step; otherwise the emergency profile runs (and
//! keeps running, from where it started, until a nominal input passes again).
//!
//! **The check** ([`check_step`]), from the measured gap `δ`, host speed and acceleration and
//! leader speed, for a jerk `j` held over `dt`:
//!
//! 1. The host's motion over the step is computed exactly: acceleration `a0 + j t` clamped to
//!    the host's `[a_min, a_max]`; the host never reverses (at rest it stays at rest while the
//!    acceleration is not positive).
//! 2. The leader is taken to brake at `lead_min_accel` from the step's start. Any leader whose
//!    acceleration stays at least that (braking at any instant of the step, or never) is at
//!    every time at or ahead of this one and at least as fast, and `d_safe` falls with the
//!    leader's speed; so this one is the worst case for both conditions below.
//! 3. Pass if the gap stays at least `margin` at every instant of the step (its minimum is at
//!    an end of a piece of the motion or where the speeds become equal, computed exactly:
//!    the speed difference is quadratic on each piece) and the gap at the step's end is at
//!    least `d_safe` of the host's and this leader's speeds there.
//!
//! **The guarantee.** If the gap is at least `d_safe` when the switch first runs, and the
//! host moves as commanded (the held jerk, or the emergency profile from its start), then
//! against every leader whose acceleration stays at least `lead_min_accel` and that never
//! reverses, the gap stays at least `margin` at every instant, between samples included: a
//! passed step ends with the gap at least `d_safe` (the emergency is available), and an
//! engaged emergency keeps the gap at least `margin` by the definition of `d_safe`. The paper
//! checks the gap at the sample times only, against a leader at constant speed over the step;
//! this check implies it. Not covered: measurement error, a host that does not follow its
//! command, and a leader that brakes harder than `lead_min_accel`.

use super::{AccError, SafeDistance, SafeDistanceTable};
// f64 math: libm through the trait when no crate links std, the inherent methods otherwise.
#[allow(unused_imports)]
use crate::models::Float;

/// A source of `d_safe` never below the exact value: the closed form itself, or a table's
/// worst-corner reading.
pub trait SafeDistanceSource {
    /// The closed form (parameters, profile, leader braking).
    fn model(&self) -> &SafeDistance;
    /// `d_safe` (m), at or above the exact value.
    fn d_safe_upper(&self, v_host: f64, v_lead: f64) -> Result<f64, AccError>;
}

impl SafeDistanceSource for SafeDistance {
    fn model(&self) -> &SafeDistance {
        self
    }
    fn d_safe_upper(&self, v_host: f64, v_lead: f64) -> Result<f64, AccError> {
        self.d_safe(v_host, v_lead)
    }
}

impl SafeDistanceSource for SafeDistanceTable<'_> {
    fn model(&self) -> &SafeDistance {
        SafeDistanceTable::model(self)
    }
    fn d_safe_upper(&self, v_host: f64, v_lead: f64) -> Result<f64, AccError> {
        self.upper(v_host, v_lead).map(f64::from)
    }
}

/// The host's acceleration limits and the step (m/s², s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLimits {
    /// Lowest acceleration (< 0).
    pub a_min: f64,
    /// Highest acceleration (> 0).
    pub a_max: f64,
    /// Step length (> 0, at most 10 s).
    pub dt: f64,
}

impl StepLimits {
    fn valid(&self) -> bool {
        let f = |v: f64| v.is_finite();
        f(self.a_min) && f(self.a_max) && self.a_min < 0.0 && self.a_max > 0.0 && self.dt > 0.0 && self.dt <= 10.0
    }
}

/// What a vehicle pair looks like at a tick (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Gap from the host's front to the leader's rear (m).
    pub gap: f64,
    /// Host speed (m/s, >= 0).
    pub v_host: f64,
    /// Host acceleration (m/s²).
    pub a_host: f64,
    /// Leader speed (m/s, >= 0).
    pub v_lead: f64,
}

/// The check's verdict and its figures (all finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepCheck {
    /// Whether the nominal input may be applied.
    pub pass: bool,
    /// Smallest gap over the step against the braking leader (m).
    pub min_gap: f64,
    /// Gap at the step's end against the braking leader (m).
    pub end_gap: f64,
    /// `d_safe` at the step's end (m).
    pub end_d_safe: f64,
    /// Host speed and acceleration at the step's end (m/s, m/s²).
    pub end_v_host: f64,
    /// Host acceleration at the step's end (m/s²).
    pub end_a_host: f64,
}

/// One piece of the host's motion over a step: from `t0` for `len`, position `s0 + v0 τ +
/// a0 τ²/2 + j τ³/6` (all zero when at rest).
#[derive(Clone, Copy, Debug, Default)]
struct Piece {
    t0: f64,
    len: f64,
    s0: f64,
    v0: f64,
    a0: f64,
    j: f64,
}

impl Piece {
    fn s(&self, tau: f64) -> f64 {
        self.s0 + tau * (self.v0 + tau * (0.5 * self.a0 + tau * self.j / 6.0))
    }
    fn v(&self, tau: f64) -> f64 {
        self.v0 + tau * (self.a0 + 0.5 * self.j * tau)
    }
}

/// The most pieces a step's motion has (ramp, rest, ramp again, saturated: at most 4).
const MAX_PIECES: usize = 6;

/// The host's motion over one step holding jerk `j` from `(v0, a0)`: its pieces and the
/// number used, or `None` if the inputs are not finite or it needs more pieces than exist.
fn host_pieces(v0: f64, a0: f64, j: f64, lim: &StepLimits) -> Option<([Piece; MAX_PIECES], usize)> {
    if !(v0.is_finite() && a0.is_finite() && j.is_finite() && v0 >= 0.0 && lim.valid()) {
        return None;
    }
    let mut out = [Piece::default(); MAX_PIECES];
    let (mut t, mut s, mut v, mut a) = (0.0, 0.0, v0, a0.clamp(lim.a_min, lim.a_max));
    for (k, slot) in out.iter_mut().enumerate() {
        let rem = lim.dt - t;
        if rem <= 0.0 {
            return Some((out, k));
        }
        // The jerk acts until the acceleration saturates.
        let jj = if (j > 0.0 && a >= lim.a_max) || (j < 0.0 && a <= lim.a_min) { 0.0 } else { j };
        let t_sat = if jj > 0.0 {
            (lim.a_max - a) / jj
        } else if jj < 0.0 {
            (lim.a_min - a) / jj
        } else {
            f64::INFINITY
        };
        let at_rest = v <= 0.0 && (a < 0.0 || (a == 0.0 && jj <= 0.0));
        // At rest until the acceleration turns positive.
        let go = if at_rest && jj > 0.0 { -a / jj } else { f64::INFINITY };
        let stop = if at_rest { f64::INFINITY } else { first_stop(v, a, jj) };
        let len = if at_rest { rem.min(go).min(t_sat) } else { rem.min(t_sat).min(stop) };
        let len = len.max(0.0);
        *slot = if at_rest {
            Piece { t0: t, len, s0: s, v0: 0.0, a0: 0.0, j: 0.0 }
        } else {
            Piece { t0: t, len, s0: s, v0: v, a0: a, j: jj }
        };
        s = slot.s(len);
        // A piece that ends at the stop lands exactly at rest (rounding could leave a speed
        // of 1e-17 whose next stop is 1e-18 s away, and the pieces would run out).
        v = if at_rest || len == stop { 0.0 } else { slot.v(len).max(0.0) };
        // Land exactly on a saturation or a restart (the next piece's test is then exact).
        a = if len == t_sat {
            if jj > 0.0 { lim.a_max } else { lim.a_min }
        } else if len == go {
            0.0
        } else {
            (a + jj * len).clamp(lim.a_min, lim.a_max)
        };
        t += len;
    }
    (t >= lim.dt).then_some((out, MAX_PIECES))
}

/// The first time `τ > 0` at which `v + a τ + j τ²/2` falls to 0 (the host stops), or
/// infinity.
fn first_stop(v: f64, a: f64, j: f64) -> f64 {
    let mut best = f64::INFINITY;
    for r in roots(v, a, 0.5 * j).into_iter().flatten() {
        // A stop: the speed is falling there (or touching zero from above).
        let falling = a + j * r <= 0.0;
        if r > 0.0 && falling && r < best {
            best = r;
        }
    }
    best
}

/// Real roots of `c0 + c1 x + c2 x²` (numerically stable form), up to two.
fn roots(c0: f64, c1: f64, c2: f64) -> [Option<f64>; 2] {
    if c2 == 0.0 {
        return if c1 == 0.0 { [None, None] } else { [Some(-c0 / c1), None] };
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc < 0.0 {
        return [None, None];
    }
    let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
    if q == 0.0 {
        return [Some(0.0), None];
    }
    [Some(q / c2), Some(c0 / q)]
}

/// Whether holding `jerk` (m/s³) for the step keeps the emergency available and the gap at
/// least `margin` throughout, against every leader braking no harder than `lead_min_accel`
/// (module docs). A non-finite or negative input, invalid limits, or a host speed at the
/// step's end beyond the source's range are errors (the switch then brakes).
pub fn check_step<S: SafeDistanceSource + ?Sized>(
    src: &S,
    obs: &Observation,
    jerk: f64,
    lim: &StepLimits,
) -> Result<StepCheck, AccError> {
    let m = src.model();
    let p = m.params();
    let b_l = -p.lead_min_accel;
    if !(obs.gap.is_finite() && obs.v_lead.is_finite() && obs.v_lead >= 0.0) {
        return Err(AccError::Speed);
    }
    let (pieces, used) = host_pieces(obs.v_host, obs.a_host, jerk, lim).ok_or(AccError::Speed)?;
    let pieces = pieces.get(..used).unwrap_or(&[]);
    let lead = |t: f64| m.lead_motion(obs.v_lead, t);
    let t_lead = obs.v_lead / b_l;
    let mut min_gap = obs.gap;
    let mut gap_at = |piece: &Piece, tau: f64| {
        let g = obs.gap + lead(piece.t0 + tau).s - piece.s(tau);
        if g < min_gap || g.is_nan() {
            min_gap = g;
        }
    };
    for piece in pieces {
        gap_at(piece, piece.len);
        // Where the speeds become equal while both move: w(τ) = v_host(τ) - v_lead(t0 + τ).
        let moving = piece.v0 != 0.0 || piece.a0 != 0.0 || piece.j != 0.0;
        if moving && piece.t0 < t_lead {
            let v_l0 = obs.v_lead - b_l * piece.t0;
            let until = piece.len.min(t_lead - piece.t0);
            for r in roots(piece.v0 - v_l0, piece.a0 + b_l, 0.5 * piece.j).into_iter().flatten() {
                if r > 0.0 && r < until {
                    gap_at(piece, r);
                }
            }
            if until < piece.len {
                gap_at(piece, until);
            }
        }
    }
    let last = pieces.last().ok_or(AccError::Speed)?;
    let rest = last.v0 == 0.0 && last.a0 == 0.0 && last.j == 0.0;
    let end_v = if rest { 0.0 } else { last.v(last.len).max(0.0) };
    let end_a = (obs.a_host.clamp(lim.a_min, lim.a_max) + jerk * lim.dt).clamp(lim.a_min, lim.a_max);
    let l_end = lead(lim.dt);
    let end_gap = obs.gap + l_end.s - last.s(last.len);
    let d = src.d_safe_upper(end_v, l_end.v)?;
    if !(min_gap.is_finite() && end_gap.is_finite()) {
        return Err(AccError::Speed);
    }
    Ok(StepCheck {
        pass: min_gap >= p.margin && end_gap >= d,
        min_gap,
        end_gap,
        end_d_safe: d,
        end_v_host: end_v,
        end_a_host: end_a,
    })
}

/// The paper's check, for comparison (not safe between samples, nor against a leader that
/// brakes within the step): the leader at constant speed over the step, the gap compared with
/// `d_safe` at the step's end only. `min_gap` reports the end gap.
pub fn check_step_paper<S: SafeDistanceSource + ?Sized>(
    src: &S,
    obs: &Observation,
    jerk: f64,
    lim: &StepLimits,
) -> Result<StepCheck, AccError> {
    if !(obs.gap.is_finite() && obs.v_lead.is_finite() && obs.v_lead >= 0.0) {
        return Err(AccError::Speed);
    }
    let (ds, v, a) = hold_jerk(obs.v_host, obs.a_host, jerk, lim).ok_or(AccError::Speed)?;
    let end_gap = obs.gap + obs.v_lead * lim.dt - ds;
    let d = src.d_safe_upper(v, obs.v_lead)?;
    if !end_gap.is_finite() {
        return Err(AccError::Speed);
    }
    Ok(StepCheck { pass: end_gap >= d, min_gap: end_gap, end_gap, end_d_safe: d, end_v_host: v, end_a_host: a })
}

/// Which check a [`Switch`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// [`check_step`]: the whole step, the leader braking at any instant (the default).
    Exact,
    /// [`check_step_paper`]: the paper's, for comparison.
    Paper,
}

/// The host's motion over a step (m, m/s, m/s²) holding `jerk` from `(v0, a0)`, exactly as
/// [`check_step`] computes it (for simulations that must move the host as the check assumed):
/// `(displacement, speed, acceleration)` at the step's end, or `None` for invalid inputs.
pub fn hold_jerk(v0: f64, a0: f64, jerk: f64, lim: &StepLimits) -> Option<(f64, f64, f64)> {
    let (pieces, used) = host_pieces(v0, a0, jerk, lim)?;
    let last = pieces.get(..used)?.last()?;
    let rest = last.v0 == 0.0 && last.a0 == 0.0 && last.j == 0.0;
    let v = if rest { 0.0 } else { last.v(last.len).max(0.0) };
    let a = (a0.clamp(lim.a_min, lim.a_max) + jerk * lim.dt).clamp(lim.a_min, lim.a_max);
    Some((last.s(last.len), v, a))
}

/// The host's position (m) at time `t` in `[0, dt]` of a step holding `jerk` from `(v0,
/// a0)`, as [`check_step`] computes it.
pub fn hold_jerk_at(v0: f64, a0: f64, jerk: f64, lim: &StepLimits, t: f64) -> Option<f64> {
    let (pieces, used) = host_pieces(v0, a0, jerk, lim)?;
    position_in(pieces.get(..used)?, t)
}

/// The host's positions (m) at `path.len()` evenly spaced instants of the step, `0` to `dt`
/// (`dt i / (len - 1)`), holding `jerk` from `(v0, a0)`, as [`hold_jerk_at`] gives each;
/// the motion is computed once. `None` for invalid inputs or fewer than two instants.
pub fn hold_jerk_path(v0: f64, a0: f64, jerk: f64, lim: &StepLimits, path: &mut [f64]) -> Option<()> {
    let (pieces, used) = host_pieces(v0, a0, jerk, lim)?;
    let pieces = pieces.get(..used)?;
    let last = path.len().checked_sub(1).filter(|&n| n > 0)?;
    for (i, p) in path.iter_mut().enumerate() {
        *p = position_in(pieces, lim.dt * i as f64 / last as f64)?;
    }
    Some(())
}

/// Position at time `t` of a step's motion (the piece holding `t`, or the last).
fn position_in(pieces: &[Piece], t: f64) -> Option<f64> {
    let piece = pieces.iter().find(|p| t <= p.t0 + p.len).or(pieces.last())?;
    Some(piece.s((t - piece.t0).clamp(0.0, piece.len)))
}

/// What the switch commands for the next step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Hold the nominal jerk (m/s³).
    Nominal(f64),
    /// Follow the emergency trajectory ([`SafeDistance::profile_accel`]) from `since` seconds
    /// after its engagement, for the step.
    Emergency {
        /// Seconds since the emergency engaged.
        since: f64,
    },
}

/// The emergency switch: [`check_step`] each tick, the emergency profile kept from its
/// engagement while no nominal input passes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switch {
    limits: StepLimits,
    rule: Rule,
    since: Option<f64>,
}

impl Switch {
    /// A switch for the host's limits and step, with [`check_step`].
    pub fn new(limits: StepLimits) -> Result<Self, AccError> {
        Self::with_rule(limits, Rule::Exact)
    }

    /// A switch with the given check.
    pub fn with_rule(limits: StepLimits, rule: Rule) -> Result<Self, AccError> {
        if !limits.valid() {
            return Err(AccError::Param { name: "limits", why: "need a_min < 0 < a_max and 0 < dt <= 10 s" });
        }
        Ok(Self { limits, rule, since: None })
    }

    /// The limits.
    pub fn limits(&self) -> &StepLimits {
        &self.limits
    }

    /// Whether the emergency profile is engaged.
    pub fn engaged(&self) -> bool {
        self.since.is_some()
    }

    /// Decides the next step from the observation and the nominal jerk, with the check's
    /// figures (an error, such as a non-finite measurement, engages the emergency).
    pub fn decide<S: SafeDistanceSource + ?Sized>(
        &mut self,
        src: &S,
        obs: &Observation,
        nominal_jerk: f64,
    ) -> (Command, Result<StepCheck, AccError>) {
        let c = match self.rule {
            Rule::Exact => check_step(src, obs, nominal_jerk, &self.limits),
            Rule::Paper => check_step_paper(src, obs, nominal_jerk, &self.limits),
        };
        if matches!(c, Ok(StepCheck { pass: true, .. })) {
            self.since = None;
            return (Command::Nominal(nominal_jerk), c);
        }
        let since = self.since.unwrap_or(0.0);
        self.since = Some(since + self.limits.dt);
        (Command::Emergency { since }, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_are_roots() {
        for (c0, c1, c2) in [(1.0, -3.0, 2.0), (-4.0, 0.0, 1.0), (2.0, 3.0, 0.0), (0.0, 1.0, -1.0)] {
            for r in roots(c0, c1, c2).into_iter().flatten() {
                assert!((c0 + c1 * r + c2 * r * r).abs() < 1e-12, "{c0} {c1} {c2}: {r}");
            }
        }
        assert_eq!(roots(1.0, 0.0, 1.0), [None, None]);
    }
}
