//! The run-time half of reachtab: answers queries against precomputed tables inside a control
//! loop. `no_std`, no allocator, no `unsafe`, no panics on the query path: every query returns
//! a `Result` or a documented total value.
//!
//! **Every `Ok` is finite.** No entry point (value, gradient, optimal control and disturbance,
//! Hamiltonian, dynamics, [`supervisor`], [`tracker`], [`capture`], [`acc`]) answers NaN or an
//! infinity: a non-finite state, gradient or command is an error, and so is an answer that
//! would overflow `f32` where the table's finite numbers are combined
//! ([`QueryError::NonFiniteAnswer`]). Outside the grid the [`DomainPolicy`] decides: an error,
//! or the finite conservative value `∓f32::MAX`. The reader guarantees the table's side (no
//! NaN or infinite value, axes and parameters that fit `f32`); table numbers become `f32`
//! only through checked conversions. So a decision such as [`Sample::inside`] is never asked
//! of a NaN. Tested with mutated tables of every kind through every entry point
//! (`runtime/tests/robust.rs`) and by the fuzz target in `tables/fuzz`.
//!
//! ```no_run
//! use reachtab_runtime::{Table, ValueTable};
//! # fn bytes() -> &'static [u8] { &[] }
//! let table = Table::from_bytes(bytes())?; // validated once: header, sections, checksum
//! let air3d = ValueTable::<3>::new(&table)?; // kind, dimension and model checked once
//! let s = air3d.value_and_gradient(&[2.0, 1.0, 0.5])?; // 8 reads, no allocation
//! let evade = air3d.optimal_control_for(&[2.0, 1.0, 0.5], &s.gradient)?;
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo,
        clippy::unimplemented
    )
)]

#[cfg(test)]
extern crate std;

pub mod acc;
pub mod capture;
pub mod models;
pub mod occupancy;
mod occupancy_table;
pub mod supervisor;
pub mod tracker;
mod value_table;

pub use reachtab_tables::{Axis, FormatError, ReadOptions, Role, SectionKind, Table, TableKind};
#[cfg(feature = "std")]
pub use reachtab_tables::{OpenError, TableFile};
pub use value_table::{DomainPolicy, QueryError, Sample, ValueTable, ViewError};
