//! The offline side of reachtab: a spec (TOML) becomes a validated [`Problem`], a solve turns
//! it into a value function on a grid, and [`write_table`] stores it as an `.rtab` table.
//!
//! Numerical outcomes (horizon reached, converged, interrupted) are a [`SolveStatus`] in the
//! [`Solution`], not an error; errors are bad input and I/O.

pub mod grid;
pub mod problem;
pub mod shapes;
pub mod spec;

pub use grid::Grid;
pub use problem::{ModelSpec, Problem};
pub use reachtab_tables::SolveStatus;
pub use shapes::Shape;
pub use spec::SpecError;

use reachtab_tables::{METADATA_VERSION, Metadata, SectionKind, TableBuilder, TableKind, WriteError};
use std::path::Path;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Program name and version written into every table's metadata.
pub const SOLVER: &str = concat!("reachtab-precompute ", env!("CARGO_PKG_VERSION"));

/// Run-time options that are not part of the problem.
#[derive(Debug, Clone, Default)]
pub struct SolveOptions {
    /// Worker threads; overrides the spec's `solve.threads` (0 or `None`: the spec's, whose
    /// 0 means one per core).
    pub threads: Option<usize>,
}

/// What a solve produced.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The value function at the final time, row-major over the problem's grid.
    pub values: Vec<f32>,
    /// How the solve ended.
    pub status: SolveStatus,
    /// Time steps taken.
    pub steps: u64,
    /// Time integrated (s), `<= horizon`.
    pub time_reached: f64,
    /// Wall-clock seconds.
    pub wall_time_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// Why a solve could not run.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    /// The thread pool could not be built.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The failure.
        message: String,
    },
}

fn pool(threads: usize) -> Result<rayon::ThreadPool, SolveError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SolveError::Threads {
            threads,
            message: e.to_string(),
        })
}

/// Solves a problem.
pub fn solve(problem: &Problem, options: &SolveOptions) -> Result<Solution, SolveError> {
    let threads = match options.threads.filter(|&t| t > 0).unwrap_or(problem.solve.threads) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    let start = Instant::now();
    let values = pool(threads)?.install(|| problem.initial_value());
    Ok(Solution {
        values,
        status: SolveStatus::Initial,
        steps: 0,
        time_reached: 0.0,
        wall_time_s: start.elapsed().as_secs_f64(),
        threads,
    })
}

/// The solver settings as text pairs, for the metadata.
pub fn settings(problem: &Problem) -> Vec<(String, String)> {
    let s = &problem.solve;
    vec![
        ("mode".into(), format!("{:?}", s.mode).to_lowercase()),
        ("horizon".into(), s.horizon.to_string()),
        ("scheme".into(), format!("{:?}", s.scheme).to_lowercase()),
        ("integrator".into(), format!("{:?}", s.integrator).to_lowercase()),
        ("dissipation".into(), format!("{:?}", s.dissipation).to_lowercase()),
        ("cfl".into(), s.cfl.to_string()),
    ]
}

/// Assembles the table for a solution (not yet written).
pub fn table_builder(problem: &Problem, solution: &Solution) -> Result<TableBuilder, WriteError> {
    let meta = Metadata {
        version: METADATA_VERSION,
        solver: SOLVER.into(),
        created_unix_s: SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        spec_name: problem.name.clone(),
        spec_path: problem.spec_path.as_ref().map(|p| p.display().to_string()),
        spec_toml: problem.spec_text.clone(),
        settings: settings(problem),
        status: solution.status,
        steps: solution.steps,
        wall_time_s: solution.wall_time_s,
        threads: solution.threads as u32,
        notes: Vec::new(),
    };
    let mut b = TableBuilder::new(TableKind::ValueFunction, problem.grid.axes())
        .roles(problem.control_role, problem.disturbance_role)
        .scalar("horizon", problem.solve.horizon)
        .scalar("time_reached", solution.time_reached)
        .section_f32(SectionKind::Value, &problem.grid.shape(), &solution.values);
    if let Some(m) = &problem.model {
        b = b.model(m.id as u32, &m.params);
    }
    b.metadata(&meta)
}

/// Writes the table for a solution atomically to `path`.
pub fn write_table(problem: &Problem, solution: &Solution, path: &Path) -> Result<(), WriteError> {
    table_builder(problem, solution)?.write(path)
}
