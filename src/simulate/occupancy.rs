//! `reachtab simulate occupancy`: Monte-Carlo runs of an occupancy table's nonlinear closed
//! loop (the table's vehicle, reference, initial set and noise), each body checked against
//! the table's polygons at every substep, and the scene's verdict from the run-time check.

use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_precompute::occupancy_spec::{MonteCarlo, Recorded, monte_carlo};
use reachtab_precompute::reach::Vehicle;
use reachtab_runtime::TableFile;
use reachtab_runtime::occupancy::{Cause, OccupancyTable, Pose, Road, Verdict, first_conflict};
use serde::Serialize;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// An occupancy table (from specs/occupancy/*.toml).
    #[arg(long)]
    table: PathBuf,
    /// Runs: the initial set's 64 vertices first, then uniform samples.
    #[arg(long, default_value_t = 10_000)]
    runs: usize,
    /// Seed of the initial states and noise signals.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// RK4 substeps per interval (the body is checked at each).
    #[arg(long, default_value_t = 10)]
    substeps: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// Draw the occupancy with the reference, the scene and 50 of the runs' paths.
    #[arg(long)]
    png: Option<PathBuf>,
    /// The same picture as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Draw the stored state sets projected onto (β, ψ), (ψ', v) and (s_x, s_y) with the
    /// initial set and 50 of the runs (the paper's Fig. 6).
    #[arg(long, value_name = "FILE")]
    png_states: Option<PathBuf>,
}

#[derive(Serialize)]
struct AreaRatio {
    t: f64,
    ratio: f64,
}

#[derive(Serialize)]
struct SceneVerdict {
    /// `"safe"` or `"may collide"`.
    verdict: &'static str,
    /// The first interval that may collide or leave the road, with its times and cause.
    #[serde(skip_serializing_if = "Option::is_none")]
    interval: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    t0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    t1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    cause: Option<&'static str>,
    road: [f64; 2],
}

#[derive(Serialize)]
struct Report {
    table: String,
    runs: usize,
    contained: f64,
    max_outside_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    worst_run: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    worst_t: Option<f64>,
    area_ratio: Vec<AreaRatio>,
    substeps: usize,
    scene: SceneVerdict,
    wall_time_s: f64,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    anyhow::ensure!(args.runs >= 1, "--runs: at least 1");
    anyhow::ensure!((1..=1000).contains(&args.substeps), "--substeps: 1 to 1000");
    let file = TableFile::open(&args.table).with_context(|| format!("{}", args.table.display()))?;
    let table = file.table();
    let t = OccupancyTable::new(&table).with_context(|| format!("{}", args.table.display()))?;
    let start = std::time::Instant::now();
    let owned = Loop::of(&t);
    let rec = owned.recorded();
    let mc: MonteCarlo = monte_carlo(&rec, args.runs, args.seed, args.substeps);
    let wall = start.elapsed().as_secs_f64();
    let road = Road {
        y_min: table.scalar("road_lo").unwrap_or(f64::NEG_INFINITY),
        y_max: table.scalar("road_hi").unwrap_or(f64::INFINITY),
    };
    let others: Vec<_> = crate::picture::occupancy::oncoming(&table).into_iter().collect();
    let verdict = first_conflict(&t, &Pose { x: 0.0, y: 0.0, heading: 0.0 }, &others, &road)
        .map_err(|e| anyhow::anyhow!("the scene's check: {e}"))?;
    let scene = match verdict {
        Verdict::Safe => SceneVerdict {
            verdict: "safe",
            interval: None,
            t0: None,
            t1: None,
            cause: None,
            road: [road.y_min, road.y_max],
        },
        Verdict::Conflict { interval, t0, t1, cause } => SceneVerdict {
            verdict: "may collide",
            interval: Some(interval),
            t0: Some(t0),
            t1: Some(t1),
            cause: Some(match cause {
                Cause::Road => "road",
                Cause::Other(_) => "oncoming car",
            }),
            road: [road.y_min, road.y_max],
        },
    };
    let report = Report {
        table: args.table.display().to_string(),
        runs: mc.runs,
        contained: mc.contained,
        max_outside_m: mc.max_outside_m,
        worst_run: mc.worst.map(|w| w.0),
        worst_t: mc.worst.map(|w| w.1),
        area_ratio: mc.area_ratio.iter().map(|&(t, ratio)| AreaRatio { t, ratio }).collect(),
        substeps: mc.substeps,
        scene,
        wall_time_s: wall,
    };
    match args.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&report)?),
        Format::Text => {
            println!(
                "{}: {} runs, {} contained ({} of them), farthest outside {:.3e} m",
                report.table,
                report.runs,
                report.contained,
                (report.contained * report.runs as f64).round(),
                report.max_outside_m
            );
            let ratios: Vec<String> = report.area_ratio.iter().map(|a| format!("{} s: {:.2}", a.t, a.ratio)).collect();
            println!("occupancy area over the runs' hull: {}", ratios.join(", "));
            match (report.scene.interval, report.scene.t0, report.scene.t1, report.scene.cause) {
                (Some(k), Some(a), Some(b), Some(c)) => {
                    println!("scene: may collide with the {c} in interval {k} ([{a}, {b}] s)")
                }
                _ => println!("scene: safe (road {:?} and the oncoming car)", report.scene.road),
            }
        }
    }
    let out = crate::picture::Outputs::new(args.png.as_deref(), args.svg.as_deref());
    if !out.is_empty() {
        let paths = reachtab_precompute::occupancy_spec::sample_paths(&rec, 50, args.seed, args.substeps);
        let name = table_name(&args.table);
        let fig = crate::picture::occupancy::OccupancyFigure::from_table(&name, &table, &t, paths);
        crate::picture::save(&fig, &out)?;
        eprintln!("drew {}", out.describe());
    }
    if let Some(path) = &args.png_states {
        let states = reachtab_precompute::occupancy_spec::sample_states(&rec, 50, args.seed, args.substeps);
        let fig = crate::picture::occupancy_states::StatesFigure::from_table(&table_name(&args.table), &t, &states)?;
        let out = crate::picture::Outputs::new(Some(path), None);
        crate::picture::save(&fig, &out)?;
        eprintln!("drew {}", out.describe());
    }
    Ok(if report.contained < 1.0 { Outcome::Shortfall } else { Outcome::Success })
}

/// What the closed loop of an occupancy table needs, owned ([`Recorded`] borrows it).
pub(crate) struct Loop<'a> {
    vehicle: Vehicle,
    r: f64,
    reference: Vec<[f64; 5]>,
    initial: [[f64; 6]; 2],
    noise: [f64; 5],
    polygons: Vec<&'a [[f32; 2]]>,
}

impl<'a> Loop<'a> {
    /// From the table's parameters, reference and polygons.
    pub(crate) fn of(t: &OccupancyTable<'a>) -> Self {
        let p = t.params();
        Self {
            vehicle: Vehicle {
                m: p.m,
                iz: p.iz,
                cf: p.cf,
                cr: p.cr,
                lf: p.lf,
                lr: p.lr,
                k: p.k,
                length: p.length,
                width: p.width,
            },
            r: p.r,
            reference: t.reference().iter().map(|r| [r[1], r[2], r[3], r[4], r[5]]).collect(),
            initial: [p.initial_lo, p.initial_hi],
            noise: p.noise,
            polygons: (0..t.intervals()).filter_map(|k| t.polygon(k)).map(|q| q.vertices()).collect(),
        }
    }

    /// The borrowed form the simulations take.
    pub(crate) fn recorded(&self) -> Recorded<'_> {
        Recorded {
            vehicle: self.vehicle,
            r: self.r,
            reference: &self.reference,
            initial: self.initial,
            noise: self.noise,
            polygons: &self.polygons,
        }
    }
}

fn table_name(p: &std::path::Path) -> String {
    p.file_stem().map_or_else(|| "table".into(), |s| s.to_string_lossy().into_owned())
}
