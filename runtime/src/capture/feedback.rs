//! The least-restrictive override of vehicle 1, exact or by the paper's K-step prediction.

use super::{Estimate, Intersection, IntersectionError, Timing};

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
