//! Closed-loop studies of reachtab's tables: simulated vehicles driven by the runtime's
//! queries, counting what the tables promise (collisions, tracking errors, captures) over
//! many seeded runs. Each study reads a table through `reachtab-runtime` exactly as a
//! controller would; the tables themselves come from `reachtab-precompute`.
//!
//! - [`acc`]: safe adaptive cruise control behind real NGSIM US-101 leaders.
//! - [`pursuit_evasion`]: an MPC-tracking car supervised by the air3D table against a pursuer.
//! - [`fastrack`]: trackers following planners in open space and through random worlds.
//! - [`intersection`]: the hidden-mode capture sets' override against simulated drivers.
//! - [`verify`]: falsifying a table's guarantee by simulation, for `reachtab verify`.
//! - [`world`]: the box worlds and the A* planner the planning studies share.
//!
//! Every study is deterministic for its seed; runs draw from independent
//! [`SplitMix64`](reachtab_precompute::rng::SplitMix64) streams.

pub mod acc;
mod condensed;
pub mod fastrack;
pub mod intersection;
pub mod pursuit_evasion;
pub mod verify;
pub mod world;
