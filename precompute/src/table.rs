//! Tables from solutions: metadata, sections and scalars, and the refusals (a diverged value,
//! a tracking value that gives no bound).

use crate::solver::{Solution, SolveState};
use crate::{Problem, tracking};
use reachtab_tables::{METADATA_VERSION, Metadata, SectionKind, SolveStatus, TableBuilder, TableKind, WriteError};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

/// Program name and version written into every table's metadata.
pub const SOLVER: &str = concat!("reachtab-precompute ", env!("CARGO_PKG_VERSION"));

/// The solver settings as text pairs, for the metadata.
pub fn settings(problem: &Problem) -> Vec<(String, String)> {
    let s = &problem.settings;
    let name = |d: &dyn std::fmt::Debug| {
        let t = format!("{d:?}");
        let mut out = String::new();
        for (i, c) in t.chars().enumerate() {
            if c.is_uppercase() && i > 0 {
                out.push('_');
            }
            out.extend(c.to_lowercase());
        }
        out
    };
    let mut v = vec![
        ("mode".into(), name(&s.mode)),
        ("tube".into(), name(&s.tube)),
        ("horizon".into(), s.horizon.to_string()),
        ("scheme".into(), name(&s.scheme)),
        ("integrator".into(), name(&s.integrator)),
        ("dissipation".into(), name(&s.dissipation)),
        ("cfl".into(), s.cfl.to_string()),
    ];
    if let Some(t) = s.converge_tol {
        v.push(("converge_tol".into(), t.to_string()));
        v.push(("converge_window".into(), s.converge_window.to_string()));
    }
    v
}

fn metadata(problem: &Problem, status: SolveStatus, steps: u64, wall: f64, threads: usize) -> Metadata {
    Metadata {
        version: METADATA_VERSION,
        solver: SOLVER.into(),
        created_unix_s: SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        spec_name: problem.name.clone(),
        spec_path: problem.spec_path.as_ref().map(|p| p.display().to_string()),
        spec_toml: problem.spec_text.clone(),
        settings: settings(problem),
        status,
        steps,
        wall_time_s: wall,
        threads: threads as u32,
        notes: Vec::new(),
    }
}

/// The sections and scalars shared by tables and checkpoints.
pub(crate) fn with_state(mut b: TableBuilder, problem: &Problem, state: &SolveState) -> TableBuilder {
    let shape = problem.grid.shape();
    b = b.section_f32(SectionKind::Value, &shape, &state.value);
    if let Some(ttr) = &state.time_to_reach {
        b = b.section_f32(SectionKind::TimeToReach, &shape, ttr);
    }
    if !state.slices.is_empty() {
        let times: Vec<f64> = state.slices.iter().map(|(t, _)| -t).collect();
        let mut slice_shape = vec![times.len() as u64];
        slice_shape.extend(&shape);
        let data: Vec<f32> = state.slices.iter().flat_map(|(_, v)| v.iter().copied()).collect();
        b = b.section_f64(SectionKind::Times, &[times.len() as u64], &times).section_f32(
            SectionKind::ValueSlices,
            &slice_shape,
            &data,
        );
    }
    b
}

/// Why a solution gives no table.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// Writing failed.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A tracking problem whose value gives no bound (nothing is written).
    #[error(transparent)]
    Bound(#[from] tracking::BoundError),
    /// The value is not finite somewhere (a diverged solve): no table is made of it.
    #[error("{0}")]
    NonFinite(NonFinite),
}

/// Where a solution's value is first not finite (lowest node index), and when the solve saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct NonFinite {
    /// Row-major node index.
    pub node: usize,
    /// The node's coordinates.
    pub coords: Vec<f64>,
    /// Its value (NaN or infinite).
    pub value: f32,
    /// Backward time τ at which the solve stopped (s).
    pub tau: f64,
    /// Steps taken.
    pub steps: u64,
}

impl std::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at: Vec<String> = self.coords.iter().map(|c| format!("{c:.6}")).collect();
        write!(
            f,
            "the value diverged: V = {} at node {} (x = ({})) at t = -{} after {} steps",
            self.value,
            self.node,
            at.join(", "),
            self.tau,
            self.steps
        )
    }
}

/// The first node whose value is NaN or infinite, if any (one pass over the value).
pub fn first_non_finite(problem: &Problem, state: &SolveState) -> Option<NonFinite> {
    let node = state.value.iter().position(|v| !v.is_finite())?;
    let mut coords = vec![0.0; problem.grid.ndim()];
    problem.grid.coords(node, &mut coords);
    Some(NonFinite { node, coords, value: state.value[node], tau: state.tau, steps: state.steps })
}

/// Assembles the table for a solution (not yet written). A tracking problem becomes a
/// tracking-error-bound table with its [`tracking::Bound`] as scalars, or an error if its value
/// gives no bound.
pub fn table_builder(problem: &Problem, solution: &Solution) -> Result<TableBuilder, TableError> {
    if let Some(bad) = first_non_finite(problem, &solution.state) {
        return Err(TableError::NonFinite(bad));
    }
    let mut meta =
        metadata(problem, solution.status, solution.state.steps, solution.wall_time_s, solution.info.threads);
    let bound = match &problem.tracking {
        Some(t) => {
            meta.notes.push(t.describe());
            let b = tracking::bound(&problem.job(), t, solution)?;
            if let Some(w) = tracking::pinned_warning(&problem.job(), &b) {
                meta.notes.push(w);
            }
            Some(b)
        }
        None => None,
    };
    let kind = if bound.is_some() { TableKind::TrackingErrorBound } else { TableKind::ValueFunction };
    let labels: Vec<(&str, &str)> = problem.axis_labels.iter().map(|(n, u)| (n.as_str(), u.as_str())).collect();
    let mut b = TableBuilder::new(kind, problem.grid.axes())
        .axis_labels(&labels)
        .roles(problem.control_role, problem.disturbance_role)
        .scalar("horizon", problem.settings.horizon)
        .scalar("time_reached", solution.state.tau)
        .scalar("steps", solution.state.steps as f64);
    if solution.info.dt.is_finite() && solution.state.steps > 0 {
        b = b.scalar("dt", solution.info.dt).scalar("cfl", problem.settings.cfl);
    }
    if let Some(tol) = problem.settings.converge_tol {
        b = b.scalar("converge_tol", tol).scalar("converge_window", problem.settings.converge_window);
    }
    match &bound {
        Some(bound) => {
            for (name, v) in bound.scalars() {
                b = b.scalar(&name, v);
            }
            // The model pair's bounds, for studies that rebuild the planner and disturbance.
            if let Some(t) = &problem.tracking {
                for (i, axis) in t.axis_names.iter().enumerate() {
                    if t.planner_turn_rate.is_none() {
                        b = b.scalar(&format!("planner_speed_{axis}"), t.planner_max_speed[i]);
                    }
                    b = b.scalar(&format!("disturbance_{axis}"), t.disturbance[i]);
                }
                let names = t.relative.state_names();
                for &(k, lo, hi) in &t.envelope {
                    b = b.scalar(&format!("envelope_lo_{}", names[k]), lo);
                    b = b.scalar(&format!("envelope_hi_{}", names[k]), hi);
                }
                if !t.envelope.is_empty() {
                    b = b.scalar("envelope_weight", crate::tracking::ENVELOPE_WEIGHT);
                }
                if let Some(w) = t.planner_turn_rate {
                    b = b.scalar("planner_speed", t.planner_max_speed[0]);
                    b = b.scalar("planner_max_turn_rate", w);
                }
            }
        }
        None => {
            if let Some((at, residual)) = solution.converged {
                b = b.scalar("converged_at", at).scalar("residual", residual);
            }
        }
    }
    b = with_state(b, problem, &solution.state);
    if let Some(m) = &problem.model {
        b = b.model(m.id as u32, &m.params);
    }
    Ok(b.metadata(&meta)?)
}

/// Writes the table for a solution atomically to `path`.
pub fn write_table(problem: &Problem, solution: &Solution, path: &Path) -> Result<(), TableError> {
    Ok(table_builder(problem, solution)?.write(path)?)
}
