//! Running a solve: the thread pool, the run-time options, and the outcome's status.

use crate::Problem;
use crate::solver::{self, Control, Ending, Solution, SolveState};
use reachtab_tables::SolveStatus;
use std::time::Instant;

/// Run-time options that are not part of the problem.
#[derive(Debug, Clone, Default)]
pub struct SolveOptions {
    /// Worker threads; overrides the spec's `solve.threads` (0 or `None`: the spec's, whose
    /// 0 means one per core).
    pub threads: Option<usize>,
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

/// Threads a solve of `problem` will use.
pub fn thread_count(problem: &Problem, options: &SolveOptions) -> usize {
    match options.threads.filter(|&t| t > 0).unwrap_or(problem.settings.threads) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
}

/// Solves a problem from the start, silently.
pub fn solve(problem: &Problem, options: &SolveOptions) -> Result<Solution, SolveError> {
    let mut silent = solver::Silent;
    let mut control = Control { observer: &mut silent, interrupt: None, checkpoint: None, simd: None };
    solve_with(problem, options, None, &mut control)
}

/// Solves a problem from `resume` (a checkpoint's state) or from the start.
pub fn solve_with(
    problem: &Problem,
    options: &SolveOptions,
    resume: Option<SolveState>,
    control: &mut Control<'_>,
) -> Result<Solution, SolveError> {
    let threads = thread_count(problem, options);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SolveError::Threads { threads, message: e.to_string() })?;
    let start = Instant::now();
    let outcome = pool.install(|| {
        let job = problem.job();
        let state = resume.unwrap_or_else(|| solver::initial_state(&job));
        solver::run(&job, state, threads, control)
    });
    let status = match outcome.ending {
        _ if problem.settings.horizon == 0.0 => SolveStatus::Initial,
        Ending::Horizon if problem.settings.converge_tol.is_some() => SolveStatus::NotConverged,
        Ending::Horizon => SolveStatus::HorizonReached,
        Ending::Converged => SolveStatus::Converged,
        Ending::Interrupted => SolveStatus::Interrupted,
        Ending::Diverged => SolveStatus::Diverged,
    };
    Ok(Solution {
        state: outcome.state,
        status,
        wall_time_s: start.elapsed().as_secs_f64(),
        info: outcome.info,
        converged: outcome.converged,
    })
}
