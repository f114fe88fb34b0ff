//! `reachtab simulate acc`: the safe ACC of Magdici & Althoff behind real NGSIM US-101
//! leaders, with the table's worst-corner `d_safe` in the emergency switch.

use crate::picture::Outputs;
use crate::{Format, Outcome};
use anyhow::Context;
use rayon::prelude::*;
use reachtab_runtime::TableFile;
use reachtab_runtime::acc::SafeDistanceTable;
use reachtab_studies::acc::ngsim::{self, Leader, Raw};
use reachtab_studies::acc::{AccConfig, Controller, FollowerStats, RunStats, Trace, run};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The shipped 20-leader subset (data/ngsim_us101_subset/README.md).
const EMBEDDED: &str = include_str!("../../data/ngsim_us101_subset/leaders.csv");
const EMBEDDED_NAME: &str = "<embedded data/ngsim_us101_subset/leaders.csv>";

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ControllerArg {
    /// The MPC on jerk under the emergency switch (the paper's).
    Mpc,
    /// PI on a constant-time-headway spacing (1.5 s, 2 m), no switch.
    Pi,
    /// The intelligent driver model (1.5 s, 2 m, 1 and 1.5 m/s²), no switch.
    Idm,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CheckArg {
    /// The whole step against a leader braking at any instant.
    Exact,
    /// The paper's: sample times only, the leader at constant speed over the step.
    Paper,
}

#[derive(clap::Args)]
pub struct Args {
    /// A safe-distance table (from specs/acc_mixed.toml or specs/acc_full.toml).
    #[arg(long)]
    table: PathBuf,
    /// NGSIM CSV files (columns Vehicle_ID, Frame_ID, Local_Y in feet; more are ignored);
    /// repeat for several [default: the shipped 20-vehicle subset]. A vehicle in several files
    /// is taken from the one with the most rows.
    #[arg(long)]
    data: Vec<PathBuf>,
    /// Use at most this many leaders (by Vehicle_ID) [default: all].
    #[arg(long)]
    leaders: Option<usize>,
    /// Leaders shorter than this after smoothing (s) are skipped.
    #[arg(long, default_value_t = 20.0)]
    min_seconds: f64,
    /// The host's controller.
    #[arg(long, value_enum, default_value = "mpc")]
    controller: ControllerArg,
    /// Sudden full brakes to standstill added to each leader at random times.
    #[arg(long, default_value_t = 0)]
    brakes: usize,
    /// ACC followers behind each leader, each following the one ahead.
    #[arg(long, default_value_t = 1)]
    platoon: usize,
    /// The switch's check: `exact` (the whole step, the leader braking at any instant) or
    /// `paper` (the leader at constant speed over the step, the gap checked at the sample
    /// only; for comparison with the paper, not safe between samples).
    #[arg(long, value_enum, default_value = "exact")]
    check: CheckArg,
    /// Seed of the starts and the brakes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// Draw one leader's run over time: speeds, gap with d_safe, acceleration, jerk.
    #[arg(long)]
    png: Option<PathBuf>,
    /// The same picture as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Which leader to draw (Vehicle_ID) [default: the first].
    #[arg(long)]
    png_leader: Option<u32>,
}

#[derive(Serialize)]
struct Json {
    vehicles: usize,
    skipped_short: usize,
    controller: &'static str,
    check: &'static str,
    profile: &'static str,
    brakes: usize,
    followers: usize,
    seed: u64,
    duration_s: f64,
    collisions: usize,
    min_gap: f64,
    violations: u64,
    emergency_fraction: f64,
    mean_jerk: f64,
    std_jerk: f64,
    mean_ds: f64,
    std_ds: f64,
    mean_gap: f64,
    std_gap: f64,
    lead_accel_out_of_bounds: u64,
    lead_samples: u64,
    check_ns_median: f64,
    mpc_ms_median: Option<f64>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    platoon: Vec<Position>,
    wall_s: f64,
}

/// One place in the platoon, over all leaders.
#[derive(Serialize)]
struct Position {
    follower: usize,
    std_ds: f64,
    max_abs_ds: f64,
    mean_gap: f64,
    emergency_fraction: f64,
    std_jerk: f64,
}

/// Reads, deduplicates and smooths the leaders: (leaders by id, skipped as too short).
fn leaders(files: &[PathBuf], min_seconds: f64) -> anyhow::Result<(Vec<Leader>, usize)> {
    let mut raws: BTreeMap<u32, Raw> = BTreeMap::new();
    let mut add = |list: Vec<Raw>| {
        for r in list {
            match raws.get(&r.id) {
                Some(old) if old.y.len() >= r.y.len() => {}
                _ => {
                    raws.insert(r.id, r);
                }
            }
        }
    };
    if files.is_empty() {
        add(ngsim::parse(EMBEDDED, Path::new(EMBEDDED_NAME))?);
    }
    for f in files {
        add(ngsim::read_file(f)?);
    }
    let mut out = Vec::new();
    let mut skipped = 0;
    for r in raws.values() {
        match ngsim::smooth(r) {
            Some(l) if l.a.len() as f64 * ngsim::DT >= min_seconds => out.push(l),
            _ => skipped += 1,
        }
    }
    Ok((out, skipped))
}

fn median(v: &mut [u32]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable();
    f64::from(v[v.len() / 2])
}

pub fn run_cli(args: Args) -> anyhow::Result<Outcome> {
    let start = Instant::now();
    anyhow::ensure!(args.platoon >= 1 && args.platoon <= 20, "--platoon: 1 to 20 followers");
    anyhow::ensure!(args.brakes <= 100, "--brakes: at most 100 per leader");
    anyhow::ensure!(args.min_seconds.is_finite() && args.min_seconds >= 3.0, "--min-seconds: at least 3");
    let file = TableFile::open(&args.table).with_context(|| format!("{}", args.table.display()))?;
    let table = file.table();
    let sd = SafeDistanceTable::from_table(&table).with_context(|| format!("{}", args.table.display()))?;
    let (mut all, skipped) = leaders(&args.data, args.min_seconds)?;
    if let Some(n) = args.leaders {
        all.truncate(n);
    }
    anyhow::ensure!(!all.is_empty(), "no leader of at least {} s in the data", args.min_seconds);
    let cfg = AccConfig {
        controller: match args.controller {
            ControllerArg::Mpc => Controller::Mpc,
            ControllerArg::Pi => Controller::Pi,
            ControllerArg::Idm => Controller::Idm,
        },
        brakes: args.brakes,
        followers: args.platoon,
        seed: args.seed,
        rule: match args.check {
            CheckArg::Exact => reachtab_runtime::acc::switch::Rule::Exact,
            CheckArg::Paper => reachtab_runtime::acc::switch::Rule::Paper,
        },
        ..AccConfig::default()
    };
    let runs: Vec<RunStats> =
        all.par_iter().enumerate().map(|(i, l)| run(&sd, l, &cfg, i as u64, None)).collect::<Result<_, _>>()?;
    let out = Outputs::new(args.png.as_deref(), args.svg.as_deref());
    if !out.is_empty() {
        let (i, l) = match args.png_leader {
            Some(id) => all
                .iter()
                .enumerate()
                .find(|(_, l)| l.id == id)
                .with_context(|| format!("--png-leader {id}: no such leader among those run"))?,
            None => (0, &all[0]),
        };
        let mut trace = Trace::default();
        let r = run(&sd, l, &cfg, i as u64, Some(&mut trace))?;
        let f = &r.followers[0];
        let fig = crate::picture::acc::AccRun {
            title: format!("Safe ACC ({}) behind NGSIM US-101 vehicle {}", cfg.controller.name(), l.id),
            subtitle: format!(
                "{} profile; {} s; {} brakes added; emergency {:.1}% of the time; closest gap {:.2} m{}",
                sd.model().params().profile.name(),
                r.duration_s,
                args.brakes,
                100.0 * f.emergency_ticks as f64 / f.ticks.max(1) as f64,
                f.min_gap,
                if f.collided { "; COLLISION" } else { "" }
            ),
            trace: &trace,
        };
        crate::picture::save(&fig, &out)?;
        eprintln!("drew {} (vehicle {})", out.describe(), l.id);
    }
    // Totals over every follower of every run.
    let mut total = FollowerStats { min_gap: f64::INFINITY, ..FollowerStats::default() };
    let mut by_pos: Vec<FollowerStats> = vec![FollowerStats::default(); args.platoon];
    let (mut collisions, mut oob, mut samples, mut duration) = (0, 0, 0, 0.0);
    let (mut check, mut mpc): (Vec<u32>, Vec<u32>) = (Vec::new(), Vec::new());
    for r in &runs {
        collisions += usize::from(r.followers.iter().any(|f| f.collided));
        oob += r.lead_accel_out_of_bounds;
        samples += r.lead_samples;
        duration += r.duration_s;
        check.extend(&r.check_ns);
        mpc.extend(&r.mpc_ns);
        for (p, f) in by_pos.iter_mut().zip(&r.followers) {
            for (a, b) in [(&mut total, f), (p, f)] {
                a.ticks += b.ticks;
                a.violations += b.violations;
                a.emergency_ticks += b.emergency_ticks;
                a.jerk.merge(&b.jerk);
                a.ds.merge(&b.ds);
                a.gap.merge(&b.gap);
                a.max_abs_ds = a.max_abs_ds.max(b.max_abs_ds);
            }
            total.min_gap = total.min_gap.min(f.min_gap);
        }
    }
    let frac = |f: &FollowerStats| f.emergency_ticks as f64 / f.ticks.max(1) as f64;
    let j = Json {
        vehicles: runs.len(),
        skipped_short: skipped,
        controller: cfg.controller.name(),
        check: if args.check == CheckArg::Exact { "exact" } else { "paper" },
        profile: sd.model().params().profile.name(),
        brakes: args.brakes,
        followers: args.platoon,
        seed: args.seed,
        duration_s: duration,
        collisions,
        min_gap: total.min_gap,
        violations: total.violations,
        emergency_fraction: frac(&total),
        mean_jerk: total.jerk.mean(),
        std_jerk: total.jerk.std(),
        mean_ds: total.ds.mean(),
        std_ds: total.ds.std(),
        mean_gap: total.gap.mean(),
        std_gap: total.gap.std(),
        lead_accel_out_of_bounds: oob,
        lead_samples: samples,
        check_ns_median: median(&mut check),
        mpc_ms_median: (!mpc.is_empty()).then(|| median(&mut mpc) * 1e-6),
        platoon: if args.platoon > 1 {
            by_pos
                .iter()
                .enumerate()
                .map(|(i, p)| Position {
                    follower: i + 1,
                    std_ds: p.ds.std(),
                    max_abs_ds: p.max_abs_ds,
                    mean_gap: p.gap.mean(),
                    emergency_fraction: frac(p),
                    std_jerk: p.jerk.std(),
                })
                .collect()
        } else {
            Vec::new()
        },
        wall_s: start.elapsed().as_secs_f64(),
    };
    match args.format {
        Format::Json => println!("{}", serde_json::to_string(&j)?),
        Format::Text => {
            println!(
                "{} leaders ({} skipped as shorter than {} s), {} follower(s) each, {} controller, {} profile, {} brakes added: {:.0} s simulated",
                j.vehicles,
                j.skipped_short,
                args.min_seconds,
                j.followers,
                j.controller,
                j.profile,
                j.brakes,
                j.duration_s
            );
            println!(
                "collisions {}, closest gap {:.3} m, nominal input applied while the check failed {} times, emergency {:.2}% of the time",
                j.collisions,
                j.min_gap,
                j.violations,
                100.0 * j.emergency_fraction
            );
            println!(
                "jerk mean {:.3} sd {:.3} m/s³; gap - d_safe mean {:.3} sd {:.3} m; gap mean {:.2} sd {:.2} m",
                j.mean_jerk, j.std_jerk, j.mean_ds, j.std_ds, j.mean_gap, j.std_gap
            );
            println!(
                "leader accelerations outside [{}, 10] m/s²: {} of {} samples; check {:.0} ns, MPC {} (medians); {:.2} s wall",
                sd.model().params().lead_min_accel,
                j.lead_accel_out_of_bounds,
                j.lead_samples,
                j.check_ns_median,
                j.mpc_ms_median.map_or("-".into(), |m| format!("{m:.3} ms")),
                j.wall_s
            );
            for p in &j.platoon {
                println!(
                    "  follower {}: sd(gap - d_safe) {:.3} m, max |gap - d_safe| {:.2} m, emergency {:.2}%, sd jerk {:.3}",
                    p.follower,
                    p.std_ds,
                    p.max_abs_ds,
                    100.0 * p.emergency_fraction,
                    p.std_jerk
                );
            }
        }
    }
    Ok(if collisions > 0 { Outcome::Shortfall } else { Outcome::Success })
}
