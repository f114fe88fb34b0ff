//! Specs: the TOML a table author writes. Parsed with serde (unknown keys rejected), then
//! validated into a [`Problem`](crate::Problem); every error names the key and its line.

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

/// Spatial scheme for the one-sided derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SchemeSpec {
    /// First-order upwind differences.
    Upwind1,
    /// Second-order ENO.
    Eno2,
    /// Third-order ENO.
    Eno3,
    /// Fifth-order WENO.
    #[default]
    Weno5,
    /// Not a finite-difference scheme: semi-Lagrangian steps (max over time only), V read at
    /// the foot of each node's trajectory by a clamped cubic interpolation; `cfl` may then be
    /// up to 8 (steps of several cells), and `integrator` and `dissipation` do not apply.
    SemiLagrangian,
}

/// TVD Runge–Kutta order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorSpec {
    /// Forward Euler.
    Rk1,
    /// Second-order TVD RK (Heun).
    Rk2,
    /// Third-order TVD RK (Shu–Osher).
    #[default]
    Rk3,
}

/// The numerical Hamiltonian's dissipation: Lax–Friedrichs (three ways) or Godunov.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DissipationSpec {
    /// Bounds of |dH/dp_i| over the whole grid.
    #[default]
    Global,
    /// Bounds over the neighbourhood of each node.
    Local,
    /// Bounds at each node, per axis.
    LocalLocal,
    /// Godunov's flux, exact for a Hamiltonian that is a sum of one term per axis (every
    /// input moves one axis only): the extremum of each term over [p⁻, p⁺]. No dissipation
    /// at a kink that the dynamics do not move (Lax–Friedrichs raises a valley's bottom).
    Godunov,
}

/// What the solve computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ModeSpec {
    /// Backward reachable set: no restriction (states that reach the target exactly at T).
    Brs,
    /// Backward reachable tube: states that reach the target at some time within T
    /// (how: see `tube`).
    #[default]
    Brt,
    /// Reach the target while avoiding the obstacle: V = max(min(V, l), g) after every step.
    ReachAvoid,
    /// Max over time: V = max(V, l) after every step (FaSTrack's tracking-error value).
    MaxOverTime,
}

/// How a backward reachable tube is kept from shrinking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TubeSpec {
    /// `min(H, 0)`: the Hamiltonian may only lower V (as hj_reachability's tube).
    #[default]
    Hamiltonian,
    /// `V = min(V, l)` after every step (needs one more grid: l).
    Value,
}

/// `[solve]`; every key optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolveSpec {
    /// What to compute (default `brt`).
    pub mode: ModeSpec,
    /// For `brt`: how the tube is formed (default `hamiltonian`).
    pub tube: TubeSpec,
    /// Time horizon T in seconds; 0 writes l(x) itself (default 0).
    pub horizon: f64,
    /// Spatial scheme (default `weno5`).
    pub scheme: SchemeSpec,
    /// Time integrator (default `rk3`).
    pub integrator: IntegratorSpec,
    /// Dissipation (default `global`).
    pub dissipation: DissipationSpec,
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
            mode: ModeSpec::Brt,
            tube: TubeSpec::Hamiltonian,
            horizon: 0.0,
            scheme: SchemeSpec::Weno5,
            integrator: IntegratorSpec::Rk3,
            dissipation: DissipationSpec::Global,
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
