//! `reachtab simulate fastrack`: trackers behind planners, in open space and random worlds.

use crate::picture::Canvas;
use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_runtime::TableFile;
use std::path::{Path, PathBuf};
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
/// The 5D car against an adversarial Dubins planner in open space (no world yet): the closed
/// loop of `reachtab_studies::fastrack::car`.
fn fastrack_car(a: &Args, table: &reachtab_runtime::Table<'_>) -> anyhow::Result<Outcome> {
    use reachtab_studies::fastrack::car::run_car_study;
    use reachtab_studies::fastrack::{Adversary, StudyConfig};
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
fn draw_room(trace: &reachtab_studies::world::RunTrace<3>, inflate: [f64; 3], path: &Path) -> anyhow::Result<()> {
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
        for win in trace.vehicle.windows(2) {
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

fn draw_world(trace: &reachtab_studies::world::RunTrace, level: f64, teb: f64, path: &Path) -> anyhow::Result<()> {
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
    for win in trace.vehicle.windows(2) {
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
