//! `reachtab simulate`: closed-loop studies on tables.

use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_precompute::pursuit_evasion::{
    Evader, MpcSettings, Pursuer, StartSet, StudyConfig, TrialTrace, run_study, trace_trial,
};
use reachtab_runtime::TableFile;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    study: Study,
}

#[derive(clap::Subcommand)]
enum Study {
    /// Kogiso et al.'s toy cars: MPC tracking of an oval with the reachability supervisor
    /// against a pursuer (needs a table from specs/pursuit_evasion.toml). Exit code 1 if any
    /// trial collides.
    PursuitEvasion(PeArgs),
    /// FaSTrack planning with the bound: a Dubins car tracks an A* planner through random box
    /// worlds, obstacles inflated by the table's bound (a table from
    /// specs/fastrack_dubins*.toml); or the 10D near-hover quadrotor through random 3D rooms,
    /// obstacles inflated by the box of its chain bounds (`--table` from
    /// specs/fastrack_quad10d_x.toml, `--table-z` from specs/fastrack_quad10d_z.toml); or the
    /// 5D car behind a Dubins planner (a table from specs/fastrack_car5d.toml) through random
    /// 8 x 5 m worlds (8 boxes of 0.27-1 m), the planner running hybrid A* over Dubins arcs; with `--open-space`, in
    /// open space against worst-case or random planner turns. Exit code 1 if any run collides
    /// or leaves a table (the open-space car: or overshoots its start's value by more than
    /// 1.5 position cells, or leaves its speed or turn-rate limits by more than V/10).
    Fastrack(FtArgs),
    /// Verma & Del Vecchio's intersection: vehicle 1 at a nominal 500 mm/s under the
    /// least-restrictive override, vehicle 2's driver in a hidden mode (accelerate or brake)
    /// that the mode estimator narrows from its positions. Collisions are overlaps in the
    /// conflict area at any instant (not only at samples). By default the exact override on
    /// the swept (continuous-time) sets, delay-aware for `--delay-steps`; `--predict K` runs
    /// the paper's K-step prediction instead, and `--sets sampled` the paper's sets. Exit code
    /// 1 if any trial collides.
    Intersection(crate::intersection::Args),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum AdversaryArg {
    /// The table's worst-case disturbance, from its gradient.
    Optimal,
    /// Random disturbances, redrawn at random times.
    Random,
}

impl AdversaryArg {
    /// The planning studies' disturbance.
    fn disturbance(self) -> reachtab_precompute::fastrack_world::Disturbance {
        use reachtab_precompute::fastrack_world::Disturbance;
        match self {
            AdversaryArg::Optimal => Disturbance::Optimal,
            AdversaryArg::Random => Disturbance::Random,
        }
    }
}

#[derive(clap::Args)]
struct FtArgs {
    /// The tracking-error-bound table (.rtab); for the quadrotor, its x chain.
    #[arg(long)]
    table: PathBuf,
    /// The quadrotor's y chain [default: the x chain's table, when both have one bound].
    #[arg(long)]
    table_y: Option<PathBuf>,
    /// The quadrotor's z chain (a quadrotor_vertical table).
    #[arg(long)]
    table_z: Option<PathBuf>,
    /// Number of runs (one random world each).
    #[arg(long, default_value_t = 100)]
    runs: usize,
    /// Seed of the worlds, starts and random disturbances.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The disturbance on the car (only where the table was solved with one).
    #[arg(long, value_enum, default_value = "optimal")]
    adversary: AdversaryArg,
    /// Obstacles per world [default: 8 in 2D, 12 in 3D].
    #[arg(long)]
    obstacles: Option<usize>,
    /// The tracker keeps V <= teb + MARGIN, and obstacles are inflated by that (m); the
    /// quadrotor keeps each chain's value_at_origin (it starts at rest at the planner) and
    /// obstacles are inflated by that plus MARGIN; the 5D car starts at the planner's pose and
    /// speed and obstacles are inflated by its start's value plus MARGIN (with
    /// `--open-space`: its runs start where V <= teb + MARGIN).
    #[arg(long, default_value_t = 0.05)]
    margin: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// Draw one run: obstacles (dark), their inflation (light grey), the TEB tube around the
    /// planner (light blue), the planner's path (black) and the car's (blue).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Which run to draw.
    #[arg(long, default_value_t = 0)]
    png_run: usize,
    /// The 5D car: the open-space study (worst-case planner turns, no world) instead of
    /// planning through worlds.
    #[arg(long)]
    open_space: bool,
    /// Simulated seconds per run of the open-space study [default: 20].
    #[arg(long)]
    duration: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum PursuerArg {
    /// The game's optimal pursuer, from the same table's gradient.
    Optimal,
    /// Turns toward the evader as fast as allowed.
    Pursuit,
    /// Uniformly random yaw rates, redrawn every 80 ms.
    Random,
}

#[derive(clap::Args)]
struct PeArgs {
    /// The capture-tube table (.rtab).
    #[arg(long)]
    table: PathBuf,
    /// Number of trials.
    #[arg(long, default_value_t = 100)]
    trials: usize,
    /// Seed of the trials' random starts (and of the random pursuer).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The pursuer's strategy.
    #[arg(long, value_enum, default_value = "optimal")]
    pursuer: PursuerArg,
    /// Enter avoidance where V <= alpha1 (m).
    #[arg(long, default_value_t = 0.01)]
    alpha1: f64,
    /// Leave avoidance where V > alpha2 (m); must exceed alpha1.
    #[arg(long, default_value_t = 0.08)]
    alpha2: f64,
    /// One threshold (alpha1) instead of two, for comparison.
    #[arg(long)]
    no_hysteresis: bool,
    /// Check the state only at the samples, as the paper does (by default the supervisor also
    /// looks one 80 ms period ahead under the held command).
    #[arg(long)]
    no_lookahead: bool,
    /// Simulated seconds per trial.
    #[arg(long, default_value_t = 12.0)]
    duration: f64,
    /// MPC prediction horizon (steps of 80 ms, 1 to 10).
    #[arg(long, default_value_t = 2)]
    horizon: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// Draw one trial: the oval (grey), the evader's path (blue, red where it evades) and the
    /// pursuer's (black); start points as rings, a collision as a filled red disc.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Which trial to draw.
    #[arg(long, default_value_t = 0)]
    png_trial: usize,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    match args.study {
        Study::PursuitEvasion(a) => pursuit_evasion(a),
        Study::Fastrack(a) => fastrack(a),
        Study::Intersection(a) => crate::intersection::run(a),
    }
}

fn pursuit_evasion(a: PeArgs) -> anyhow::Result<Outcome> {
    let file = TableFile::open(&a.table)?;
    let table = file.table();
    let cfg = StudyConfig {
        trials: a.trials,
        seed: a.seed,
        pursuer: match a.pursuer {
            PursuerArg::Optimal => Pursuer::Optimal,
            PursuerArg::Pursuit => Pursuer::Pursuit,
            PursuerArg::Random => Pursuer::Random,
        },
        evader: Evader::Supervised,
        alpha1: a.alpha1,
        alpha2: if a.no_hysteresis { a.alpha1 } else { a.alpha2 },
        hysteresis: !a.no_hysteresis,
        lookahead: !a.no_lookahead,
        duration: a.duration,
        mpc: MpcSettings { horizon: a.horizon, ..MpcSettings::default() },
        start: StartSet::OutsideEnter,
        ..StudyConfig::default()
    };
    let t0 = Instant::now();
    let report = run_study(&table, &cfg).with_context(|| format!("{}", a.table.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if let Some(png) = &a.png {
        anyhow::ensure!(a.png_trial < a.trials, "--png-trial {} but only {} trials", a.png_trial, a.trials);
        let trace = trace_trial(&table, &cfg, a.png_trial)?;
        draw(&trace, &cfg, png)?;
    }
    match a.format {
        Format::Json => println!("{}", serde_json::to_string(&report)?),
        Format::Text => {
            let mode = if cfg.hysteresis {
                format!("alpha1 = {} m, alpha2 = {} m", cfg.alpha1, cfg.alpha2)
            } else {
                format!("one threshold alpha = {} m", cfg.alpha1)
            };
            let look = if cfg.lookahead { "80 ms look-ahead" } else { "no look-ahead" };
            println!(
                "pursuit-evasion: {} trials of {} s, {:?} pursuer, {mode}, {look}",
                report.trials, cfg.duration, cfg.pursuer
            );
            println!("  collisions           {}", report.collisions);
            println!("  min distance         {:.4} m", report.min_distance);
            println!("  time in avoidance    {:.1} %", 100.0 * report.avoid_fraction);
            println!("  switches per minute  {:.2}", report.switches_per_minute);
            println!("  tracking RMS         {:.4} m", report.tracking_rms);
            println!(
                "  {} ticks, {} MPC solves in {:.2} s ({:.0} ticks/s)",
                report.ticks,
                report.mpc_solves,
                wall,
                report.ticks as f64 / wall
            );
        }
    }
    Ok(if report.collisions == 0 { Outcome::Success } else { Outcome::Shortfall })
}

/// The 5D car against an adversarial Dubins planner in open space (no world yet): the closed
/// loop of `reachtab_precompute::car_study`.
fn fastrack_car(a: &FtArgs, table: &reachtab_runtime::Table<'_>) -> anyhow::Result<Outcome> {
    use reachtab_precompute::car_study::run_car_study;
    use reachtab_precompute::tracking_study::{Adversary, StudyConfig};
    if !a.open_space {
        return fastrack_car_world(a, table);
    }
    anyhow::ensure!(a.png.is_none(), "--png: the open-space study has no world to draw (leave out --open-space)");
    let duration = a.duration.unwrap_or(StudyConfig::default().duration);
    anyhow::ensure!(duration.is_finite() && duration > 0.0, "--duration must be finite and > 0 (got {duration})");
    let cfg = StudyConfig {
        runs: a.runs,
        seed: a.seed,
        adversary: match a.adversary {
            AdversaryArg::Optimal => Adversary::Optimal,
            AdversaryArg::Random => Adversary::Random,
        },
        start_margin: a.margin,
        duration,
        ..StudyConfig::default()
    };
    let t0 = Instant::now();
    let r = run_car_study(table, &cfg).with_context(|| format!("{}", a.table.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    match a.format {
        Format::Json => println!(
            "{}",
            serde_json::json!({
                "runs": r.runs,
                "max_tracking_error": r.max_tracking_error,
                "teb": r.teb,
                "max_excess": r.max_excess,
                "max_value_rise": r.max_value_rise,
                "max_start_value": r.max_start_value,
                "max_speed_excess": r.max_speed_excess,
                "max_turn_excess": r.max_turn_excess,
                "left_table": r.left_grid,
            })
        ),
        Format::Text => {
            println!(
                "fastrack (5D car vs Dubins planner, open space): {} runs of {} s, {:?} planner turn and disturbance",
                r.runs, cfg.duration, cfg.adversary
            );
            println!("  teb                  {:.4} m (starts with V <= teb + {})", r.teb, cfg.start_margin);
            println!("  max tracking error   {:.4} m", r.max_tracking_error);
            println!("  max error - V(start) {:+.4} m", r.max_excess);
            println!("  max V rise           {:+.4} m", r.max_value_rise);
            println!(
                "  envelope excess      speed {:.4} m/s, turn rate {:.4} rad/s",
                r.max_speed_excess, r.max_turn_excess
            );
            println!("  left the table       {}", r.left_grid);
            println!("  {wall:.2} s");
        }
    }
    // A run may exceed the value it started at by the grid's error, MAX_EXCESS_CELLS position
    // cells (the allowance of the shipped tables' tests).
    let cell = table.axes()[0].spacing();
    let max_excess = reachtab_precompute::car_study::MAX_EXCESS_CELLS * cell;
    // The limits hold to within V / envelope_weight (the starts have V <= teb + margin).
    let weight = table
        .scalar("envelope_weight")
        .filter(|w| *w > 0.0)
        .with_context(|| format!("{}: a 5D car table records a positive `envelope_weight`", a.table.display()))?;
    let slack = r.max_start_value / weight;
    let limits = r.max_speed_excess <= slack && r.max_turn_excess <= slack;
    Ok(if r.left_grid == 0 && r.max_excess <= max_excess && limits { Outcome::Success } else { Outcome::Shortfall })
}

/// The 5D car planning through random worlds behind a Dubins planner.
fn fastrack_car_world(a: &FtArgs, table: &reachtab_runtime::Table<'_>) -> anyhow::Result<Outcome> {
    use reachtab_precompute::car_world::{CarWorldConfig, run_car_worlds};
    use reachtab_precompute::fastrack_world::RunTrace;
    let cfg = CarWorldConfig {
        runs: a.runs,
        seed: a.seed,
        disturbance: a.adversary.disturbance(),
        obstacles: a.obstacles.unwrap_or(8),
        margin: a.margin,
        ..CarWorldConfig::default()
    };
    let mut trace = RunTrace::default();
    let t0 = Instant::now();
    let report = run_car_worlds(table, &cfg, a.png.as_ref().map(|_| (a.png_run, &mut trace)))
        .with_context(|| format!("{}", a.table.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if let Some(png) = &a.png {
        draw_world(&trace, report.level, report.teb, png)?;
    }
    let title = format!(
        "fastrack (5D car behind a Dubins planner): {} runs in {:.0} x {:.0} m worlds with {} boxes, {:?} disturbance",
        report.runs, cfg.size[0], cfg.size[1], cfg.obstacles, cfg.disturbance
    );
    print_world_report(&report, &title, a.format, wall);
    Ok(if report.collisions == 0 && report.left_table == 0 { Outcome::Success } else { Outcome::Shortfall })
}

fn fastrack(a: FtArgs) -> anyhow::Result<Outcome> {
    use reachtab_precompute::fastrack_world::{RunTrace, WorldConfig, run_worlds};
    anyhow::ensure!(a.runs > 0, "--runs must be at least 1");
    anyhow::ensure!(a.margin.is_finite() && a.margin >= 0.0, "--margin must be finite and >= 0");
    anyhow::ensure!(a.png.is_none() || a.png_run < a.runs, "--png-run {} but only {} runs", a.png_run, a.runs);
    anyhow::ensure!(
        a.duration.is_none() || a.open_space,
        "--duration sets the open-space study's runs (with --open-space); the worlds run until the goal"
    );
    let file = TableFile::open(&a.table)?;
    let table = file.table();
    let lateral = matches!(
        reachtab_runtime::models::Model::from_params(table.model_id(), table.params()),
        Ok(reachtab_runtime::models::Model::QuadrotorLateral(_))
    );
    if matches!(
        reachtab_runtime::models::Model::from_params(table.model_id(), table.params()),
        Ok(reachtab_runtime::models::Model::QuadrotorVertical(_))
    ) {
        anyhow::bail!("{} is a quadrotor's z chain: pass it as --table-z, with --table the x chain", a.table.display());
    }
    let car = matches!(
        reachtab_runtime::models::Model::from_params(table.model_id(), table.params()),
        Ok(reachtab_runtime::models::Model::DynamicCarRelative(_))
    );
    anyhow::ensure!(
        car || !a.open_space,
        "--open-space is the 5D car's study; {} is not a 5D car table",
        a.table.display()
    );
    if lateral || a.table_z.is_some() || a.table_y.is_some() {
        return fastrack_quad(&a, &file);
    }
    if car {
        return fastrack_car(&a, &table);
    }
    let cfg = WorldConfig {
        runs: a.runs,
        seed: a.seed,
        disturbance: a.adversary.disturbance(),
        obstacles: a.obstacles.unwrap_or(8),
        margin: a.margin,
        ..WorldConfig::default()
    };
    let mut trace = RunTrace::default();
    let t0 = Instant::now();
    let report = run_worlds(&table, &cfg, a.png.as_ref().map(|_| (a.png_run, &mut trace)))
        .with_context(|| format!("{}", a.table.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if let Some(png) = &a.png {
        draw_world(&trace, report.level, report.teb, png)?;
    }
    let title = format!(
        "fastrack: {} runs in {:.0} x {:.0} m worlds with {} boxes, {:?} disturbance",
        report.runs, cfg.size[0], cfg.size[1], cfg.obstacles, cfg.disturbance
    );
    print_world_report(&report, &title, a.format, wall);
    Ok(if report.collisions == 0 && report.left_table == 0 { Outcome::Success } else { Outcome::Shortfall })
}

/// A 2D planning study's report (the Dubins car's and the 5D car's).
fn print_world_report(
    report: &reachtab_precompute::fastrack_world::WorldReport,
    title: &str,
    format: Format,
    wall: f64,
) {
    match format {
        Format::Json => println!(
            "{}",
            serde_json::json!({
                "runs": report.runs,
                "collisions": report.collisions,
                "max_tracking_error": report.max_tracking_error,
                "teb": report.teb,
                "level": report.level,
                "replan_ms_median": report.replan_ms_median,
                "replan_ms_max": report.replan_ms_max,
                "replans": report.replans,
                "goals_reached": report.goals_reached,
                "left_table": report.left_table,
                "mean_time_to_goal": report.mean_time_to_goal,
            })
        ),
        Format::Text => {
            println!("{title}");
            println!("  collisions           {}", report.collisions);
            println!("  goals reached        {} (mean {:.1} s)", report.goals_reached, report.mean_time_to_goal);
            println!("  max tracking error   {:.4} m", report.max_tracking_error);
            println!(
                "  teb / level kept     {:.4} / {:.4} m (obstacles inflated by the level)",
                report.teb, report.level
            );
            print_planning_tail(
                report.replans,
                (report.replan_ms_median, report.replan_ms_max),
                report.left_table,
                wall,
            );
        }
    }
}

/// The last lines of a planning study's text report (2D and 3D alike).
fn print_planning_tail(replans: usize, (median, max): (f64, f64), left_table: usize, wall: f64) {
    println!("  replans              {replans} (median {median:.2} ms, max {max:.2} ms)");
    if left_table > 0 {
        println!("  left the table       {left_table}");
    }
    println!("  {wall:.2} s wall");
}

fn fastrack_quad(a: &FtArgs, x: &TableFile) -> anyhow::Result<Outcome> {
    use reachtab_precompute::quad_world::{QuadConfig, QuadTrace, run_quad_worlds};
    let z_path = a.table_z.as_ref().context(
        "the quadrotor needs its z chain: --table-z TABLE (from specs/fastrack_quad10d_z.toml), with --table the x chain",
    )?;
    let y = a.table_y.as_ref().map(TableFile::open).transpose()?;
    let z = TableFile::open(z_path)?;
    let (tx, tz) = (x.table(), z.table());
    let ty = y.as_ref().map_or(tx, |f| f.table());
    let cfg = QuadConfig {
        runs: a.runs,
        seed: a.seed,
        disturbance: a.adversary.disturbance(),
        obstacles: a.obstacles.unwrap_or(12),
        margin: a.margin,
        ..QuadConfig::default()
    };
    let mut trace = QuadTrace::default();
    let t0 = Instant::now();
    let report = run_quad_worlds([&tx, &ty, &tz], &cfg, a.png.as_ref().map(|_| (a.png_run, &mut trace)))
        .with_context(|| format!("{} / {}", a.table.display(), z_path.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if let Some(png) = &a.png {
        draw_room(&trace, report.level.map(|l| l + cfg.margin), png)?;
    }
    let norm = |v: [f64; 3]| v[0].hypot(v[1]).hypot(v[2]);
    match a.format {
        Format::Json => println!(
            "{}",
            serde_json::json!({
                "runs": report.runs,
                "collisions": report.collisions,
                "max_tracking_error": report.max_tracking_error,
                "max_error_x": report.max_error_axis[0],
                "max_error_y": report.max_error_axis[1],
                "max_error_z": report.max_error_axis[2],
                "teb": norm(report.teb),
                "teb_x": report.teb[0],
                "teb_y": report.teb[1],
                "teb_z": report.teb[2],
                "level": norm(report.level),
                "level_x": report.level[0],
                "level_y": report.level[1],
                "level_z": report.level[2],
                "replan_ms_median": report.replan_ms_median,
                "replan_ms_max": report.replan_ms_max,
                "replans": report.replans,
                "goals_reached": report.goals_reached,
                "left_table": report.left_table,
                "mean_time_to_goal": report.mean_time_to_goal,
            })
        ),
        Format::Text => {
            let s = cfg.size;
            println!(
                "fastrack (10D quadrotor): {} runs in {:.0} x {:.0} x {:.0} m rooms with {} boxes, {:?} disturbance",
                report.runs, s[0], s[1], s[2], cfg.obstacles, cfg.disturbance
            );
            println!("  collisions           {}", report.collisions);
            println!("  goals reached        {} (mean {:.1} s)", report.goals_reached, report.mean_time_to_goal);
            let (e, l, t) = (report.max_error_axis, report.level, report.teb);
            println!("  max error x / y / z  {:.4} / {:.4} / {:.4} m", e[0], e[1], e[2]);
            println!(
                "  level kept x / y / z {:.4} / {:.4} / {:.4} m (teb {:.4} / {:.4} / {:.4})",
                l[0], l[1], l[2], t[0], t[1], t[2]
            );
            println!(
                "  max tracking error   {:.4} m (the box's half-diagonal: {:.4} m)",
                report.max_tracking_error,
                norm(report.level)
            );
            print_planning_tail(
                report.replans,
                (report.replan_ms_median, report.replan_ms_max),
                report.left_table,
                wall,
            );
        }
    }
    Ok(if report.collisions == 0 && report.left_table == 0 { Outcome::Success } else { Outcome::Shortfall })
}

/// One quadrotor run: the room from above (x, y) over the room from the side (x, z); boxes
/// dark, their inflation light grey, the planner black, the quadrotor blue.
fn draw_room(trace: &reachtab_precompute::quad_world::QuadTrace, inflate: [f64; 3], path: &Path) -> anyhow::Result<()> {
    let world = trace.world.as_ref().context("no run traced")?;
    let w = 1000usize;
    let scale = w as f64 / world.size[0];
    let views = [(1usize, "top"), (2usize, "side")];
    let heights: Vec<usize> = views.iter().map(|(k, _)| (world.size[*k] * scale).ceil() as usize).collect();
    let gap = 12usize;
    let mut rgb = Vec::new();
    for (v, (k, _)) in views.iter().enumerate() {
        let h = heights[v];
        let mut c = Canvas { w, h, rgb: vec![255; w * h * 3], lo: [0.0, 0.0], scale };
        let pick = |p: [f64; 3]| [p[0], p[*k]];
        // Deeper boxes first, so nearer ones (higher from above, in front from the side) cover them.
        let mut order: Vec<_> = world.obstacles.iter().collect();
        let depth = if *k == 1 { 2 } else { 1 };
        order.sort_by(|a, b| a.hi[depth].total_cmp(&b.hi[depth]));
        for o in &order {
            let g = o.inflated(inflate);
            c.rect(pick(g.lo), pick(g.hi), [215, 215, 215]);
        }
        for o in &order {
            // Shade by depth: nearer boxes darker.
            let t = o.hi[depth] / world.size[depth];
            let grey = (150.0 - 90.0 * t).round() as u8;
            c.rect(pick(o.lo), pick(o.hi), [grey, grey, grey]);
        }
        for win in trace.planner.windows(2) {
            c.line(pick(win[0]), pick(win[1]), 2.0, [30, 30, 30]);
        }
        for win in trace.quad.windows(2) {
            c.line(pick(win[0]), pick(win[1]), 2.5, [33, 102, 172]);
        }
        c.ring(pick(world.start), 6.0, [30, 30, 30]);
        c.ring(pick(world.goal), 6.0, [0, 140, 0]);
        if let Some(q) = trace.collision {
            let (x, y) = c.px(pick(q));
            c.dot(x, y, 8.0, [215, 48, 39]);
        }
        rgb.extend_from_slice(&c.rgb);
        if v + 1 < views.len() {
            rgb.extend(std::iter::repeat_n(200u8, w * gap * 3));
        }
    }
    let h = heights.iter().sum::<usize>() + gap;
    Canvas { w, h, rgb, lo: [0.0, 0.0], scale }.save(path)
}

fn draw_world(
    trace: &reachtab_precompute::fastrack_world::RunTrace,
    level: f64,
    teb: f64,
    path: &Path,
) -> anyhow::Result<()> {
    let world = trace.world.as_ref().context("no run traced")?;
    let w = 1000usize;
    let scale = w as f64 / world.size[0];
    let h = (world.size[1] * scale).ceil() as usize;
    let mut c = Canvas { w, h, rgb: vec![255; w * h * 3], lo: [0.0, 0.0], scale };
    // The tube: discs of radius `level` around the planner (light blue), drawn first.
    let tube = [222, 235, 247];
    for p in trace.planner.iter().step_by(2) {
        let (x, y) = c.px(*p);
        c.dot(x, y, level * scale, tube);
    }
    for o in &world.obstacles {
        c.rect(o.inflated([level, level]).lo, o.inflated([level, level]).hi, [215, 215, 215]);
    }
    for o in &world.obstacles {
        c.rect(o.lo, o.hi, [90, 90, 90]);
    }
    for win in trace.planner.windows(2) {
        c.line(win[0], win[1], 2.0, [30, 30, 30]);
    }
    for win in trace.car.windows(2) {
        c.line(win[0], win[1], 2.5, [33, 102, 172]);
    }
    // The bound's circle (radius teb) at the end, for scale.
    if let Some(p) = trace.planner.last() {
        c.ring(*p, teb * scale, [33, 102, 172]);
    }
    c.ring(world.start, 6.0, [30, 30, 30]);
    c.ring(world.goal, 6.0, [0, 140, 0]);
    if let Some(q) = trace.collision {
        let (x, y) = c.px(q);
        c.dot(x, y, 8.0, [215, 48, 39]);
    }
    c.save(path)
}

/// A small RGB canvas with world coordinates.
pub(crate) struct Canvas {
    pub(crate) w: usize,
    pub(crate) h: usize,
    pub(crate) rgb: Vec<u8>,
    pub(crate) lo: [f64; 2],
    pub(crate) scale: f64,
}

impl Canvas {
    pub(crate) fn px(&self, p: [f64; 2]) -> (f64, f64) {
        ((p[0] - self.lo[0]) * self.scale, self.h as f64 - 1.0 - (p[1] - self.lo[1]) * self.scale)
    }

    pub(crate) fn dot(&mut self, x: f64, y: f64, r: f64, c: [u8; 3]) {
        let ri = r.ceil() as i64 + 1;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
                let d = ((px as f64 - x).powi(2) + (py as f64 - y).powi(2)).sqrt();
                if d <= r && px >= 0 && py >= 0 && (px as usize) < self.w && (py as usize) < self.h {
                    let i = (py as usize * self.w + px as usize) * 3;
                    self.rgb[i..i + 3].copy_from_slice(&c);
                }
            }
        }
    }

    pub(crate) fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, c: [u8; 3]) {
        let ((x0, y0), (x1, y1)) = (self.px(a), self.px(b));
        let n = ((x1 - x0).hypot(y1 - y0).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            self.dot(x0 + t * (x1 - x0), y0 + t * (y1 - y0), width / 2.0, c);
        }
    }

    /// A box filled with `c`.
    pub(crate) fn rect(&mut self, lo: [f64; 2], hi: [f64; 2], c: [u8; 3]) {
        let ((x0, y1), (x1, y0)) = (self.px(lo), self.px(hi));
        let clamp = |v: f64, n: usize| v.round().clamp(0.0, n as f64) as usize;
        for y in clamp(y0, self.h)..clamp(y1, self.h) {
            for x in clamp(x0, self.w)..clamp(x1, self.w) {
                let i = (y * self.w + x) * 3;
                self.rgb[i..i + 3].copy_from_slice(&c);
            }
        }
    }

    pub(crate) fn save(&self, path: &Path) -> anyhow::Result<()> {
        let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().context("writing PNG header")?;
        writer.write_image_data(&self.rgb).context("writing PNG data")?;
        writer.finish().context("finishing PNG")?;
        Ok(())
    }

    pub(crate) fn ring(&mut self, p: [f64; 2], r: f64, c: [u8; 3]) {
        let (x, y) = self.px(p);
        for k in 0..64 {
            let t = k as f64 / 64.0 * std::f64::consts::TAU;
            self.dot(x + r * t.cos(), y + r * t.sin(), 1.2, c);
        }
    }
}

fn draw(trace: &TrialTrace, cfg: &StudyConfig, path: &Path) -> anyhow::Result<()> {
    let pts = trace.evader.iter().chain(&trace.pursuer);
    let mut lo = [cfg.oval.center[0] - cfg.oval.semi_axes[0], cfg.oval.center[1] - cfg.oval.semi_axes[1]];
    let mut hi = [cfg.oval.center[0] + cfg.oval.semi_axes[0], cfg.oval.center[1] + cfg.oval.semi_axes[1]];
    for p in pts {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let margin = 0.1;
    let (lo, hi) = ([lo[0] - margin, lo[1] - margin], [hi[0] + margin, hi[1] + margin]);
    let w = 800usize;
    let scale = w as f64 / (hi[0] - lo[0]);
    let h = ((hi[1] - lo[1]) * scale).ceil() as usize;
    let mut c = Canvas { w, h, rgb: vec![255; w * h * 3], lo, scale };
    let grey = [170, 170, 170];
    let n = 400;
    for i in 0..n {
        let (a, b) = (i as f64 / n as f64 * std::f64::consts::TAU, (i + 1) as f64 / n as f64 * std::f64::consts::TAU);
        c.line(cfg.oval.point(a), cfg.oval.point(b), 3.0, grey);
    }
    for win in trace.pursuer.windows(2) {
        c.line(win[0], win[1], 2.0, [30, 30, 30]);
    }
    for (i, win) in trace.evader.windows(2).enumerate() {
        let avoid = trace.avoid.get(i).copied().unwrap_or(false);
        let (width, col) = if avoid { (4.0, [215, 48, 39]) } else { (2.5, [33, 102, 172]) };
        c.line(win[0], win[1], width, col);
    }
    if let (Some(e), Some(p)) = (trace.evader.first(), trace.pursuer.first()) {
        c.ring(*e, 7.0, [33, 102, 172]);
        c.ring(*p, 7.0, [30, 30, 30]);
    }
    if trace.collided
        && let Some(e) = trace.evader.last()
    {
        let (x, y) = c.px(*e);
        c.dot(x, y, 8.0, [215, 48, 39]);
    }
    c.save(path)
}
