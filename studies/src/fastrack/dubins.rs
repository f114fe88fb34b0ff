//! Closed-loop check of a Dubins tracking-error-bound table: the car tracks a point planner
//! with the runtime [`Tracker`], while the planner's velocity and the disturbance (one
//! adversary, as in the relative model) play either the table's worst case or random inputs.
//! Each run starts at a random relative state inside `{V <= teb + start_margin}` and records
//! the largest distance between car and planner over continuous time.
//!
//! Sampled-data loop: the tracker and the adversary choose their inputs every `period`
//! seconds and hold them; within a period the motion is integrated exactly (an arc at constant
//! turn rate plus a constant drift) and the distance is checked at `SUBSTEPS` points.

use super::{Adversary, START_TRIES, StudyConfig, StudyError, sample_start};
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::models::{DubinsCar, Model, dubins_arc};
use reachtab_runtime::tracker::Tracker;
use reachtab_runtime::{QueryError, Table};

/// Distance checks per control period.
pub const SUBSTEPS: usize = 8;

/// What a study measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StudyReport {
    /// Runs done.
    pub runs: usize,
    /// The table's bound.
    pub teb: f64,
    /// Largest distance between car and planner over all runs and times.
    pub max_tracking_error: f64,
    /// Largest `error - V(r0)` over all runs: how far a run went beyond the bound its own
    /// start promised (negative when every run stayed inside).
    pub max_excess: f64,
    /// Largest rise `V(r(t)) - V(r0)` at the control ticks: zero for the exact value under
    /// the optimal tracker; sampling and interpolation make it slightly positive.
    pub max_value_rise: f64,
    /// Largest `error(t) - V(r0)` over `t >= 1 s` (the start itself excluded, where the
    /// distance is at most `V(r0)` by construction).
    pub max_late_excess: f64,
    /// Largest `V(r0)` among the starts (at most `teb + start_margin`).
    pub max_start_value: f64,
    /// Runs whose relative state left the grid (the table then says nothing).
    pub left_grid: usize,
}

/// Runs the study on a Dubins tracking table.
pub fn run_study(table: &Table<'_>, cfg: &StudyConfig) -> Result<StudyReport, StudyError> {
    let tracker = Tracker::<3>::new(table)?;
    let Some(Model::DubinsCar(car)) = tracker.table().model().copied() else {
        return Err(StudyError::Table("the table's model is not dubins_car".into()));
    };
    let view = *tracker.table();
    let axes = table.axes();
    let teb = f64::from(tracker.teb());
    let mut report = StudyReport {
        runs: 0,
        teb,
        max_tracking_error: 0.0,
        max_excess: f64::NEG_INFINITY,
        max_value_rise: f64::NEG_INFINITY,
        max_late_excess: f64::NEG_INFINITY,
        max_start_value: 0.0,
        left_grid: 0,
    };
    let steps = (cfg.duration / cfg.period).round() as usize;
    for run in 0..cfg.runs {
        let mut rng = SplitMix64::for_stream(cfg.seed, run as u64);
        let level = (teb + cfg.start_margin) as f32;
        let Some((mut r, v0)) = sample_start(&view, axes, level, &mut rng) else {
            return Err(StudyError::NoStart { margin: cfg.start_margin, tries: START_TRIES });
        };
        report.max_start_value = report.max_start_value.max(f64::from(v0));
        let mut worst = f64::from(r[0]).hypot(f64::from(r[1]));
        let (mut late, mut rise) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut d = [0f32; 2];
        let mut hold = 0.0;
        let mut left = false;
        for step in 0..steps {
            let s = match tracker.control(&r) {
                Ok(s) => s,
                Err(QueryError::OutOfDomain { .. }) => {
                    left = true;
                    break;
                }
                Err(e) => return Err(e.into()),
            };
            rise = rise.max(f64::from(s.value - v0));
            let omega = s.control.as_slice().first().copied().unwrap_or(0.0);
            match cfg.adversary {
                Adversary::Optimal => {
                    let p = view.gradient(&r)?;
                    let w = view.optimal_disturbance_for(&r, &p)?;
                    d = [w.as_slice()[0], w.as_slice()[1]];
                }
                Adversary::Random => {
                    hold -= cfg.period;
                    if hold <= 0.0 {
                        let b = f64::from(car.max_disturbance);
                        d = [((2.0 * rng.next_f64() - 1.0) * b) as f32, ((2.0 * rng.next_f64() - 1.0) * b) as f32];
                        hold = -0.5 * (1.0 - rng.next_f64()).ln();
                    }
                }
            }
            let (x, e) = advance(&car, r, omega, d, cfg.period);
            worst = worst.max(e);
            if (step + 1) as f64 * cfg.period >= 1.0 {
                late = late.max(e);
            }
            r = x;
        }
        if left {
            report.left_grid += 1;
        }
        report.max_tracking_error = report.max_tracking_error.max(worst);
        report.max_excess = report.max_excess.max(worst - f64::from(v0));
        report.max_late_excess = report.max_late_excess.max(late - f64::from(v0));
        report.max_value_rise = report.max_value_rise.max(rise);
        report.runs += 1;
    }
    Ok(report)
}

/// Moves the relative state for `dt` at turn rate `omega` and drift `d` (exactly: an arc plus
/// a straight drift); returns the new state and the largest distance at the substeps.
fn advance(car: &DubinsCar<f32>, r: [f32; 3], omega: f32, d: [f32; 2], dt: f64) -> ([f32; 3], f64) {
    let (v, w) = (f64::from(car.speed), f64::from(omega));
    let (x0, y0, th0) = (f64::from(r[0]), f64::from(r[1]), f64::from(r[2]));
    let at = |t: f64| dubins_arc([x0, y0, th0], v, w, [f64::from(d[0]), f64::from(d[1])], t);
    let mut worst = 0f64;
    for k in 1..=SUBSTEPS {
        let [x, y, _] = at(dt * k as f64 / SUBSTEPS as f64);
        worst = worst.max(x.hypot(y));
    }
    let [x, y, th] = at(dt);
    ([x as f32, y as f32, th.rem_euclid(std::f64::consts::TAU) as f32], worst)
}
