//! Specs: the TOML a table author writes. Parsed with serde (unknown keys rejected), then
//! validated into a [`Problem`](crate::Problem); every error names the key and its line.

use crate::solver::settings::{Dissipation, Integrator, Mode, Scheme, Settings, Tube};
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

/// The top level of a spec file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    /// Name of the problem; the default output file is `<name>.rtab`.
    pub name: Option<String>,
    /// One line for people.
    pub description: Option<String>,
    /// The state grid.
    pub grid: GridSpec,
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
    /// Solver settings.
    #[serde(default)]
    pub solve: SolveSpec,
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

/// `[solve]`; every key optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolveSpec {
    /// What to compute (default `brt`; a `[tracking]` problem is `max_over_time`).
    pub mode: Option<Mode>,
    /// For `brt`: how the tube is formed (default `hamiltonian`).
    pub tube: Tube,
    /// Time horizon T in seconds; 0 writes l(x) itself (default 0).
    pub horizon: f64,
    /// Spatial scheme (default `weno5`).
    pub scheme: Scheme,
    /// Time integrator (default `rk3`).
    pub integrator: Integrator,
    /// Dissipation (default `global`).
    pub dissipation: Dissipation,
    /// CFL number (default 0.75).
    pub cfl: f64,
    /// Extra times (in (0, horizon]) at which to store the value as well.
    pub save_times: Vec<f64>,
    /// Stop once V changes by less than this (value units) over a whole `converge_window`
    /// (default: never stop early). The change is bounded by the sum of per-step max |ΔV|.
    pub converge_tol: Option<f64>,
    /// Length of the convergence window in seconds (default 0.5).
    pub converge_window: f64,
    /// Also store the time to reach (earliest τ with V <= 0) per node (default false).
    pub time_to_reach: bool,
    /// Wall-clock seconds between checkpoints (default 60).
    pub checkpoint_every: f64,
    /// Worker threads; 0 = one per core (default 0).
    pub threads: usize,
    /// With `semi_lagrangian`: groups of axes (each 1 to 4) whose sub-steps compose each step
    /// (Lie splitting), every input moving the axes of one group only (default: none, one
    /// group of all axes).
    pub split: Vec<Vec<usize>>,
}

impl Default for SolveSpec {
    fn default() -> Self {
        Self {
            mode: None,
            tube: Tube::Hamiltonian,
            horizon: 0.0,
            scheme: Scheme::Weno5,
            integrator: Integrator::Rk3,
            dissipation: Dissipation::Global,
            cfl: 0.75,
            save_times: Vec::new(),
            converge_tol: None,
            converge_window: 0.5,
            time_to_reach: false,
            checkpoint_every: 60.0,
            threads: 0,
            split: Vec::new(),
        }
    }
}

impl SolveSpec {
    /// The solver's settings these keys give, with `mode` when the spec names none.
    pub fn settings(&self, default_mode: Mode) -> Settings {
        Settings {
            mode: self.mode.unwrap_or(default_mode),
            tube: self.tube,
            horizon: self.horizon,
            scheme: self.scheme,
            integrator: self.integrator,
            dissipation: self.dissipation,
            cfl: self.cfl,
            save_times: self.save_times.clone(),
            converge_tol: self.converge_tol,
            converge_window: self.converge_window,
            time_to_reach: self.time_to_reach,
            split: self.split.clone(),
        }
    }
}

/// A spec's text and path, to report an error at its key and line.
pub(crate) struct Ctx<'a> {
    /// The spec text.
    pub(crate) text: &'a str,
    /// Where it was read from.
    pub(crate) path: Option<&'a Path>,
}

impl Ctx<'_> {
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
    parse_as(text, path)
}

/// Parses spec text into any spec structure, with the same error positions as [`parse`].
pub(crate) fn parse_as<T: serde::de::DeserializeOwned>(text: &str, path: Option<&Path>) -> Result<T, SpecError> {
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
