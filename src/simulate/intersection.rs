//! `reachtab simulate intersection`: the closed-loop study of Verma & Del Vecchio's
//! intersection (Table I of the paper), with collisions counted in continuous time.

use crate::picture::Outputs;
use crate::{Format, Outcome};
use anyhow::Context;
use reachtab_precompute::capture_spec::slice_area;
use reachtab_runtime::TableFile;
use reachtab_runtime::capture::{CaptureTable, Estimate, Intersection, Rule, Timing};
use reachtab_studies::intersection::{Driver, StudyConfig, Trace, run_study, trace_trial};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum SetsArg {
    /// The paper's: the bad set is checked at the samples only.
    Sampled,
    /// Swept over each step: no overlap between samples (the default).
    Swept,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum DriverArg {
    /// One of the four below per trial.
    Mix,
    /// A constant acceleration drawn in the mode's band.
    Constant,
    /// One end of the band, held.
    Edge,
    /// Between the band's ends, switching at random samples.
    Switching,
    /// The band end that aims vehicle 2 at vehicle 1's arrival, each sample.
    Adversarial,
}

#[derive(clap::Args)]
pub struct Args {
    /// A capture-set table (from specs/intersection*.toml) whose parameters, timing and delay
    /// to use [default: the paper's parameters, swept sets, no delay].
    #[arg(long)]
    table: Option<PathBuf>,
    /// Number of trials.
    #[arg(long, default_value_t = 1000)]
    trials: usize,
    /// Seed of the starts and drivers.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Samples between deciding vehicle 1's input and applying it [default: the table's, or 0].
    #[arg(long)]
    delay_steps: Option<usize>,
    /// Use the paper's rule with K-step prediction instead of the exact delay-aware override.
    #[arg(long, value_name = "K")]
    predict: Option<usize>,
    /// Which capture sets the override uses [default: the table's, or swept].
    #[arg(long, value_enum)]
    sets: Option<SetsArg>,
    /// Vehicle 2's drivers (always inside their mode's band).
    #[arg(long, value_enum, default_value = "mix")]
    driver: DriverArg,
    /// Vehicle 1's nominal speed (mm/s).
    #[arg(long, default_value_t = 500.0)]
    nominal_speed: f64,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: Format,
    /// Draw one trial over the (p1, p2) slices of C{A,B}, C{A} and C{B} (left to right, each
    /// panel titled, a legend for every colour and marker) at the speeds and inputs in flight
    /// of its first override (or its start).
    #[arg(long)]
    png: Option<PathBuf>,
    /// The same picture as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Which trial to draw [default: the first with an override].
    #[arg(long)]
    png_trial: Option<usize>,
}

#[derive(Serialize)]
struct Json {
    trials: usize,
    collisions: usize,
    sample_collisions: usize,
    capture_entries: usize,
    overrides: usize,
    override_samples: usize,
    trials_overridden: usize,
    #[serde(rename = "estimated_A")]
    estimated_a: usize,
    #[serde(rename = "estimated_B")]
    estimated_b: usize,
    #[serde(rename = "estimated_AB")]
    estimated_ab: usize,
    wrong_estimates: usize,
    estimator_faults: usize,
    min_clearance_mm: Option<f64>,
    sets: &'static str,
    rule: String,
    delay_steps: usize,
    driver: &'static str,
    seed: u64,
    simulated_s: f64,
    slice_area_m2: SliceAreas,
    wall_s: f64,
}

#[derive(Serialize)]
struct SliceAreas {
    v1: f64,
    v2: f64,
    position_mm: [f64; 2],
    #[serde(rename = "AB")]
    ab: f64,
    #[serde(rename = "A")]
    a: f64,
    #[serde(rename = "B")]
    b: f64,
    reduction_a: f64,
    reduction_b: f64,
}

const SLICE: [f64; 2] = [600.0, 600.0];
const DOMAIN: [f64; 2] = [-3000.0, 500.0];

pub fn run(a: Args) -> anyhow::Result<Outcome> {
    let (model, timing, delay, tolerance) = match &a.table {
        Some(path) => {
            let file = TableFile::open(path)?;
            let c = CaptureTable::from_table(&file.table()).with_context(|| format!("{}", path.display()))?;
            anyhow::ensure!(
                c.window() + 2 == reachtab_studies::intersection::WINDOW_POSITIONS,
                "{}: the study's estimator has the paper's window of 20 samples, the table {}",
                path.display(),
                c.window()
            );
            (*c.model(), c.timing(), c.delay(), c.tolerance())
        }
        None => (Intersection::paper(), Timing::Swept, 0, 1e-6),
    };
    let timing = match a.sets {
        Some(SetsArg::Sampled) => Timing::Sampled,
        Some(SetsArg::Swept) => Timing::Swept,
        None => timing,
    };
    let delay = a.delay_steps.unwrap_or(delay);
    anyhow::ensure!(delay <= reachtab_runtime::capture::MAX_DELAY, "--delay-steps: at most 8");
    anyhow::ensure!(a.trials > 0, "--trials must be at least 1");
    anyhow::ensure!(
        a.nominal_speed.is_finite() && (model.vmin()..=model.vmax()).contains(&a.nominal_speed),
        "--nominal-speed must lie in [{}, {}] mm/s",
        model.vmin(),
        model.vmax()
    );
    if let Some(i) = a.png_trial {
        anyhow::ensure!(i < a.trials, "--png-trial {i}: there are {} trials", a.trials);
    }
    let rule = match a.predict {
        Some(k) => {
            anyhow::ensure!((1..=16).contains(&k), "--predict: 1 to 16 samples");
            Rule::Predict { steps: k }
        }
        None => Rule::Exact,
    };
    let driver = match a.driver {
        DriverArg::Mix => Driver::Mix,
        DriverArg::Constant => Driver::Constant,
        DriverArg::Edge => Driver::Edge,
        DriverArg::Switching => Driver::Switching,
        DriverArg::Adversarial => Driver::Adversarial,
    };
    let cfg = StudyConfig {
        model,
        timing,
        rule,
        delay,
        trials: a.trials,
        seed: a.seed,
        nominal_speed: a.nominal_speed,
        driver,
        tolerance,
    };
    let started = Instant::now();
    let r = run_study(&cfg).map_err(anyhow::Error::msg)?;
    let flight = vec![0.0f64.clamp(model.u_low(), model.u_high()); delay];
    let areas = Estimate::ALL.map(|e| slice_area(&model, e, timing, SLICE, &flight, DOMAIN[0], DOMAIN[1], 10.0));
    let wall = started.elapsed().as_secs_f64();
    let rule_name = match rule {
        Rule::Exact => "exact".to_string(),
        Rule::Predict { steps } => format!("predict {steps}"),
    };
    let reduction = |x: f64| if areas[0] > 0.0 { 1.0 - x / areas[0] } else { 0.0 };
    let j = Json {
        trials: r.trials,
        collisions: r.collisions,
        sample_collisions: r.sample_collisions,
        capture_entries: r.capture_entries,
        overrides: r.overrides,
        override_samples: r.override_samples,
        trials_overridden: r.trials_overridden,
        estimated_a: r.estimated_a,
        estimated_b: r.estimated_b,
        estimated_ab: r.estimated_ab,
        wrong_estimates: r.wrong_estimates,
        estimator_faults: r.faults,
        min_clearance_mm: r.min_clearance.is_finite().then_some(r.min_clearance),
        sets: timing.name(),
        rule: rule_name.clone(),
        delay_steps: delay,
        driver: driver.name(),
        seed: a.seed,
        simulated_s: r.samples as f64 * model.dt(),
        slice_area_m2: SliceAreas {
            v1: SLICE[0],
            v2: SLICE[1],
            position_mm: DOMAIN,
            ab: areas[0],
            a: areas[1],
            b: areas[2],
            reduction_a: reduction(areas[1]),
            reduction_b: reduction(areas[2]),
        },
        wall_s: wall,
    };
    match a.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&j)?),
        Format::Text => {
            let rule_text = match rule {
                Rule::Exact if delay > 0 => format!("exact override, delay-aware ({delay} inputs in flight)"),
                Rule::Exact => "exact override".to_string(),
                Rule::Predict { steps } if delay > 0 => {
                    format!("the paper's rule, {steps}-step prediction, delay {delay} (not delay-aware)")
                }
                Rule::Predict { steps } => format!("the paper's rule, {steps}-step prediction"),
            };
            println!(
                "{} trials ({:.0} s simulated, {} drivers, seed {}), {} sets, {}:",
                r.trials,
                j.simulated_s,
                driver.name(),
                a.seed,
                timing.name(),
                rule_text
            );
            println!(
                "  collisions {} (overlap at any instant; {} at a sample), capture-set entries {}",
                r.collisions, r.sample_collisions, r.capture_entries
            );
            let approach = if r.min_clearance >= 0.0 {
                format!("closest approach {:.2} mm (one of the two always outside the area by that)", r.min_clearance)
            } else {
                format!("deepest overlap {:.2} mm (both in the area by that)", -r.min_clearance)
            };
            println!(
                "  overrides {} ({} samples) in {} trials; {approach}",
                r.overrides, r.override_samples, r.trials_overridden
            );
            println!(
                "  estimates: {{A}} {}, {{B}} {}, stayed {{A,B}} {}; wrong {}; estimator faults {}",
                r.estimated_a, r.estimated_b, r.estimated_ab, r.wrong_estimates, r.faults
            );
            println!(
                "  (p1, p2) slice at v1 = v2 = 600 mm/s{} over [-3000, 500]²: C{{A,B}} {:.3} m², C{{A}} {:.3} m² (-{:.0}%), C{{B}} {:.3} m² (-{:.0}%)",
                if delay > 0 { ", zero inputs in flight," } else { "" },
                areas[0],
                areas[1],
                100.0 * reduction(areas[1]),
                areas[2],
                100.0 * reduction(areas[2])
            );
            println!("  {wall:.2} s");
        }
    }
    let out = Outputs::new(a.png.as_deref(), a.svg.as_deref());
    if !out.is_empty() {
        let pick = match a.png_trial {
            Some(i) => i,
            None => (0..a.trials.min(200))
                .find(|&i| trace_trial(&cfg, i).is_ok_and(|t| t.overridden.iter().any(|&o| o)))
                .unwrap_or(0),
        };
        let t = trace_trial(&cfg, pick).map_err(anyhow::Error::msg)?;
        draw("simulate intersection", &model, timing, delay, &t, &out)?;
        eprintln!("drew trial {pick} ({} driver, true mode {}) to {}", driver.name(), t.mode.name(), out.describe());
    }
    Ok(if r.collisions > 0 { Outcome::Shortfall } else { Outcome::Success })
}

fn draw(name: &str, m: &Intersection, timing: Timing, delay: usize, t: &Trace, out: &Outputs) -> anyhow::Result<()> {
    let at = t.overridden.iter().position(|&o| o).unwrap_or(0);
    let x_at = t.states.get(at).copied().unwrap_or([0.0, 500.0, 0.0, 500.0]);
    let flight: Vec<f64> = t.in_flight.get(at).map(|f| f[..delay].to_vec()).unwrap_or_default();
    draw_slices(name, m, timing, [x_at[1], x_at[3]], &flight, Some(t), out)
}

/// The `(p1, p2)` slices of C{A,B}, C{A} and C{B} (left to right) at `speeds` and `in_flight`
/// over [-3, 1] m on each path, with a trial's trajectory when given (`inspect` draws them
/// alone).
pub fn draw_slices(
    name: &str,
    m: &Intersection,
    timing: Timing,
    speeds: [f64; 2],
    flight: &[f64],
    trace: Option<&Trace>,
    out: &Outputs,
) -> anyhow::Result<()> {
    crate::picture::save(&crate::picture::capture::CaptureSlices::new(name, m, timing, speeds, flight, trace), out)
}

/// [`draw_slices`] without a trial, as PNG bytes.
pub fn slices_png(
    name: &str,
    m: &Intersection,
    timing: Timing,
    speeds: [f64; 2],
    flight: &[f64],
) -> anyhow::Result<Vec<u8>> {
    crate::picture::png_bytes(&crate::picture::capture::CaptureSlices::new(name, m, timing, speeds, flight, None))
}
