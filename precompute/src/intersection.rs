//! Hidden-mode capture sets at an intersection: the evaluator lives in the runtime
//! ([`reachtab_runtime::capture`], `no_std`, no allocation), re-exported here for the studies.

pub use reachtab_runtime::capture::*;
