//! Closed-loop check of a 5D-car tracking table (`dynamic_car_relative`): in world
//! coordinates, a Dubins planner drives at its constant speed and turns as the adversary
//! says, and the car follows it with the runtime [`DynamicCarTracker`] (which maps the two
//! poses into the planner's frame, the table's coordinates). The adversary (the planner's turn
//! rate and the disturbances on the car) plays the table's worst case or random inputs.
//!
//! Sampled-data loop: tracker and adversary choose every `period` seconds and hold; the world
//! dynamics of both vehicles are integrated by RK4 in [`SUBSTEPS`] substeps per period, and
//! the distance and the car's envelope (speed and turn-rate limits) are checked at each.

use super::{Adversary, START_TRIES, StudyConfig, StudyError, sample_start};
use reachtab_precompute::ode::rk4_step;
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::models::{DynamicCarRelative, Model};
use reachtab_runtime::tracker::{DynamicCarTracker, Tracker};
use reachtab_runtime::{QueryError, Table};

/// RK4 substeps per control period.
pub const SUBSTEPS: usize = 8;

/// What a car study measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarReport {
    /// Runs done.
    pub runs: usize,
    /// The table's bound.
    pub teb: f64,
    /// Largest distance between car and planner over all runs and substeps.
    pub max_tracking_error: f64,
    /// Largest `error - V(r0)` over all runs (negative when every run kept its promise).
    pub max_excess: f64,
    /// Largest rise `V(r(t)) - V(r0)` at the control ticks.
    pub max_value_rise: f64,
    /// Largest `V(r0)` among the starts.
    pub max_start_value: f64,
    /// Largest speed outside the envelope `[min_speed, max_speed]` (m/s; 0 inside).
    pub max_speed_excess: f64,
    /// Largest turn rate beyond `max_turn_rate` (rad/s; 0 inside).
    pub max_turn_excess: f64,
    /// Runs whose relative state left the grid.
    pub left_grid: usize,
}

/// The car's speed and turn-rate limits the table was solved with (its scalars).
fn envelope(table: &Table<'_>) -> Option<(f64, f64, f64)> {
    Some((
        table.scalar("envelope_lo_speed")?,
        table.scalar("envelope_hi_speed")?,
        table.scalar("envelope_hi_turn_rate")?,
    ))
}

/// The table's worst case at the pair: the planner's turn rate and the disturbances on the
/// car (position in the planner's frame, then dv, dω), bang-bang from the gradient.
pub(crate) fn worst_case(
    view: &reachtab_runtime::ValueTable<'_, 5>,
    car: &[f32; 5],
    planner: &[f32; 3],
) -> Result<(f64, [f64; 4]), QueryError> {
    let rel = DynamicCarTracker::relative(car, planner);
    let g = view.gradient(&rel)?;
    let o = view.optimal_disturbance_for(&rel, &g)?;
    let o = o.as_slice();
    let at = |k: usize| f64::from(o.get(k).copied().unwrap_or(0.0));
    Ok((at(0), [at(1), at(2), at(3), at(4)]))
}

/// Random disturbances on the car, uniform in their box (position, position, dv, dω), and
/// how long to hold them (exponential, mean 0.5 s).
pub(crate) fn random_disturbance(m: &DynamicCarRelative<f64>, rng: &mut SplitMix64) -> ([f64; 4], f64) {
    let mut draw = |b: f64| (2.0 * rng.next_f64() - 1.0) * b;
    let d = [
        draw(m.max_position_disturbance),
        draw(m.max_position_disturbance),
        draw(m.max_accel_disturbance),
        draw(m.max_angular_disturbance),
    ];
    (d, -0.5 * (1.0 - rng.next_f64()).ln())
}

/// Moves car and planner (one 8-state system) through one control period in [`SUBSTEPS`] RK4
/// steps of `h`, inputs `(u, w, d)` held, calling `each` after every substep.
pub(crate) fn advance_pair(
    m: &DynamicCarRelative<f64>,
    (c, p): (&mut [f64; 5], &mut [f64; 3]),
    (u, w, d): ([f64; 2], f64, [f64; 4]),
    h: f64,
    mut each: impl FnMut(&[f64; 5], &[f64; 3]),
) {
    for _ in 0..SUBSTEPS {
        let both: [f64; 8] = std::array::from_fn(|i| if i < 5 { c[i] } else { p[i - 5] });
        let next = rk4_step(&both, h, |s| {
            let (fc, fp) = m.world_rates(&[s[0], s[1], s[2], s[3], s[4]], &[s[5], s[6], s[7]], u, w, d);
            std::array::from_fn(|i| if i < 5 { fc[i] } else { fp[i - 5] })
        });
        *c = [next[0], next[1], next[2], next[3], next[4]];
        *p = [next[5], next[6], next[7]];
        each(c, p);
    }
}

/// How far above the value it started at a closed-loop run of the study may end, in position
/// cells of the table's grid (its interpolation error): both `simulate fastrack --open-space`
/// and the shipped tables' tests allow this much. The shipped 5D tables stay below their start
/// values (docs/fastrack.md, "The 5D car").
pub const MAX_EXCESS_CELLS: f64 = 0.25;

/// Runs the study on a `dynamic_car_relative` tracking table.
pub fn run_car_study(table: &Table<'_>, cfg: &StudyConfig) -> Result<CarReport, StudyError> {
    let tracker = DynamicCarTracker::new(Tracker::<5>::new(table)?)?;
    let Some(Model::DynamicCarRelative(m32)) = tracker.tracker().table().model().copied() else {
        return Err(StudyError::Table("the table's model is not dynamic_car_relative".into()));
    };
    let (vmin, vmax, wmax) = envelope(table).ok_or_else(|| {
        StudyError::Table("the table lacks envelope_lo_speed/envelope_hi_speed/envelope_hi_turn_rate".into())
    })?;
    let m = DynamicCarRelative::<f64>::from_params(&m32.to_params())
        .map_err(|e| StudyError::Table(format!("model parameters: {e}")))?;
    let view = *tracker.tracker().table();
    let axes = table.axes();
    let teb = f64::from(tracker.tracker().teb());
    let mut rep = CarReport {
        runs: 0,
        teb,
        max_tracking_error: 0.0,
        max_excess: f64::NEG_INFINITY,
        max_value_rise: f64::NEG_INFINITY,
        max_start_value: 0.0,
        max_speed_excess: 0.0,
        max_turn_excess: 0.0,
        left_grid: 0,
    };
    let steps = (cfg.duration / cfg.period).round() as usize;
    let h = cfg.period / SUBSTEPS as f64;
    for run in 0..cfg.runs {
        let mut rng = SplitMix64::for_stream(cfg.seed, run as u64);
        let level = (teb + cfg.start_margin) as f32;
        let Some((r0, v0)) = sample_start(&view, axes, level, &mut rng) else {
            return Err(StudyError::NoStart { margin: cfg.start_margin, tries: START_TRIES });
        };
        rep.max_start_value = rep.max_start_value.max(f64::from(v0));
        // The planner anywhere, heading anywhere; the car at r0 in its frame.
        let mut p = [10.0 * rng.next_f64(), 10.0 * rng.next_f64(), std::f64::consts::TAU * rng.next_f64()];
        let (s, co) = p[2].sin_cos();
        let r = r0.map(f64::from);
        let mut c = [p[0] + co * r[0] - s * r[1], p[1] + s * r[0] + co * r[1], p[2] + r[2], r[3], r[4]];
        let mut worst = r[0].hypot(r[1]);
        let mut rise = f64::NEG_INFINITY;
        let (mut w, mut d, mut hold) = (0.0, [0.0; 4], 0.0);
        for _ in 0..steps {
            let c32 = c.map(|x| x as f32);
            let p32 = p.map(|x| x as f32);
            let step = match tracker.control(&c32, &p32) {
                Ok(s) => s,
                Err(QueryError::OutOfDomain { .. }) => {
                    rep.left_grid += 1;
                    break;
                }
                Err(e) => return Err(e.into()),
            };
            rise = rise.max(f64::from(step.value - v0));
            let u = [f64::from(step.control.as_slice()[0]), f64::from(step.control.as_slice()[1])];
            match cfg.adversary {
                Adversary::Optimal => (w, d) = worst_case(&view, &c32, &p32)?,
                Adversary::Random => {
                    hold -= cfg.period;
                    if hold <= 0.0 {
                        w = (2.0 * rng.next_f64() - 1.0) * m.planner_max_turn_rate;
                        (d, hold) = random_disturbance(&m, &mut rng);
                    }
                }
            }
            advance_pair(&m, (&mut c, &mut p), (u, w, d), h, |c, p| {
                worst = worst.max((c[0] - p[0]).hypot(c[1] - p[1]));
                rep.max_speed_excess = rep.max_speed_excess.max(c[3] - vmax).max(vmin - c[3]);
                rep.max_turn_excess = rep.max_turn_excess.max(c[4].abs() - wmax);
            });
        }
        rep.max_tracking_error = rep.max_tracking_error.max(worst);
        rep.max_excess = rep.max_excess.max(worst - f64::from(v0));
        rep.max_value_rise = rep.max_value_rise.max(rise);
        rep.runs += 1;
    }
    Ok(rep)
}
