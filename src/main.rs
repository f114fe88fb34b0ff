//! `reachtab`: solve specs into tables, inspect tables, query them, simulate controllers on them.
//!
//! Exit codes: 0 ok; 1 a numerical outcome short of success (not converged, interrupted);
//! 2 bad input or I/O. A closed stdout (`| head`) is not an error.

mod batch;
mod export;
mod inspect;
mod labels;
mod picture;
mod query;
mod report;
mod simulate;
mod solve;
mod verify;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Hamilton–Jacobi reachability tables: solve offline, query allocation-free at run time.
#[derive(Parser)]
#[command(name = "reachtab", version, about, max_term_width = 100)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a spec and write its table.
    Solve(solve::Args),
    /// Show what a table is, how it was made, and whether it is intact (exit 2 if not).
    Inspect(inspect::Args),
    /// Value, gradient, optimal control and inside/outside at given states.
    Query(query::Args),
    /// Closed-loop studies: a controller using a table, simulated many times.
    Simulate(simulate::Args),
    /// Write a table's sections as NumPy .npy files and its description as JSON.
    Export(export::Args),
    /// Try to falsify a table's guarantee by simulation with the true dynamics (exit 1 if a
    /// run violates it).
    Verify(verify::Args),
    /// Solve many specs into one directory, each in its own process; skip up-to-date tables.
    Batch(batch::Args),
}

/// How a command that ran to the end came out.
pub enum Outcome {
    /// Exit 0.
    Success,
    /// Exit 1: a numerical result short of success.
    Shortfall,
    /// Exit 2 after the command has already reported the problem itself.
    BadInput,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Solve(a) => solve::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Query(a) => query::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Export(a) => export::run(a),
        Command::Batch(a) => batch::run(a),
        Command::Verify(a) => verify::run(a),
    };
    // A solve started by `batch` reports its peak memory through a file the batch names.
    if let Some(path) = std::env::var_os(batch::PEAK_FILE_ENV)
        && let Some(peak) = batch::peak_rss_bytes()
    {
        let _ = std::fs::write(path, format!("{peak}\n"));
    }
    match result {
        Ok(Outcome::Success) => ExitCode::SUCCESS,
        Ok(Outcome::Shortfall) => ExitCode::from(1),
        Ok(Outcome::BadInput) => ExitCode::from(2),
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", chain(&*e));
            ExitCode::from(2)
        }
    }
}

/// An error and its causes on one line, outermost first: `a.rtab: invalid table: truncated`.
pub fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe))
}

/// Output format shared by the subcommands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum Format {
    /// For people.
    #[default]
    Text,
    /// For scripts: one JSON object (inspect) or one per line (query).
    Json,
}
