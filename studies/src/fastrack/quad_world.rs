//! Planning with the bound in 3D: FaSTrack's 10D near-hover quadrotor follows a point planner
//! through a walled room of box obstacles. The planner runs A* on a cubic lattice over the
//! boxes it has sensed, inflated per axis by the level each chain's tracker keeps (the box of
//! the decomposition), shortcuts the path, follows it at its speed bound per axis, and replans
//! every second and whenever a newly sensed box blocks its path. The quadrotor applies the
//! runtime [`QuadrotorTracker`]'s commands, its full 10D dynamics are integrated (RK4, 8
//! substeps per control period), and a disturbance on its position rates is the tables'
//! worst case or random. Collisions are counted at every substep against the true boxes and
//! the walls.

use crate::world::{Disturbance, PointPlanner, RunTrace, World, WorldConfig, WorldError, summary};
use reachtab_precompute::ode::rk4_step;
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::models::{Model, QuadrotorLateral, QuadrotorVertical, dynamics};
use reachtab_runtime::tracker::{QuadrotorTracker, Tracker};
use reachtab_runtime::{QueryError, Table};

impl Default for WorldConfig<3> {
    fn default() -> Self {
        Self {
            runs: 100,
            seed: 1,
            disturbance: Disturbance::Optimal,
            obstacles: 12,
            size: [16.0, 10.0, 4.0],
            sensing: 4.0,
            lattice: 0.25,
            replan_every: 1.0,
            period: 0.01,
            max_time: 200.0,
            margin: 0.05,
        }
    }
}

/// What a 3D planning study measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuadReport {
    /// Runs.
    pub runs: usize,
    /// Runs in which the quadrotor hit a box or a wall.
    pub collisions: usize,
    /// Runs whose planner reached its goal.
    pub goals_reached: usize,
    /// Largest quadrotor-planner distance over all runs (m).
    pub max_tracking_error: f64,
    /// Largest `|error|` along x, y, z over all runs (m).
    pub max_error_axis: [f64; 3],
    /// The tables' bounds `teb` along x, y, z (m).
    pub teb: [f64; 3],
    /// The levels kept along x, y, z (each chain's `value_at_origin`: runs start at rest at
    /// the planner) (m).
    pub level: [f64; 3],
    /// Replans done.
    pub replans: usize,
    /// Median and largest replanning time (ms).
    pub replan_ms_median: f64,
    /// See `replan_ms_median`.
    pub replan_ms_max: f64,
    /// Runs whose chain state left a table's grid.
    pub left_table: usize,
    /// Mean time to the goal of the runs that reached it (s).
    pub mean_time_to_goal: f64,
}

fn chain<'a, const D: usize>(t: &Table<'a>, axis: &str) -> Result<Tracker<'a, D>, WorldError> {
    let e = |e: reachtab_runtime::tracker::TrackerError| WorldError::Table(format!("{axis} chain: {e}"));
    let base = Tracker::<D>::new(t).map_err(e)?;
    let level = base.value_at_origin();
    base.with_level(level).map_err(e)
}

fn scalar(t: &Table<'_>, name: &str) -> Result<f64, WorldError> {
    t.scalar(name).ok_or_else(|| WorldError::Table(format!("the table records no `{name}`")))
}

/// Runs a 3D planning study on the x, y and z chain tables; `trace` receives run
/// `trace_run` if given.
pub fn run_quad_worlds(
    tables: [&Table<'_>; 3],
    cfg: &WorldConfig<3>,
    mut trace: Option<(usize, &mut RunTrace<3>)>,
) -> Result<QuadReport, WorldError> {
    let [tx, ty, tz] = tables;
    let tracker = QuadrotorTracker::new(chain::<4>(tx, "x")?, chain::<4>(ty, "y")?, chain::<2>(tz, "z")?)
        .map_err(|e| WorldError::Table(e.to_string()))?;
    let (cx, cy, cz) = *tracker.chains();
    // The chain models in f64 for the simulation (the tables' own parameters).
    let (Some(Model::QuadrotorLateral(mx)), Some(Model::QuadrotorLateral(my)), Some(Model::QuadrotorVertical(mz))) =
        (cx.table().model().copied(), cy.table().model().copied(), cz.table().model().copied())
    else {
        return Err(WorldError::Table("the chain tables' models do not fit".into()));
    };
    let lat = |m: QuadrotorLateral<f32>| QuadrotorLateral::<f64>::from_params(&m.to_params());
    let (Ok(mx), Ok(my), Ok(mz)) = (lat(mx), lat(my), QuadrotorVertical::<f64>::from_params(&mz.to_params())) else {
        return Err(WorldError::Table("the chain tables' model parameters do not rebuild".into()));
    };
    // Each table is one chain; its planner speed and disturbance scalars are named after the
    // axis it was solved for, which for the y chain may be the x table.
    let named = |t: &Table<'_>, what: &str| -> Result<f64, WorldError> {
        ["x", "y", "z"]
            .iter()
            .find_map(|a| t.scalar(&format!("{what}_{a}")))
            .ok_or_else(|| WorldError::Table(format!("the table records no `{what}_<axis>`")))
    };
    let speed = [named(tx, "planner_speed")?, named(ty, "planner_speed")?, named(tz, "planner_speed")?];
    let dist = [named(tx, "disturbance")?, named(ty, "disturbance")?, named(tz, "disturbance")?];
    if speed.iter().any(|s| *s <= 0.0) {
        return Err(WorldError::Table("a chain table records no positive planner speed".into()));
    }
    let level = tracker.bound_box().map(f64::from);
    let teb = [scalar(tx, "teb")?, scalar(ty, "teb")?, scalar(tz, "teb")?];
    let inflate = level.map(|l| l + cfg.margin);
    let mut report = QuadReport { teb, level, ..QuadReport::default() };
    let mut replan_ms = Vec::new();
    let mut goal_times = Vec::new();
    const SUB: usize = 8;
    for run in 0..cfg.runs {
        let mut rng = SplitMix64::for_stream(cfg.seed, run as u64);
        let clearance = inflate.map(|m| m + 0.5);
        let Some(world) = World::<3>::random(
            cfg.seed.wrapping_mul(1_000_003).wrapping_add(run as u64),
            cfg.obstacles,
            cfg.size,
            clearance,
        ) else {
            return Err(WorldError::NoWorld {
                size: cfg.size.to_vec(),
                obstacles: cfg.obstacles,
                clearance: clearance[0],
            });
        };
        // At rest at the planner's start, hovering (FaSTrack's r = 0).
        let mut p = world.start;
        let mut q = [0f64; 10];
        q[0] = p[0];
        q[4] = p[1];
        q[8] = p[2];
        let mut planner =
            PointPlanner::new(&world, inflate, (cfg.lattice, cfg.sensing, cfg.replan_every), p, &mut replan_ms);
        let (mut d, mut hold) = ([0f64; 3], 0.0f64);
        let (mut worst, mut worst_axis) = (0.0f64, [0.0f64; 3]);
        let (mut collided, mut reached, mut left) = (None, None, false);
        let steps = (cfg.max_time / cfg.period).round() as usize;
        let record = trace.as_ref().is_some_and(|(k, _)| *k == run);
        let mut tr = RunTrace::<3> { world: record.then(|| world.clone()), ..RunTrace::default() };
        for step in 0..steps {
            let t = step as f64 * cfg.period;
            if record && step % 10 == 0 {
                tr.planner.push(p);
                tr.vehicle.push([q[0], q[4], q[8]]);
            }
            report.replans += usize::from(planner.tick(p, cfg.period, &mut replan_ms));
            let vp = planner.velocity(p, speed, cfg.period);
            let state: [f32; 10] = q.map(|v| v as f32);
            let planner = p.map(|v| v as f32);
            let cmd = match tracker.control(&state, &planner) {
                Ok(s) => s.control.map(f64::from),
                Err(QueryError::OutOfDomain { .. }) => {
                    left = true;
                    break;
                }
                Err(e) => return Err(e.into()),
            };
            match cfg.disturbance {
                Disturbance::Optimal => {
                    // Each chain's worst direction (the combined adversary's sign) at the
                    // disturbance's bound.
                    let (rx, ry, rz) = QuadrotorTracker::relative(&state, &planner);
                    let s = [
                        cx.table().optimal_disturbance(&rx)?.as_slice()[0],
                        cy.table().optimal_disturbance(&ry)?.as_slice()[0],
                        cz.table().optimal_disturbance(&rz)?.as_slice()[0],
                    ];
                    d = std::array::from_fn(|k| dist[k] * f64::from(s[k].signum()));
                }
                Disturbance::Random => {
                    hold -= cfg.period;
                    if hold <= 0.0 {
                        d = std::array::from_fn(|k| (2.0 * rng.next_f64() - 1.0) * dist[k]);
                        hold = -0.5 * (1.0 - rng.next_f64()).ln();
                    }
                }
            }
            let f = |x: &[f64; 10]| -> [f64; 10] {
                let a = dynamics(&mx, &[x[0], x[1], x[2], x[3]], &[cmd[0]], &[d[0]]);
                let b = dynamics(&my, &[x[4], x[5], x[6], x[7]], &[cmd[1]], &[d[1]]);
                let c = dynamics(&mz, &[x[8], x[9]], &[cmd[2]], &[d[2]]);
                [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], c[0], c[1]]
            };
            let h = cfg.period / SUB as f64;
            for k in 1..=SUB {
                q = rk4_step(&q, h, f);
                let tau = h * k as f64;
                let pp: [f64; 3] = std::array::from_fn(|a| p[a] + vp[a] * tau);
                let pos = [q[0], q[4], q[8]];
                let e: [f64; 3] = std::array::from_fn(|a| pos[a] - pp[a]);
                for a in 0..3 {
                    worst_axis[a] = worst_axis[a].max(e[a].abs());
                }
                worst = worst.max(e[0].hypot(e[1]).hypot(e[2]));
                if collided.is_none() && world.collides(pos) {
                    collided = Some(pos);
                }
                if k == SUB {
                    p = pp;
                }
            }
            if collided.is_some() {
                break;
            }
            if reached.is_none() && (0..3).fold(0.0f64, |s, k| s.hypot(p[k] - world.goal[k])) < 1e-6 {
                reached = Some(t + cfg.period);
            }
            if reached.is_some_and(|r| t > r + 5.0) {
                break;
            }
        }
        report.runs += 1;
        report.collisions += usize::from(collided.is_some());
        report.left_table += usize::from(left);
        report.max_tracking_error = report.max_tracking_error.max(worst);
        for (m, w) in report.max_error_axis.iter_mut().zip(worst_axis) {
            *m = m.max(w);
        }
        if let Some(t) = reached {
            report.goals_reached += 1;
            goal_times.push(t);
        }
        if record && let Some((_, out)) = trace.as_mut() {
            tr.collision = collided;
            **out = tr;
        }
    }
    (report.replan_ms_median, report.replan_ms_max, report.mean_time_to_goal) = summary(&mut replan_ms, &goal_times);
    Ok(report)
}
