//! `reachtab simulate pursuit-evasion`: the air3D supervisor against a pursuer.

use crate::picture::Outputs;
use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_runtime::TableFile;
use reachtab_studies::pursuit_evasion::{Evader, MpcSettings, Pursuer, StartSet, StudyConfig, run_study, trace_trial};
use std::path::PathBuf;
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
    /// Draw one trial: the two paths around the oval, and V along the trial against alpha1
    /// and alpha2 with the avoidance intervals shaded (legends name every line and marker).
    #[arg(long)]
    png: Option<PathBuf>,
    /// The same picture as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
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
    let out = Outputs::new(a.png.as_deref(), a.svg.as_deref());
    if !out.is_empty() {
        anyhow::ensure!(a.png_trial < a.trials, "--png-trial {} but only {} trials", a.png_trial, a.trials);
        let trace = trace_trial(&table, &cfg, a.png_trial)?;
        let title = format!(
            "simulate pursuit-evasion: trial {} of seed {}, {:?} pursuer, {}",
            a.png_trial,
            cfg.seed,
            cfg.pursuer,
            if cfg.lookahead { "80 ms look-ahead" } else { "no look-ahead" }
        );
        crate::picture::save(&crate::picture::pursuit::PursuitTrial { title, trace: &trace, cfg: &cfg }, &out)?;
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
