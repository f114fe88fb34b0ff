//! Checkpoints: the solver's state written as an ordinary table (so `inspect` can read it)
//! next to the output, atomically, and read back to resume exactly where the solve was.

use crate::problem::Problem;
use crate::solver::SolveState;
use reachtab_tables::{Metadata, SectionKind, SolveStatus, TableBuilder, TableFile, TableKind, WriteError};
use std::path::{Path, PathBuf};

/// The checkpoint path for an output table: `<out>.ckpt`.
pub fn path_for(output: &Path) -> PathBuf {
    let mut s = output.as_os_str().to_owned();
    s.push(".ckpt");
    PathBuf::from(s)
}

/// Why a checkpoint cannot be resumed.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file is missing or not a valid table.
    #[error("cannot open checkpoint")]
    Open(#[from] reachtab_tables::OpenError),
    /// It was written for a different spec.
    #[error("checkpoint {0} was written for a different spec (text differs); delete it or solve without --resume")]
    OtherSpec(PathBuf),
    /// It was written by another solver version, whose steps may differ: resuming would mix
    /// two solvers in one table.
    #[error("checkpoint {path} was written by {found}, this is {expected}; delete it or solve without --resume")]
    OtherSolver {
        /// The file.
        path: PathBuf,
        /// The solver that wrote it.
        found: String,
        /// This solver.
        expected: &'static str,
    },
    /// A section or scalar the state needs is missing or malformed.
    #[error("checkpoint {path} is incomplete: {what}")]
    Incomplete {
        /// The file.
        path: PathBuf,
        /// What is missing.
        what: &'static str,
    },
}

/// Writes `state` as a checkpoint table.
pub fn write(problem: &Problem, state: &SolveState, path: &Path) -> Result<(), WriteError> {
    let meta = Metadata {
        version: reachtab_tables::METADATA_VERSION,
        solver: crate::table::SOLVER.into(),
        created_unix_s: std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        spec_name: problem.name.clone(),
        spec_path: problem.spec_path.as_ref().map(|p| p.display().to_string()),
        spec_toml: problem.spec_text.clone(),
        settings: crate::table::settings(problem),
        status: SolveStatus::Interrupted,
        steps: state.steps,
        wall_time_s: 0.0,
        threads: 0,
        notes: vec!["checkpoint: resume with `reachtab solve SPEC --resume`".into()],
    };
    let b = TableBuilder::new(TableKind::ValueFunction, problem.grid.axes())
        .scalar("checkpoint.tau", state.tau)
        .scalar("checkpoint.steps", state.steps as f64)
        .scalar("checkpoint.window_start", state.window_start)
        .scalar("checkpoint.last_change", state.last_change);
    let mut b = crate::table::with_state(b, problem, state);
    if let Some(w) = &state.window_value {
        b = b.section_f32(SectionKind::WindowStart, &problem.grid.shape(), w);
    }
    b.metadata(&meta)?.write(path)
}

/// Reads a checkpoint written by [`write`] for this very problem.
pub fn read(problem: &Problem, path: &Path) -> Result<SolveState, CheckpointError> {
    let file = TableFile::open(path)?;
    let t = file.table();
    let incomplete = |what| CheckpointError::Incomplete { path: path.to_path_buf(), what };
    let meta =
        Metadata::decode(t.metadata_bytes().ok_or(incomplete("metadata"))?).map_err(|_| incomplete("metadata"))?;
    if meta.solver != crate::table::SOLVER {
        return Err(CheckpointError::OtherSolver {
            path: path.to_path_buf(),
            found: meta.solver,
            expected: crate::table::SOLVER,
        });
    }
    if meta.spec_toml != problem.spec_text || t.axes() != problem.grid.axes() {
        return Err(CheckpointError::OtherSpec(path.to_path_buf()));
    }
    let scalar = |n| t.scalar(n).ok_or(incomplete("checkpoint scalars"));
    let f32s = |k| t.section(k).and_then(|s| s.as_f32()).map(<[f32]>::to_vec);
    let value = f32s(SectionKind::Value).ok_or(incomplete("value"))?;
    let time_to_reach = f32s(SectionKind::TimeToReach);
    if problem.settings.time_to_reach != time_to_reach.is_some() {
        return Err(CheckpointError::OtherSpec(path.to_path_buf()));
    }
    let mut slices = Vec::new();
    if let (Some(times), Some(data)) = (
        t.section(SectionKind::Times).and_then(|s| s.as_f64()),
        t.section(SectionKind::ValueSlices).and_then(|s| s.as_f32()),
    ) {
        let n = problem.grid.len();
        for (k, time) in times.iter().enumerate() {
            slices.push((-time, data.get(k * n..(k + 1) * n).ok_or(incomplete("value slices"))?.to_vec()));
        }
    }
    Ok(SolveState {
        tau: scalar("checkpoint.tau")?,
        steps: scalar("checkpoint.steps")? as u64,
        value,
        time_to_reach,
        slices,
        window_start: scalar("checkpoint.window_start")?,
        window_value: match (problem.settings.converge_tol, f32s(SectionKind::WindowStart)) {
            (Some(_), Some(w)) => Some(w),
            (Some(_), None) => return Err(incomplete("window_start section (convergence window)")),
            (None, _) => None,
        },
        last_change: scalar("checkpoint.last_change")?,
    })
}
