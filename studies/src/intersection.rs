//! The closed-loop study of the intersection (Verma & Del Vecchio, Sec. V): vehicle 1 drives
//! at a nominal speed under the override of [`reachtab_runtime::capture`], vehicle 2's driver picks a
//! mode at the decision point and accelerates inside its band, the mode estimator narrows
//! `{A, B}` from vehicle 2's sampled positions. Collisions are counted in continuous time: the
//! sampled model moves each vehicle at its step's speed, so within a step each position is
//! linear in time, and a collision is an instant at which both are in their bad intervals.

use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::capture::ModeEstimator;
use reachtab_runtime::capture::{Estimate, Intersection, Override, Rule, Timing};

/// The paper's estimator window N = 20 accelerations, so 22 positions.
pub const WINDOW_POSITIONS: usize = 22;

/// How vehicle 2's driver accelerates, always inside the band of the mode picked at the
/// decision point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Driver {
    /// One of the kinds below per trial, uniformly.
    Mix,
    /// A constant acceleration drawn uniformly in the band.
    Constant,
    /// One edge of the band, held.
    Edge,
    /// Between the band's edges, switching at random samples (probability 0.1 each).
    Switching,
    /// Each sample the edge that brings vehicle 2 into the area when vehicle 1 gets there
    /// (accelerate if it would arrive later than vehicle 1 at their current speeds, brake if
    /// earlier): a driver trying to collide.
    Adversarial,
}

impl Driver {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Driver::Mix => "mix",
            Driver::Constant => "constant",
            Driver::Edge => "edge",
            Driver::Switching => "switching",
            Driver::Adversarial => "adversarial",
        }
    }
}

/// Settings of a study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StudyConfig {
    /// The intersection.
    pub model: Intersection,
    /// Timing of the sets the override uses.
    pub timing: Timing,
    /// The override's rule.
    pub rule: Rule,
    /// Samples between deciding an input and applying it.
    pub delay: usize,
    /// Trials.
    pub trials: usize,
    /// Seed of the starts and drivers.
    pub seed: u64,
    /// Vehicle 1's nominal speed (mm/s): the nominal input is `(v_nom - v1) / dT`, clamped.
    pub nominal_speed: f64,
    /// Vehicle 2's drivers.
    pub driver: Driver,
    /// The estimator's band tolerance (mm/s²).
    pub tolerance: f64,
}

impl StudyConfig {
    /// The paper's setting: vehicle 1 at 500 mm/s, no delay, the certain swept sets.
    pub fn paper(trials: usize, seed: u64) -> Self {
        Self {
            model: Intersection::paper(),
            timing: Timing::Swept,
            rule: Rule::Exact,
            delay: 0,
            trials,
            seed,
            nominal_speed: 500.0,
            driver: Driver::Mix,
            tolerance: 1e-6,
        }
    }
}

/// What a study measured (Table I of the paper, plus what it does not count).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Report {
    /// Trials run.
    pub trials: usize,
    /// Trials in which the vehicles overlapped in the conflict area at some instant.
    pub collisions: usize,
    /// Trials in which they were in the bad set at a sample (the paper's count).
    pub sample_collisions: usize,
    /// Trials whose state (with the inputs in flight) entered the capture set of the
    /// override's timing and delay for the current estimate.
    pub capture_entries: usize,
    /// Overrides: maximal runs of consecutive overridden samples, over all trials.
    pub overrides: usize,
    /// Samples overridden, over all trials.
    pub override_samples: usize,
    /// Trials with at least one override (the paper's collision-avoidance instances).
    pub trials_overridden: usize,
    /// Trials whose estimate ended `{A}`.
    pub estimated_a: usize,
    /// Trials whose estimate ended `{B}`.
    pub estimated_b: usize,
    /// Trials whose estimate stayed `{A, B}`.
    pub estimated_ab: usize,
    /// Trials whose estimate ruled out the driver's true mode.
    pub wrong_estimates: usize,
    /// Trials whose estimator flagged a fault.
    pub faults: usize,
    /// Samples simulated.
    pub samples: usize,
    /// Closest approach: the smallest, over trials, of the largest distance either vehicle
    /// is outside its bad interval at an instant (mm; negative: an overlap that deep).
    pub min_clearance: f64,
}

/// One trial, for pictures: the states at the samples, the estimate and whether the override
/// acted there.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// `(p1, v1, p2, v2)` at each sample.
    pub states: Vec<[f64; 4]>,
    /// The estimate used at each sample.
    pub estimates: Vec<Estimate>,
    /// Whether the override replaced the nominal input there.
    pub overridden: Vec<bool>,
    /// The inputs in flight there (the first `delay`).
    pub in_flight: Vec<[f64; reachtab_runtime::capture::MAX_DELAY]>,
    /// The driver's true mode.
    pub mode: Estimate,
    /// Whether the trial collided (continuous time).
    pub collided: bool,
    /// `(p1, p2)` at the first instant of overlap.
    pub collision: Option<[f64; 2]>,
}

/// Why a study cannot run.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyError(pub String);

impl std::fmt::Display for StudyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StudyError {}

/// The largest delay the starts are screened for, so that studies with delays 0 to 3 run the
/// same trials.
const SCREEN_DELAY: usize = 3;

/// A trial's start: vehicle 2 at the decision point, 1 to 2.5 m before the area at 350 to
/// 900 mm/s; vehicle 1 at its nominal speed, placed to arrive within 2 s of vehicle 2 (most
/// trials are conflicts), outside every swept capture set with 0 to 3 nominal inputs in
/// flight and the widest estimate.
fn start(cfg: &StudyConfig, rng: &mut SplitMix64) -> [f64; 4] {
    let m = &cfg.model;
    let mid = |b: [f64; 2]| 0.5 * (b[0] + b[1]);
    let nominal = |v1: f64| ((cfg.nominal_speed - v1) / m.dt()).clamp(m.u_low(), m.u_high());
    let [bad1, bad2] = m.bad();
    loop {
        let p2 = bad2[0] - 1000.0 - 1500.0 * rng.next_f64();
        let v2 = (350.0 + 550.0 * rng.next_f64()).clamp(m.vmin(), m.vmax());
        let v1 = cfg.nominal_speed.clamp(m.vmin(), m.vmax());
        let t2 = (mid(bad2) - p2) / v2;
        let p1 = mid(bad1) - v1 * (t2 + 4.0 * rng.next_f64() - 2.0);
        if p1 > bad1[0] - 200.0 {
            continue;
        }
        let x = [p1, v1, p2, v2];
        let flight = [nominal(v1); reachtab_runtime::capture::MAX_DELAY];
        let screen = SCREEN_DELAY.max(cfg.delay);
        if (0..=screen).all(|d| !m.in_capture_after(x, &flight[..d], Estimate::AB, Timing::Swept)) {
            return x;
        }
    }
}

/// The interval of times in `[0, dt]` at which `p + t v` is in `[lo, hi]` (`v > 0`).
fn inside_times(p: f64, v: f64, lo: f64, hi: f64, dt: f64) -> Option<(f64, f64)> {
    let (a, b) = (((lo - p) / v).max(0.0), ((hi - p) / v).min(dt));
    (a <= b).then_some((a, b))
}

/// The smallest, over the step from `x` (each vehicle at its speed), of the larger of the two
/// vehicles' distances outside their bad intervals (negative: both inside, that deep). Each
/// distance `max(lo - p(t), p(t) - hi)` is the larger of two lines in `t`, so their maximum is
/// convex and piecewise linear: its minimum over the step is at an end of the step or where
/// two of the four lines cross.
fn step_clearance(m: &Intersection, x: [f64; 4]) -> f64 {
    let [p1, v1, p2, v2] = x;
    let [[lo1, hi1], [lo2, hi2]] = m.bad();
    // Lines a + b t.
    let lines = [(lo1 - p1, -v1), (p1 - hi1, v1), (lo2 - p2, -v2), (p2 - hi2, v2)];
    let f = |t: f64| lines.iter().map(|&(a, b)| a + b * t).fold(f64::NEG_INFINITY, f64::max);
    let mut best = f(0.0).min(f(m.dt()));
    for (i, &(a0, b0)) in lines.iter().enumerate() {
        for &(a1, b1) in &lines[i + 1..] {
            if b0 != b1 {
                let t = (a1 - a0) / (b0 - b1);
                if (0.0..=m.dt()).contains(&t) {
                    best = best.min(f(t));
                }
            }
        }
    }
    best
}

/// Runs one trial; `trace` collects the picture's data.
fn trial(cfg: &StudyConfig, i: usize, report: &mut Report, mut trace: Option<&mut Trace>) -> Result<(), StudyError> {
    let m = &cfg.model;
    let mut rng = SplitMix64::for_stream(cfg.seed, i as u64);
    let x0 = start(cfg, &mut rng);
    let truth = if rng.next_f64() < 0.5 { Estimate::A } else { Estimate::B };
    let band = m.band(truth);
    let driver = match cfg.driver {
        Driver::Mix => [Driver::Constant, Driver::Edge, Driver::Switching, Driver::Adversarial]
            [((rng.next_f64() * 4.0) as usize).min(3)],
        d => d,
    };
    let mut edge_hi = rng.next_f64() < 0.5;
    let constant = band[0] + (band[1] - band[0]) * rng.next_f64();
    let nominal = |v1: f64| ((cfg.nominal_speed - v1) / m.dt()).clamp(m.u_low(), m.u_high());
    let mut ov = Override::new(*m, cfg.timing, cfg.rule, cfg.delay, nominal(x0[1]))
        .map_err(|e| StudyError(format!("override: {e}")))?;
    let mut est = ModeEstimator::<WINDOW_POSITIONS>::new(cfg.tolerance);
    let [mut p1, mut v1, mut p2, mut v2] = x0;
    let (mut collided, mut sample_hit, mut entered, mut was_over, mut any_over) = (false, false, false, false, false);
    let mut clearance = f64::INFINITY;
    let mut first_overlap = None;
    let mut samples = 0usize;
    let [[lo1, hi1], [lo2, hi2]] = m.bad();
    // Until both are through (or 60 s): the estimator sees its window in every trial.
    while (p1 <= hi1 || p2 <= hi2) && samples < 600 {
        let x = [p1, v1, p2, v2];
        let e = est.push(m, p2);
        if ov.in_capture(x, e) {
            entered = true;
        }
        let mut flight_before = [0.0; reachtab_runtime::capture::MAX_DELAY];
        for (dst, src) in flight_before.iter_mut().zip(ov.in_flight()) {
            *dst = *src;
        }
        let d = ov.decide(x, e, nominal(v1));
        if d.overridden {
            report.override_samples += 1;
            if !was_over {
                report.overrides += 1;
            }
            any_over = true;
        }
        was_over = d.overridden;
        let a2 = match driver {
            Driver::Constant => constant,
            Driver::Edge => {
                if edge_hi {
                    band[1]
                } else {
                    band[0]
                }
            }
            Driver::Switching => {
                if rng.next_f64() < 0.1 {
                    edge_hi = !edge_hi;
                }
                if edge_hi { band[1] } else { band[0] }
            }
            Driver::Adversarial | Driver::Mix => {
                let t1 = (0.5 * (lo1 + hi1) - p1) / v1;
                let t2 = (0.5 * (lo2 + hi2) - p2) / v2;
                if t2 > t1 { band[1] } else { band[0] }
            }
        };
        if let Some(t) = trace.as_deref_mut() {
            t.states.push(x);
            t.estimates.push(e);
            t.overridden.push(d.overridden);
            let mut f = [0.0; reachtab_runtime::capture::MAX_DELAY];
            for (dst, src) in f.iter_mut().zip(flight_before.iter()) {
                *dst = *src;
            }
            t.in_flight.push(f);
        }
        // Collision in continuous time over this step, and at the sample.
        if m.is_bad(p1, p2) {
            sample_hit = true;
        }
        if let (Some(a), Some(b)) = (inside_times(p1, v1, lo1, hi1, m.dt()), inside_times(p2, v2, lo2, hi2, m.dt()))
            && a.0.max(b.0) <= a.1.min(b.1)
        {
            if !collided {
                let t = a.0.max(b.0);
                first_overlap = Some([p1 + t * v1, p2 + t * v2]);
            }
            collided = true;
        }
        clearance = clearance.min(step_clearance(m, [p1, v1, p2, v2]));
        (p1, v1) = m.step(p1, v1, d.applied);
        (p2, v2) = m.step(p2, v2, a2);
        samples += 1;
    }
    let final_estimate = est.estimate();
    report.trials += 1;
    report.samples += samples;
    report.collisions += usize::from(collided);
    report.sample_collisions += usize::from(sample_hit);
    report.capture_entries += usize::from(entered);
    report.trials_overridden += usize::from(any_over);
    report.faults += usize::from(est.fault());
    match final_estimate {
        Estimate::A => report.estimated_a += 1,
        Estimate::B => report.estimated_b += 1,
        Estimate::AB => report.estimated_ab += 1,
    }
    report.wrong_estimates += usize::from(final_estimate != Estimate::AB && final_estimate != truth);
    report.min_clearance = report.min_clearance.min(clearance);
    if let Some(t) = trace {
        t.mode = truth;
        t.collided = collided;
        t.collision = first_overlap;
    }
    Ok(())
}

/// Runs the study.
pub fn run_study(cfg: &StudyConfig) -> Result<Report, StudyError> {
    check(cfg)?;
    let mut report = Report { min_clearance: f64::INFINITY, ..Report::default() };
    for i in 0..cfg.trials {
        trial(cfg, i, &mut report, None)?;
    }
    Ok(report)
}

fn check(cfg: &StudyConfig) -> Result<(), StudyError> {
    let m = &cfg.model;
    if cfg.delay > reachtab_runtime::capture::MAX_DELAY {
        return Err(StudyError(format!("delay {}: at most {}", cfg.delay, reachtab_runtime::capture::MAX_DELAY)));
    }
    if !(cfg.nominal_speed.is_finite() && (m.vmin()..=m.vmax()).contains(&cfg.nominal_speed)) {
        return Err(StudyError(format!("nominal speed {} outside [{}, {}]", cfg.nominal_speed, m.vmin(), m.vmax())));
    }
    if !(cfg.tolerance.is_finite() && cfg.tolerance >= 0.0) {
        return Err(StudyError("estimator tolerance must be finite and >= 0".into()));
    }
    Ok(())
}

/// Runs trial `i` alone and returns its trace.
pub fn trace_trial(cfg: &StudyConfig, i: usize) -> Result<Trace, StudyError> {
    check(cfg)?;
    let mut report = Report { min_clearance: f64::INFINITY, ..Report::default() };
    let mut t = Trace {
        states: vec![],
        estimates: vec![],
        overridden: vec![],
        in_flight: vec![],
        mode: Estimate::AB,
        collided: false,
        collision: None,
    };
    trial(cfg, i, &mut report, Some(&mut t))?;
    Ok(t)
}
