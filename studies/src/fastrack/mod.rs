//! FaSTrack closed loops: a tracker driven by a tracking-error-bound table follows a planner,
//! in open space ([`dubins`], [`car`]) or through random worlds it senses as it goes
//! ([`dubins_world`], [`car_world`], [`quad_world`]). The settings, the start sampling and the
//! errors the open-space studies share live here.

pub mod car;
pub mod car_world;
pub mod dubins;
pub mod dubins_world;
pub mod quad_world;

use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::QueryError;
use reachtab_runtime::tracker::TrackerError;

/// What the planner plus disturbance does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Adversary {
    /// The table's worst case: bang-bang from the gradient of V.
    Optimal,
    /// A random velocity in the box, redrawn at random times (mean hold 0.5 s).
    Random,
}

/// A study's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StudyConfig {
    /// Runs.
    pub runs: usize,
    /// Seed of the start states and random adversary.
    pub seed: u64,
    /// The adversary.
    pub adversary: Adversary,
    /// Simulated seconds per run.
    pub duration: f64,
    /// Control period (s).
    pub period: f64,
    /// Runs start where `V <= teb + start_margin`.
    pub start_margin: f64,
}

impl Default for StudyConfig {
    fn default() -> Self {
        Self { runs: 1000, seed: 1, adversary: Adversary::Optimal, duration: 20.0, period: 0.01, start_margin: 0.05 }
    }
}

/// Why a study cannot run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The table is not a Dubins tracking table.
    #[error("not a Dubins tracking-error-bound table: {0}")]
    Table(String),
    /// No start state with V <= teb + margin was found.
    #[error("no start state with V <= teb + {margin} in {tries} samples")]
    NoStart {
        /// The margin.
        margin: f64,
        /// Samples drawn.
        tries: usize,
    },
    /// A query failed on a state inside the grid.
    #[error("table query failed: {0}")]
    Query(#[from] QueryError),
}

impl From<TrackerError> for StudyError {
    fn from(e: TrackerError) -> Self {
        Self::Table(e.to_string())
    }
}

/// Draws tried by [`sample_start`].
pub const START_TRIES: usize = 2_000_000;

/// A relative state with `V <= level`, by rejection over the grid's box (`None` after
/// [`START_TRIES`] draws), and its value.
pub fn sample_start<const D: usize>(
    view: &reachtab_runtime::ValueTable<'_, D>,
    axes: &[reachtab_runtime::Axis],
    level: f32,
    rng: &mut SplitMix64,
) -> Option<([f32; D], f32)> {
    for _ in 0..START_TRIES {
        let r: [f32; D] = std::array::from_fn(|k| (axes[k].lo + rng.next_f64() * (axes[k].hi - axes[k].lo)) as f32);
        if let Ok(v) = view.value(&r)
            && v <= level
        {
            return Some((r, v));
        }
    }
    None
}
