//! `reachtab solve`: spec -> problem -> solution -> table.

use crate::Outcome;
use anyhow::Context;
use reachtab_precompute::{Problem, SolveOptions};
use std::path::PathBuf;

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
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let problem = Problem::from_file(&args.spec)?;
    let out = args
        .output
        .unwrap_or_else(|| PathBuf::from(format!("{}.rtab", problem.name)));
    let solution = reachtab_precompute::solve(&problem, &SolveOptions { threads: args.threads })?;
    reachtab_precompute::write_table(&problem, &solution, &out)
        .with_context(|| format!("writing {}", out.display()))?;
    if !args.quiet {
        let shape: Vec<String> = problem.grid.axes().iter().map(|a| a.n.to_string()).collect();
        eprintln!(
            "wrote {}: {} on {} grid, status {}, {} steps to t = {}, {:.3} s on {} threads",
            out.display(),
            problem.name,
            shape.join("x"),
            solution.status.name(),
            solution.steps,
            -solution.time_reached + 0.0,
            solution.wall_time_s,
            solution.threads
        );
    }
    Ok(if solution.status.is_success() {
        Outcome::Success
    } else {
        Outcome::Shortfall
    })
}
