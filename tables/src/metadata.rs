//! The metadata section: the spec and how the table was made, bincode-encoded with serde.
//! The runtime never needs it; `inspect` shows it.

use serde::{Deserialize, Serialize};
use std::string::String;
use std::vec::Vec;

/// Version of the [`Metadata`] layout, its first encoded field.
pub const METADATA_VERSION: u32 = 1;
/// Largest metadata section the decoder accepts (16 MiB), so a hostile length cannot make it
/// allocate without bound.
pub const MAX_METADATA_LEN: usize = 16 << 20;

/// How a solve ended. A numerical outcome, not an error: a table that stopped at its horizon
/// or did not converge is still a faithful record of what was computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolveStatus {
    /// Horizon 0: the table holds the initial value function l(x).
    Initial,
    /// Integrated to the requested horizon.
    HorizonReached,
    /// Stopped early because the value stopped changing (see the table's scalars).
    Converged,
    /// Reached the horizon without meeting the requested convergence tolerance.
    NotConverged,
    /// Stopped by the user; the table holds the last completed time.
    Interrupted,
    /// The value became non-finite.
    Diverged,
}

impl SolveStatus {
    /// Stable lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Initial => "initial",
            Self::HorizonReached => "horizon_reached",
            Self::Converged => "converged",
            Self::NotConverged => "not_converged",
            Self::Interrupted => "interrupted",
            Self::Diverged => "diverged",
        }
    }
    /// Whether this counts as success for exit codes (0) rather than a shortfall (1).
    pub fn is_success(self) -> bool {
        matches!(self, Self::Initial | Self::HorizonReached | Self::Converged)
    }
}

/// Provenance of a table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Always [`METADATA_VERSION`] when written by this crate.
    pub version: u32,
    /// Program and version that wrote the table, e.g. `reachtab-precompute 0.1.0`.
    pub solver: String,
    /// Seconds since the Unix epoch when the table was written.
    pub created_unix_s: u64,
    /// The spec's name.
    pub spec_name: String,
    /// Path the spec was read from, as given.
    pub spec_path: Option<String>,
    /// The spec's full text.
    pub spec_toml: String,
    /// Solver settings actually used, as `(key, value)` text pairs.
    pub settings: Vec<(String, String)>,
    /// How the solve ended.
    pub status: SolveStatus,
    /// Time steps taken.
    pub steps: u64,
    /// Wall-clock seconds of the solve.
    pub wall_time_s: f64,
    /// Worker threads used.
    pub threads: u32,
    /// Free-form remarks (warnings the solver wants a reviewer to see).
    pub notes: Vec<String>,
}

/// Why metadata could not be encoded or decoded.
#[derive(Debug)]
pub enum MetadataError {
    /// Encoding failed.
    Encode(bincode::error::EncodeError),
    /// The bytes are not valid metadata of a known version.
    Decode(bincode::error::DecodeError),
    /// The section's layout version is newer than this reader's.
    UnknownVersion(u32),
    /// The section is longer than [`MAX_METADATA_LEN`].
    TooLong(usize),
}

impl core::fmt::Display for MetadataError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Encode(e) => write!(f, "cannot encode metadata: {e}"),
            Self::Decode(e) => write!(f, "cannot decode metadata: {e}"),
            Self::UnknownVersion(v) => write!(f, "metadata version {v} is newer than this reader's {METADATA_VERSION}"),
            Self::TooLong(n) => write!(f, "metadata section of {n} bytes exceeds {MAX_METADATA_LEN}"),
        }
    }
}

impl std::error::Error for MetadataError {}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_METADATA_LEN>()
}

impl Metadata {
    /// Encodes to bytes.
    pub fn encode(&self) -> Result<Vec<u8>, MetadataError> {
        bincode::serde::encode_to_vec(self, config()).map_err(MetadataError::Encode)
    }
    /// Decodes bytes written by [`Metadata::encode`]; trailing bytes are an error.
    pub fn decode(bytes: &[u8]) -> Result<Self, MetadataError> {
        if bytes.len() > MAX_METADATA_LEN {
            return Err(MetadataError::TooLong(bytes.len()));
        }
        // The version is the first field: read it alone first so a newer layout is named as
        // such instead of failing somewhere in the middle.
        let (version, _): (u32, usize) =
            bincode::serde::decode_from_slice(bytes, config()).map_err(MetadataError::Decode)?;
        if version != METADATA_VERSION {
            return Err(MetadataError::UnknownVersion(version));
        }
        let (meta, used): (Metadata, usize) =
            bincode::serde::decode_from_slice(bytes, config()).map_err(MetadataError::Decode)?;
        if used != bytes.len() {
            return Err(MetadataError::Decode(bincode::error::DecodeError::OtherString(std::format!(
                "{} trailing bytes",
                bytes.len() - used
            ))));
        }
        Ok(meta)
    }
}
