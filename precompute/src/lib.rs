//! The offline side of reachtab: a spec (TOML) becomes a validated [`Problem`], a solve turns
//! it into a value function on a grid, and [`write_table`] stores it as an `.rtab` table.
//!
//! Numerical outcomes (horizon reached, converged, interrupted) are a [`SolveStatus`] in the
//! [`Solution`], not an error; errors are bad input and I/O.

pub mod acc_spec;
pub mod capture_spec;
pub mod checkpoint;
pub mod grid;
pub mod occupancy_spec;
pub mod ode;
pub mod problem;
pub mod reach;
pub mod rng;
pub mod run;
pub mod shapes;
pub mod solver;
pub mod spec;
pub mod table;
pub mod tracking;

pub use grid::Grid;
pub use problem::Problem;
pub use reachtab_tables::SolveStatus;
pub use run::{SolveError, SolveOptions, solve, solve_with, thread_count};
pub use shapes::Shape;
pub use solver::{
    Control, Ending, Job, ModelSpec, Observer, Progress, RunInfo, Settings, Silent, Solution, SolveState,
};
pub use spec::SpecError;
pub use table::{NonFinite, SOLVER, TableError, first_non_finite, settings, table_builder, write_table};
pub use tracking::{Bound, BoundError, Tracking};
