//! `reachtab solve`: spec -> problem -> solution -> table, with a progress bar, periodic
//! checkpoints, Ctrl-C that leaves a resumable checkpoint, and `--resume`.

use crate::Outcome;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use reachtab_precompute::acc_spec::{self, SafeDistanceProblem};
use reachtab_precompute::capture_spec::{self, CaptureProblem};
use reachtab_precompute::occupancy_spec::{self, OccupancyProblem};
use reachtab_precompute::problem::AnyProblem;
use reachtab_precompute::{Control, Observer, Problem, Progress, RunInfo, SolveOptions, SolveState, checkpoint};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(clap::Args)]
pub struct Args {
    /// The spec (TOML).
    spec: PathBuf,
    /// Output table [default: <name>.rtab in the current directory].
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Worker threads [default: the spec's `solve.threads`; 0 there means one per core].
    #[arg(long)]
    threads: Option<usize>,
    /// Continue from the checkpoint `<output>.ckpt` left by an interrupted solve.
    #[arg(long)]
    resume: bool,
    /// Print nothing but errors (no progress bar).
    #[arg(short, long)]
    quiet: bool,
}

/// Draws simulated time, steps and ETA on stderr (hidden when stderr is not a terminal).
struct Bar {
    bar: ProgressBar,
}

impl Observer for Bar {
    fn started(&mut self, info: &RunInfo) {
        self.bar.set_length((info.horizon * 1000.0).round() as u64);
        self.bar.set_message(format!(
            "dt {:.2e} s, {} nodes, {:.1} MiB",
            info.dt,
            info.nodes,
            info.memory_bytes as f64 / (1 << 20) as f64
        ));
    }
    fn stepped(&mut self, p: &Progress) {
        self.bar.set_position((p.tau * 1000.0).round() as u64);
        self.bar.set_prefix(format!("step {:>6}  max|dV| {:.2e}", p.steps, p.max_change));
    }
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let problem = match AnyProblem::from_file(&args.spec)? {
        AnyProblem::Grid(p) => *p,
        AnyProblem::Capture(p) => return solve_capture(&args, &p),
        AnyProblem::SafeDistance(p) => return solve_safe_distance(&args, &p),
        AnyProblem::Occupancy(p) => return solve_occupancy(&args, &p),
    };
    let out = args.output.unwrap_or_else(|| PathBuf::from(format!("{}.rtab", problem.name)));
    let ckpt = checkpoint::path_for(&out);
    let resume: Option<SolveState> = if args.resume {
        let s = checkpoint::read(&problem, &ckpt).with_context(|| format!("cannot resume from {}", ckpt.display()))?;
        if !args.quiet {
            eprintln!("resuming from {} at t = -{} after {} steps", ckpt.display(), s.tau, s.steps);
        }
        Some(s)
    } else {
        None
    };

    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        // A second handler cannot be installed (tests call run twice in one process); then
        // Ctrl-C simply ends the process, which the atomic writer makes harmless.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    let draw = !args.quiet && std::io::stderr().is_terminal();
    let bar = ProgressBar::with_draw_target(
        Some(0),
        if draw { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() },
    );
    bar.set_style(
        ProgressStyle::with_template("{prefix}  [{bar:30}] t = -{pos}/{len} ms  {elapsed} < {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let mut observer = Bar { bar: bar.clone() };
    let every = problem.settings.checkpoint_every;
    let mut save = |s: &SolveState| save_checkpoint(&problem, s, &ckpt);
    let mut control = Control {
        observer: &mut observer,
        interrupt: Some(&interrupt),
        checkpoint: Some((every, &mut save)),
        simd: None,
    };
    let solution =
        reachtab_precompute::solve_with(&problem, &SolveOptions { threads: args.threads }, resume, &mut control)?;
    bar.finish_and_clear();

    if solution.status == reachtab_precompute::SolveStatus::Interrupted {
        eprintln!(
            "interrupted at t = -{} after {} steps; checkpoint {} (continue with --resume)",
            solution.state.tau,
            solution.state.steps,
            ckpt.display()
        );
        return Ok(Outcome::Shortfall);
    }
    if !args.quiet {
        let shape: Vec<String> = problem.grid.axes().iter().map(|a| a.n.to_string()).collect();
        let mut line = format!(
            "solved {} on {} grid: status {}, {} steps to t = {}, {:.3} s on {} threads, {:.1} MiB",
            problem.name,
            shape.join("x"),
            solution.status.name(),
            solution.state.steps,
            -solution.state.tau + 0.0,
            solution.wall_time_s,
            solution.info.threads,
            solution.info.memory_bytes as f64 / (1 << 20) as f64,
        );
        if let Some((at, residual)) = solution.converged {
            line += &format!(", converged at t = -{at} (residual {residual:.2e})");
        }
        eprintln!("{line}");
        if let Some(t) = &problem.tracking
            && let Ok(b) = reachtab_precompute::tracking::bound(&problem.job(), t, &solution)
        {
            let axes: Vec<String> = b.per_axis.iter().map(|(n, v)| format!("{n} {v:.4}")).collect();
            eprintln!(
                "tracking-error bound {:.4} (per axis: {}); from r = 0: {:.4}; clearance {} cells",
                b.teb,
                axes.join(", "),
                b.value_at_origin,
                b.clearance_cells
            );
            if let Some(w) = reachtab_precompute::tracking::pinned_warning(&problem.job(), &b) {
                eprintln!("{w}");
            }
        }
    }
    match reachtab_precompute::write_table(&problem, &solution, &out) {
        Ok(()) => {}
        // A diverged solve: exit 1, nothing at the output path, and the last checkpoint (if
        // one was written before the value went bad) kept for diagnosis.
        Err(reachtab_precompute::TableError::NonFinite(bad)) => {
            eprintln!("error: {} not written: {bad}", out.display());
            if ckpt.exists() {
                eprintln!("the last checkpoint before it is kept: {}", ckpt.display());
            }
            return Ok(Outcome::Shortfall);
        }
        // A tracking solve whose value gives no bound: a numerical shortfall (exit 1), and
        // nothing is written.
        Err(reachtab_precompute::TableError::Bound(e)) => {
            eprintln!("error: {} not written: {e}", out.display());
            if ckpt.exists() {
                let _ = std::fs::remove_file(&ckpt);
            }
            return Ok(Outcome::Shortfall);
        }
        Err(e) => return Err(anyhow::Error::new(e).context(format!("writing {}", out.display()))),
    }
    if ckpt.exists() {
        let _ = std::fs::remove_file(&ckpt);
    }
    if !args.quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(if solution.status.is_success() { Outcome::Success } else { Outcome::Shortfall })
}

fn save_checkpoint(problem: &Problem, state: &SolveState, path: &Path) {
    if let Err(e) = checkpoint::write(problem, state, path) {
        eprintln!("warning: checkpoint not written: {}", crate::chain(&e));
    }
}

/// A capture-set spec: check the sets on the spec's domain, record the slice areas, write the
/// table (membership itself is computed from the state at query time).
fn solve_capture(args: &Args, problem: &CaptureProblem) -> anyhow::Result<Outcome> {
    if args.resume {
        anyhow::bail!("--resume: a capture-set spec has no checkpoints (it takes well under a second)");
    }
    let out = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.rtab", problem.name)));
    let solution = capture_spec::solve(problem);
    let t = &problem.table;
    if !args.quiet {
        let [ra, rb] = solution.reductions();
        eprintln!(
            "solved {}: capture sets ({} timing, {} inputs in flight), checked at {} states ({} violations) in {:.3} s",
            problem.name,
            t.timing().name(),
            t.delay(),
            solution.checked,
            solution.violations,
            solution.wall_time_s
        );
        eprintln!(
            "slice (p1, p2) at v1 = {}, v2 = {} mm/s over [{}, {}] mm: area {{A,B}} {:.3} m², {{A}} {:.3} m² (-{:.0}%), {{B}} {:.3} m² (-{:.0}%)",
            problem.slice_speeds[0],
            problem.slice_speeds[1],
            problem.position[0],
            problem.position[1],
            solution.areas[0],
            solution.areas[1],
            100.0 * ra,
            solution.areas[2],
            100.0 * rb
        );
    }
    if solution.violations > 0 {
        eprintln!("error: {} not written: {} states violate nesting", out.display(), solution.violations);
        return Ok(Outcome::Shortfall);
    }
    capture_spec::table_builder(problem, &solution)
        .and_then(|b| b.write(&out))
        .map_err(|e| anyhow::Error::new(e).context(format!("writing {}", out.display())))?;
    if !args.quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(Outcome::Success)
}

/// A safe-distance spec: the closed form at every node, checked for monotonicity and against
/// a fine-step simulation, written only if both hold.
fn solve_safe_distance(args: &Args, problem: &SafeDistanceProblem) -> anyhow::Result<Outcome> {
    if args.resume {
        anyhow::bail!("--resume: a safe-distance spec has no checkpoints (it takes about a second)");
    }
    let out = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.rtab", problem.name)));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or(0)).build()?;
    let solution = pool.install(|| acc_spec::solve(problem));
    let p = problem.model.params();
    let [ah, al] = problem.axes;
    if !args.quiet {
        eprintln!(
            "solved {}: d_safe ({} profile) on {} x {} nodes in {:.3} s; {} nodes against the simulation (largest difference {:.2e} m), {} pairs out of order",
            problem.name,
            p.profile.name(),
            ah.n,
            al.n,
            solution.wall_time_s,
            solution.sim_checked,
            solution.sim_max_error,
            solution.monotone_violations
        );
        let cases: Vec<String> = solution.cases.iter().map(|(k, v)| format!("{k} {v}")).collect();
        eprintln!("closest approach by case (nodes): {}", cases.join(", "));
    }
    if !solution.ok() {
        eprintln!(
            "error: {} not written: the checks failed (tolerance {:.0e} m, no pair out of order)",
            out.display(),
            acc_spec::SIM_TOLERANCE
        );
        return Ok(Outcome::Shortfall);
    }
    acc_spec::table_builder(problem, &solution)
        .and_then(|b| b.write(&out))
        .map_err(|e| anyhow::Error::new(e).context(format!("writing {}", out.display())))?;
    if !args.quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(Outcome::Success)
}

/// An occupancy spec: the maneuver's reachable sets step by step and each interval's
/// occupancy polygon; refused (exit 1, nothing written) when a step's linearization error
/// cannot be bounded.
fn solve_occupancy(args: &Args, problem: &OccupancyProblem) -> anyhow::Result<Outcome> {
    if args.resume {
        anyhow::bail!("--resume: an occupancy spec has no checkpoints (it takes about a second)");
    }
    if args.threads.is_some_and(|t| t > 1) && !args.quiet {
        eprintln!("note: an occupancy solve runs on one thread (its steps depend on each other)");
    }
    let out = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.rtab", problem.name)));
    let draw = !args.quiet && std::io::stderr().is_terminal();
    let bar = ProgressBar::with_draw_target(
        Some(problem.steps as u64),
        if draw { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() },
    );
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let solution = occupancy_spec::solve(problem, |k| bar.set_position(k as u64));
    bar.finish_and_clear();
    let solution = match solution {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {} not written: {e}", out.display());
            return Ok(Outcome::Shortfall);
        }
    };
    if !args.quiet {
        let last = solution.polygons.last().map_or(0.0, |v| occupancy_spec::polygon_area(v));
        eprintln!(
            "solved {}: {} intervals of {} s in {:.3} s ({:.1}x faster than real time), order {}, final occupancy {:.1} m²",
            problem.name,
            problem.steps,
            problem.step,
            solution.wall_time_s,
            problem.duration() / solution.wall_time_s.max(1e-9),
            problem.settings.order,
            last
        );
    }
    occupancy_spec::table_builder(problem, &solution)
        .and_then(|b| b.write(&out))
        .map_err(|e| anyhow::Error::new(e).context(format!("writing {}", out.display())))?;
    if !args.quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(Outcome::Success)
}
