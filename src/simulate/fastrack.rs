//! `reachtab simulate fastrack`: trackers behind planners, in open space and random worlds.

use crate::picture::Outputs;
use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_runtime::TableFile;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum AdversaryArg {
    /// The table's worst-case disturbance, from its gradient.
    Optimal,
    /// Random disturbances, redrawn at random times.
    Random,
}

impl AdversaryArg {
    /// The planning studies' disturbance.
    fn disturbance(self) -> reachtab_studies::world::Disturbance {
        use reachtab_studies::world::Disturbance;
        match self {
            AdversaryArg::Optimal => Disturbance::Optimal,
            AdversaryArg::Random => Disturbance::Random,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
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
    /// Draw one run: the world with the obstacles, their inflation and the planner's tube, the
    /// planner's path and the vehicle's; and the tracking error over time against the level
    /// and the bound (legends name every colour, line and marker).
    #[arg(long)]
    png: Option<PathBuf>,
    /// The same picture as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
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
/// The 5D car against an adversarial Dubins planner in open space (no world yet): the closed
/// loop of `reachtab_studies::fastrack::car`.
fn fastrack_car(a: &Args, table: &reachtab_runtime::Table<'_>) -> anyhow::Result<Outcome> {
    use reachtab_studies::fastrack::car::run_car_study;
    use reachtab_studies::fastrack::{Adversary, StudyConfig};
    if !a.open_space {
        return fastrack_car_world(a, table);
    }
    anyhow::ensure!(
        a.png.is_none() && a.svg.is_none(),
        "--png, --svg: the open-space study has no world to draw (leave out --open-space)"
    );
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
    let max_excess = reachtab_studies::fastrack::car::MAX_EXCESS_CELLS * cell;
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
fn fastrack_car_world(a: &Args, table: &reachtab_runtime::Table<'_>) -> anyhow::Result<Outcome> {
    use reachtab_studies::fastrack::car_world::{CarWorldConfig, run_car_worlds};
    use reachtab_studies::world::RunTrace;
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
    let out = Outputs::new(a.png.as_deref(), a.svg.as_deref());
    let report = run_car_worlds(table, &cfg, (!out.is_empty()).then_some((a.png_run, &mut trace)))
        .with_context(|| format!("{}", a.table.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if !out.is_empty() {
        let title = format!(
            "simulate fastrack: 5D car behind a Dubins planner, run {}, {:?} disturbance",
            a.png_run, cfg.disturbance
        );
        let fig = crate::picture::fastrack::WorldRun { title, trace: &trace, level: report.level, teb: report.teb };
        crate::picture::save(&fig, &out)?;
    }
    let title = format!(
        "fastrack (5D car behind a Dubins planner): {} runs in {:.0} x {:.0} m worlds with {} boxes, {:?} disturbance",
        report.runs, cfg.size[0], cfg.size[1], cfg.obstacles, cfg.disturbance
    );
    print_world_report(&report, &title, a.format, wall);
    Ok(if report.collisions == 0 && report.left_table == 0 { Outcome::Success } else { Outcome::Shortfall })
}

pub fn run(a: Args) -> anyhow::Result<Outcome> {
    use reachtab_studies::fastrack::dubins_world::run_worlds;
    use reachtab_studies::world::{RunTrace, WorldConfig};
    anyhow::ensure!(a.runs > 0, "--runs must be at least 1");
    anyhow::ensure!(a.margin.is_finite() && a.margin >= 0.0, "--margin must be finite and >= 0");
    anyhow::ensure!(a.png.is_none() || a.png_run < a.runs, "--png-run {} but only {} runs", a.png_run, a.runs);
    anyhow::ensure!(
        a.duration.is_none() || a.open_space,
        "--duration sets the open-space study's runs (with --open-space); the worlds run until the goal"
    );
    let file = TableFile::open(&a.table)?;
    let table = file.table();
    use reachtab_runtime::models::ModelId;
    let model = ModelId::from_u32(table.model_id());
    if model == Some(ModelId::QuadrotorVertical) {
        anyhow::bail!("{} is a quadrotor's z chain: pass it as --table-z, with --table the x chain", a.table.display());
    }
    let (lateral, car) = (model == Some(ModelId::QuadrotorLateral), model == Some(ModelId::DynamicCarRelative));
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
    let out = Outputs::new(a.png.as_deref(), a.svg.as_deref());
    let report = run_worlds(&table, &cfg, (!out.is_empty()).then_some((a.png_run, &mut trace)))
        .with_context(|| format!("{}", a.table.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if !out.is_empty() {
        let title = format!(
            "simulate fastrack: Dubins car behind a point planner, run {}, {:?} disturbance",
            a.png_run, cfg.disturbance
        );
        let fig = crate::picture::fastrack::WorldRun { title, trace: &trace, level: report.level, teb: report.teb };
        crate::picture::save(&fig, &out)?;
    }
    let title = format!(
        "fastrack: {} runs in {:.0} x {:.0} m worlds with {} boxes, {:?} disturbance",
        report.runs, cfg.size[0], cfg.size[1], cfg.obstacles, cfg.disturbance
    );
    print_world_report(&report, &title, a.format, wall);
    Ok(if report.collisions == 0 && report.left_table == 0 { Outcome::Success } else { Outcome::Shortfall })
}

/// A 2D planning study's report (the Dubins car's and the 5D car's).
fn print_world_report(report: &reachtab_studies::world::WorldReport, title: &str, format: Format, wall: f64) {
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

fn fastrack_quad(a: &Args, x: &TableFile) -> anyhow::Result<Outcome> {
    use reachtab_studies::fastrack::quad_world::run_quad_worlds;
    use reachtab_studies::world::{RunTrace, WorldConfig};
    let z_path = a.table_z.as_ref().context(
        "the quadrotor needs its z chain: --table-z TABLE (from specs/fastrack_quad10d_z.toml), with --table the x chain",
    )?;
    let y = a.table_y.as_ref().map(TableFile::open).transpose()?;
    let z = TableFile::open(z_path)?;
    let (tx, tz) = (x.table(), z.table());
    let ty = y.as_ref().map_or(tx, |f| f.table());
    let cfg = WorldConfig::<3> {
        runs: a.runs,
        seed: a.seed,
        disturbance: a.adversary.disturbance(),
        obstacles: a.obstacles.unwrap_or(12),
        margin: a.margin,
        ..WorldConfig::<3>::default()
    };
    let mut trace = RunTrace::<3>::default();
    let t0 = Instant::now();
    let out = Outputs::new(a.png.as_deref(), a.svg.as_deref());
    let report = run_quad_worlds([&tx, &ty, &tz], &cfg, (!out.is_empty()).then_some((a.png_run, &mut trace)))
        .with_context(|| format!("{} / {}", a.table.display(), z_path.display()))?;
    let wall = t0.elapsed().as_secs_f64();
    if !out.is_empty() {
        let title = format!(
            "simulate fastrack: 10D quadrotor behind a point planner, run {}, {:?} disturbance",
            a.png_run, cfg.disturbance
        );
        let fig =
            crate::picture::fastrack::RoomRun { title, trace: &trace, inflate: report.level.map(|l| l + cfg.margin) };
        crate::picture::save(&fig, &out)?;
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
