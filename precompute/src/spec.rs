//! Specs: the TOML a table author writes. Parsed with serde (unknown keys rejected), then
//! validated into a [`Problem`](crate::Problem); every error names the key and its line.

use crate::solver::settings::Settings;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// A spec that cannot be used, with where the problem is.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// The spec file, when read from one.
    pub path: Option<PathBuf>,
    /// Dotted key, e.g. `grid.n[2]` or `target.of[1].radius` (empty for syntax errors).
    pub key: String,
    /// 1-based line of the key (or of the syntax error), when known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.path {
            write!(f, "{}", p.display())?;
            if let Some(l) = self.line {
                write!(f, ":{l}")?;
            }
            write!(f, ": ")?;
        } else if let Some(l) = self.line {
            write!(f, "line {l}: ")?;
        }
        if !self.key.is_empty() {
            write!(f, "`{}`: ", self.key)?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for SpecError {}

/// The top level of a spec file: one grammar for every kind of spec. A spec with
/// `[intersection]` is a capture-set spec (read by
/// [`CaptureProblem`](crate::capture_spec::CaptureProblem)); one with `[safe_distance]` a
/// safe-distance spec ([`SafeDistanceProblem`](crate::acc_spec::SafeDistanceProblem)); one
/// with `[occupancy]` an occupancy spec
/// ([`OccupancyProblem`](crate::occupancy_spec::OccupancyProblem)); any
/// other is a grid solve
/// (read by [`Problem`](crate::Problem)); [`AnyProblem`](crate::problem::AnyProblem) tells
/// them apart from this one parse.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    /// Name of the problem; the default output file is `<name>.rtab`.
    pub name: Option<String>,
    /// One line for people.
    pub description: Option<String>,
    /// The state grid (required for a grid solve).
    pub grid: Option<GridSpec>,
    /// The dynamics: `type` names a registered model, the other keys are its parameters.
    pub model: Option<BTreeMap<String, toml::Value>>,
    /// Who optimizes which way.
    pub game: Option<GameSpec>,
    /// The target set, whose signed distance is the initial value l(x) (required unless
    /// `[tracking]` derives it).
    pub target: Option<ShapeSpec>,
    /// A set to avoid (its signed distance g(x); the value is kept above -g).
    pub obstacle: Option<ShapeSpec>,
    /// A FaSTrack tracking problem: tracker, planner and disturbance; the model, game, target
    /// and mode follow from it (see [`crate::tracking`]).
    pub tracking: Option<TrackingSpec>,
    /// `[solve]`: the solver's settings, key for key (every key optional).
    #[serde(default)]
    pub solve: Settings,
    /// A capture-set problem at an intersection (Verma & Del Vecchio).
    pub intersection: Option<IntersectionSpec>,
    /// With `[intersection]`: the mode estimator's window and tolerance.
    pub estimator: Option<EstimatorSpec>,
    /// With `[intersection]`: the domain and sampling of `solve`'s checks.
    pub check: Option<CheckSpec>,
    /// A safe-distance table for adaptive cruise control (Magdici & Althoff).
    pub safe_distance: Option<crate::acc_spec::SafeDistanceSpec>,
    /// The occupancy of a controlled vehicle's maneuver (Althoff & Dolan).
    pub occupancy: Option<crate::occupancy_spec::OccupancySpec>,
}

/// `[intersection]`: two vehicles on crossing paths, the second in one of two driving modes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntersectionSpec {
    /// Sample time (s).
    pub dt: f64,
    /// Speed range `[min, max]` of both vehicles (mm/s).
    pub speed: [f64; 2],
    /// Input range `[low, high]` of vehicle 1 (mm/s²).
    pub input: [f64; 2],
    /// Bound d̄ on the deviation d of vehicle 2's acceleration, `|d| <= d̄`.
    pub d_bar: f64,
    /// The bad set: `[lo, hi]` positions of each vehicle that together are a collision (mm).
    pub bad: [[f64; 2]; 2],
    /// The two modes of vehicle 2.
    pub modes: Modes,
    /// `"sampled"` (the paper's sample-time sets, default) or `"swept"` (over each step).
    #[serde(default = "sampled")]
    pub timing: String,
    /// Inputs in flight the states account for (0 to the runtime's limit; default 0).
    #[serde(default)]
    pub delay_steps: usize,
}

fn sampled() -> String {
    "sampled".into()
}

/// `[intersection.modes]`: modes `A` and `B`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Modes {
    /// Mode A.
    #[serde(rename = "A")]
    pub a: ModeSpec,
    /// Mode B.
    #[serde(rename = "B")]
    pub b: ModeSpec,
}

/// One driving mode: vehicle 2's acceleration `beta + gamma * d`, `|d| <= d_bar`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeSpec {
    /// Mean acceleration (mm/s²).
    pub beta: f64,
    /// Gain on the bounded deviation.
    pub gamma: f64,
}

/// `[estimator]`: the mode estimator's window (samples, default 20) and tolerance (mm/s²,
/// default 1e-6).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSpec {
    /// Samples in the window.
    #[serde(default = "window")]
    pub window: usize,
    /// Tolerance of the consistency test (mm/s²).
    #[serde(default = "tolerance")]
    pub tolerance: f64,
}

fn window() -> usize {
    20
}
fn tolerance() -> f64 {
    1e-6
}

impl Default for EstimatorSpec {
    fn default() -> Self {
        Self { window: window(), tolerance: tolerance() }
    }
}

/// `[check]`: where `solve` checks the capture sets and measures their slice areas.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckSpec {
    /// Position range `[lo, hi]` of both vehicles (mm, default [-3000, 500]).
    #[serde(default = "domain")]
    pub position: [f64; 2],
    /// Speeds `(v1, v2)` of the measured slice (mm/s, default 600 each).
    #[serde(default = "slice_speeds")]
    pub slice_speeds: [f64; 2],
    /// Cell of the area count (mm, default 10).
    #[serde(default = "cell")]
    pub cell: f64,
    /// Random states of the nesting check (default 100 000).
    #[serde(default = "samples")]
    pub samples: usize,
}

fn domain() -> [f64; 2] {
    [-3000.0, 500.0]
}
fn slice_speeds() -> [f64; 2] {
    [600.0, 600.0]
}
fn cell() -> f64 {
    10.0
}
fn samples() -> usize {
    100_000
}

impl Default for CheckSpec {
    fn default() -> Self {
        Self { position: domain(), slice_speeds: slice_speeds(), cell: cell(), samples: samples() }
    }
}

/// `[tracking]`: the tracker (a registered model's type and parameters, without its own
/// disturbance parameter), the planner, and the disturbance on the tracker.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingSpec {
    /// `[tracking.tracker]`: `type` and the tracker model's parameters.
    pub tracker: BTreeMap<String, toml::Value>,
    /// `[tracking.planner]`: `type = "point"` and `max_speed`, one bound per position axis; or
    /// `type = "dubins"`, `speed` and `max_turn_rate`.
    pub planner: PlannerSpec,
    /// Bound on each component of the disturbance on the tracker's position rates (default 0).
    pub disturbance: Option<Vec<f64>>,
    /// The tracking error l: `"euclidean"` (default) distance in the position coordinates, or
    /// `"max_axis"`, the largest per-axis distance (for which decomposition is exact).
    #[serde(default)]
    pub error: ErrorNorm,
}

/// How the tracking error is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ErrorNorm {
    /// `|r|` over the position axes.
    #[default]
    Euclidean,
    /// `max_i |r_i|` over the position axes.
    MaxAxis,
}

/// The planning model of a tracking problem.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlannerSpec {
    /// A point that moves with any velocity in the box `|v_i| <= max_speed[i]`.
    Point {
        /// Speed bound per position axis.
        max_speed: Vec<f64>,
    },
    /// A Dubins car in the plane: constant `speed`, turn rate `|ω̂| <= max_turn_rate`.
    Dubins {
        /// Constant forward speed (m/s).
        speed: f64,
        /// Turn-rate bound (rad/s).
        max_turn_rate: f64,
    },
}

/// `[grid]`: one entry per axis in each array.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Lower bounds.
    pub lo: Vec<f64>,
    /// Upper bounds (excluded on periodic axes).
    pub hi: Vec<f64>,
    /// Nodes per axis.
    pub n: Vec<u64>,
    /// Which axes wrap around; default none.
    pub periodic: Option<Vec<bool>>,
    /// Axis names for the table's labels (default: the model's state names).
    pub names: Option<Vec<String>>,
    /// Axis units for the table's labels (default: the model's state units).
    pub units: Option<Vec<String>>,
}

/// `[game]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GameSpec {
    /// `"maximize"` (avoid: stay out of V <= 0) or `"minimize"` (reach V <= 0).
    pub control: RoleSpec,
    /// Default: the opposite of `control`.
    pub disturbance: Option<RoleSpec>,
}

/// Optimization direction of an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoleSpec {
    /// Maximize the Hamiltonian.
    Maximize,
    /// Minimize the Hamiltonian.
    Minimize,
}

/// A set, as a signed distance (negative inside).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// `|x_A - center| <= radius` over `axes` (default: all axes).
    Ball {
        /// Axes the ball lives in (0-based).
        axes: Option<Vec<usize>>,
        /// Centre, one entry per axis in `axes`.
        center: Vec<f64>,
        /// Radius.
        radius: f64,
    },
    /// A ball over some axes, unbounded along the others (`axes` required).
    Cylinder {
        /// Axes of the cross-section.
        axes: Vec<usize>,
        /// Centre of the cross-section.
        center: Vec<f64>,
        /// Radius.
        radius: f64,
    },
    /// `lo <= x_A <= hi` over `axes` (default: all axes).
    Box {
        /// Axes constrained.
        axes: Option<Vec<usize>>,
        /// Lower corner.
        lo: Vec<f64>,
        /// Upper corner.
        hi: Vec<f64>,
    },
    /// `normal · x <= offset` (normal over all axes).
    HalfSpace {
        /// Outward normal, one entry per axis.
        normal: Vec<f64>,
        /// Offset.
        offset: f64,
    },
    /// Points in any of `of`.
    Union {
        /// Member shapes.
        of: Vec<ShapeSpec>,
    },
    /// Points in all of `of`.
    Intersection {
        /// Member shapes.
        of: Vec<ShapeSpec>,
    },
    /// Points not in `of`.
    Complement {
        /// The shape to complement.
        of: Box<ShapeSpec>,
    },
}

/// A spec's text and path, to report an error at its key and line.
#[derive(Clone, Copy)]
pub(crate) struct Ctx<'a> {
    /// The spec text.
    pub(crate) text: &'a str,
    /// Where it was read from.
    pub(crate) path: Option<&'a Path>,
}

impl Ctx<'_> {
    /// Whether the spec writes a dotted key (`solve.mode`) at all.
    pub(crate) fn has(&self, key: &str) -> bool {
        use toml::de::{DeTable, DeValue};
        let Ok(doc) = DeTable::parse(self.text) else { return false };
        let mut cur = DeValue::Table(doc.into_inner());
        for part in split_key(key) {
            let next = match (&cur, part) {
                (DeValue::Table(t), KeyPart::Name(name)) => t.get(name).map(|v| v.get_ref().clone()),
                (DeValue::Array(a), KeyPart::Index(i)) => a.get(i).map(|v| v.get_ref().clone()),
                _ => None,
            };
            let Some(next) = next else { return false };
            cur = next;
        }
        true
    }

    /// An error at `key` (a dotted key, `grid.n[2]`), with the key's line when found.
    pub(crate) fn err(&self, key: impl Into<String>, message: impl Into<String>) -> SpecError {
        let key = key.into();
        SpecError {
            path: self.path.map(Path::to_path_buf),
            line: line_of(self.text, &key),
            key,
            message: message.into(),
        }
    }
}

/// Finds the line of a dotted key (`grid.n[2]`) in a TOML document, for error messages.
pub(crate) fn line_of(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let mut span = doc.span();
    let root = DeValue::Table(doc.into_inner());
    let mut cur = &root;
    for part in split_key(key) {
        match part {
            KeyPart::Name(name) => {
                let DeValue::Table(t) = cur else { break };
                let Some(v) = t.get(name) else { break };
                span = v.span();
                cur = v.get_ref();
            }
            KeyPart::Index(i) => {
                let DeValue::Array(a) = cur else { break };
                let Some(v) = a.get(i) else { break };
                span = v.span();
                cur = v.get_ref();
            }
        }
    }
    Some(text.get(..span.start)?.matches('\n').count() + 1)
}

enum KeyPart<'k> {
    Name(&'k str),
    Index(usize),
}

fn split_key(key: &str) -> Vec<KeyPart<'_>> {
    let mut parts = Vec::new();
    for seg in key.split('.') {
        let (name, rest) = seg.split_once('[').map_or((seg, ""), |(a, b)| (a, b));
        if !name.is_empty() {
            parts.push(KeyPart::Name(name));
        }
        for idx in rest.split('[') {
            if let Ok(i) = idx.trim_end_matches(']').parse() {
                parts.push(KeyPart::Index(i));
            }
        }
    }
    parts
}

/// Reads a spec file's text (an unreadable file is a spec error naming the path).
pub(crate) fn read(path: &Path) -> Result<String, SpecError> {
    std::fs::read_to_string(path).map_err(|e| SpecError {
        path: Some(path.to_path_buf()),
        key: String::new(),
        line: None,
        message: format!("cannot read spec: {e}"),
    })
}

/// Parses spec text. `path` is only used in messages.
pub fn parse(text: &str, path: Option<&Path>) -> Result<SpecFile, SpecError> {
    toml::from_str(text).map_err(|e: toml::de::Error| {
        let mut line = e.span().and_then(|s| text.get(..s.start)).map(|pre| pre.matches('\n').count() + 1);
        // Inside tagged tables (shapes) serde reports the table's span, not the key's: find the
        // offending key itself from there on.
        let unknown = e.message().strip_prefix("unknown field `").and_then(|r| r.split('`').next());
        if let (Some(key), Some(from)) = (unknown, line) {
            let hit = text
                .lines()
                .enumerate()
                .skip(from - 1)
                .find(|(_, l)| l.trim_start().strip_prefix(key).is_some_and(|r| r.trim_start().starts_with('=')));
            if let Some((i, _)) = hit {
                line = Some(i + 1);
            }
        }
        SpecError { path: path.map(Path::to_path_buf), key: String::new(), line, message: e.message().to_string() }
    })
}
