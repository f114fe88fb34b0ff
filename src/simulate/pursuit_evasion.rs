//! `reachtab simulate pursuit-evasion`: the air3D supervisor against a pursuer.

use crate::picture::Canvas;
use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_runtime::TableFile;
use reachtab_studies::pursuit_evasion::{
    Evader, MpcSettings, Pursuer, StartSet, StudyConfig, TrialTrace, run_study, trace_trial,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
pub struct Args {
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
pub fn run(a: Args) -> anyhow::Result<Outcome> {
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
