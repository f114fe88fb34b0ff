//! Planning with the bound: a Dubins car follows a point planner through a 2D world of box
//! obstacles. The planner runs A* on a lattice over the obstacles it has sensed, inflated by
//! the level the tracker keeps (per axis: a box inflation, which contains the TEB set since
//! |r_i| <= V), shortcuts the lattice path, follows it at its speed bound, and replans every
//! second and whenever a newly sensed obstacle blocks its path. The car applies the runtime
//! [`Tracker`]'s control; a disturbance on its position rates (when the table was solved with
//! one) is the table's worst case or random. Collisions are counted in continuous time against
//! the true (uninflated) obstacles and the world's walls.

use crate::fastrack::{START_TRIES, sample_start};
use crate::world::{Disturbance, PointPlanner, RunTrace, World, WorldConfig, WorldError, WorldReport, summary};
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::models::{Model, dubins_arc};
use reachtab_runtime::tracker::Tracker;
use reachtab_runtime::{QueryError, Table};

impl Default for WorldConfig<2> {
    fn default() -> Self {
        Self {
            runs: 100,
            seed: 1,
            disturbance: Disturbance::Optimal,
            obstacles: 8,
            size: [24.0, 16.0],
            sensing: 5.0,
            lattice: 0.2,
            replan_every: 1.0,
            period: 0.01,
            max_time: 200.0,
            margin: 0.05,
        }
    }
}

/// Runs a planning study; `trace` receives run `trace_run` if given.
pub fn run_worlds(
    table: &Table<'_>,
    cfg: &WorldConfig,
    mut trace: Option<(usize, &mut RunTrace)>,
) -> Result<WorldReport, WorldError> {
    let base = Tracker::<3>::new(table).map_err(|e| WorldError::Table(e.to_string()))?;
    let level = base.teb() + cfg.margin as f32;
    let tracker = base.with_level(level).map_err(|e| WorldError::Table(e.to_string()))?;
    let Some(Model::DubinsCar(car)) = tracker.table().model().copied() else {
        return Err(WorldError::Table("the table's model is not dubins_car".into()));
    };
    let scalar = |n: &str| table.scalar(n).unwrap_or(0.0);
    let planner_speed = [scalar("planner_speed_x"), scalar("planner_speed_y")];
    let dist = [scalar("disturbance_x"), scalar("disturbance_y")];
    if planner_speed.iter().any(|s| *s <= 0.0) {
        return Err(WorldError::Table("the table records no positive planner speed (planner_speed_x/_y)".into()));
    }
    let view = *tracker.table();
    let axes = table.axes();
    let inflate = [f64::from(level), f64::from(level)];
    let mut report = WorldReport { teb: f64::from(base.teb()), level: f64::from(level), ..WorldReport::default() };
    let mut replan_ms = Vec::new();
    let mut goal_times = Vec::new();
    for run in 0..cfg.runs {
        let mut rng = SplitMix64::for_stream(cfg.seed, run as u64);
        let clearance = f64::from(level) + 0.5;
        let Some(world) = World::random(
            cfg.seed.wrapping_mul(1_000_003).wrapping_add(run as u64),
            cfg.obstacles,
            cfg.size,
            [clearance; 2],
        ) else {
            return Err(WorldError::NoWorld { size: cfg.size.to_vec(), obstacles: cfg.obstacles, clearance });
        };
        // The car starts inside {V <= level} relative to the planner's start.
        let Some((r0, _)) = sample_start(&view, axes, level, &mut rng) else {
            return Err(WorldError::Table(format!(
                "no relative state with V <= {level} in {} draws: raise --margin",
                START_TRIES
            )));
        };
        let mut p = world.start;
        let mut c = [p[0] + f64::from(r0[0]), p[1] + f64::from(r0[1]), f64::from(r0[2])];
        let mut planner =
            PointPlanner::new(&world, inflate, (cfg.lattice, cfg.sensing, cfg.replan_every), p, &mut replan_ms);
        let (mut d, mut hold) = ([0f64; 2], 0.0f64);
        let mut worst = (c[0] - p[0]).hypot(c[1] - p[1]);
        let mut collided = None;
        let mut reached = None;
        let mut left = false;
        let steps = (cfg.max_time / cfg.period).round() as usize;
        let record = trace.as_ref().is_some_and(|(k, _)| *k == run);
        let mut tr = RunTrace { world: record.then(|| world.clone()), ..RunTrace::default() };
        for step in 0..steps {
            let t = step as f64 * cfg.period;
            if record && step % 10 == 0 {
                tr.planner.push(p);
                tr.vehicle.push([c[0], c[1]]);
            }
            // Sense; replan on a schedule or when a new obstacle blocks the path.
            report.replans += usize::from(planner.tick(p, cfg.period, &mut replan_ms));
            let vp = planner.velocity(p, planner_speed, cfg.period);
            // The car: the tracker's turn rate, the disturbance.
            let r = [(c[0] - p[0]) as f32, (c[1] - p[1]) as f32, c[2].rem_euclid(std::f64::consts::TAU) as f32];
            let s = match tracker.control(&r) {
                Ok(s) => s,
                Err(QueryError::OutOfDomain { .. }) => {
                    left = true;
                    break;
                }
                Err(e) => return Err(e.into()),
            };
            let omega = f64::from(s.control.as_slice().first().copied().unwrap_or(0.0));
            match cfg.disturbance {
                Disturbance::Optimal => {
                    let w = view.optimal_disturbance(&r)?;
                    // The combined adversary's worst direction, at the disturbance's bound.
                    d = [dist[0] * f64::from(w.as_slice()[0].signum()), dist[1] * f64::from(w.as_slice()[1].signum())];
                }
                Disturbance::Random => {
                    hold -= cfg.period;
                    if hold <= 0.0 {
                        d = [(2.0 * rng.next_f64() - 1.0) * dist[0], (2.0 * rng.next_f64() - 1.0) * dist[1]];
                        hold = -0.5 * (1.0 - rng.next_f64()).ln();
                    }
                }
            }
            const SUB: usize = 8;
            let v = f64::from(car.speed);
            let start = c;
            for k in 1..=SUB {
                let tau = cfg.period * k as f64 / SUB as f64;
                let [qx, qy, th] = dubins_arc(start, v, omega, d, tau);
                let q = [qx, qy];
                let pp = [p[0] + vp[0] * tau, p[1] + vp[1] * tau];
                worst = worst.max((q[0] - pp[0]).hypot(q[1] - pp[1]));
                if collided.is_none() && world.collides(q) {
                    collided = Some(q);
                }
                if k == SUB {
                    c = [q[0], q[1], th];
                    p = pp;
                }
            }
            if collided.is_some() {
                break;
            }
            if reached.is_none() && (p[0] - world.goal[0]).hypot(p[1] - world.goal[1]) < 1e-6 {
                reached = Some(t + cfg.period);
            }
            // Once the planner is at its goal, let the car settle for 5 s more.
            if reached.is_some_and(|r| t > r + 5.0) {
                break;
            }
        }
        report.add_run(collided.is_some(), left, worst, reached, &mut goal_times);
        if record && let Some((_, out)) = trace.as_mut() {
            tr.collision = collided;
            **out = tr;
        }
    }
    (report.replan_ms_median, report.replan_ms_max, report.mean_time_to_goal) = summary(&mut replan_ms, &goal_times);
    Ok(report)
}
