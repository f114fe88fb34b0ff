//! A validated problem: what a spec means, with every inconsistency reported against the key
//! that causes it.

use crate::acc_spec::SafeDistanceProblem;
use crate::capture_spec::CaptureProblem;
use crate::grid::Grid;
use crate::occupancy_spec::OccupancyProblem;
use crate::shapes::Shape;
use crate::solver::{self, ConvergeRegion, Job, Mode, ModelSpec, Settings, SettingsError};
use crate::spec::{self, Ctx, GameSpec, RoleSpec, ShapeSpec, SpecError, SpecFile};
use crate::tracking::Tracking;
use reachtab_runtime::Role;
use reachtab_runtime::models::{Model, ModelId};
use reachtab_tables::{Axis, MAX_AXIS_NODES, MAX_DIMS};
use std::path::{Path, PathBuf};

/// Largest grid a spec may ask for (nodes). Keeps a typo from asking for terabytes.
pub const MAX_GRID_NODES: u64 = 1 << 34;

/// What a spec describes, told apart by its tables after one parse.
#[derive(Debug, Clone)]
pub enum AnyProblem {
    /// A grid solve: a value function on a state grid.
    Grid(Box<Problem>),
    /// A capture-set spec (`[intersection]`): sets checked and recorded, no grid.
    Capture(Box<CaptureProblem>),
    /// A safe-distance spec (`[safe_distance]`): the closed form tabulated and checked.
    SafeDistance(Box<SafeDistanceProblem>),
    /// An occupancy spec (`[occupancy]`): a maneuver's reachable sets and occupancy polygons.
    Occupancy(Box<OccupancyProblem>),
}

impl AnyProblem {
    /// Reads and validates a spec file of either kind.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = spec::read(path)?;
        Self::from_str(&text, Some(path))
    }

    /// Validates spec text of either kind.
    pub fn from_str(text: &str, path: Option<&Path>) -> Result<Self, SpecError> {
        let file = spec::parse(text, path)?;
        let cx = Ctx { text, path };
        Ok(if file.intersection.is_some() {
            Self::Capture(Box::new(CaptureProblem::from_spec(&file, &cx)?))
        } else if file.safe_distance.is_some() {
            Self::SafeDistance(Box::new(SafeDistanceProblem::from_spec(&file, &cx)?))
        } else if file.occupancy.is_some() {
            Self::Occupancy(Box::new(OccupancyProblem::from_spec(&file, &cx)?))
        } else {
            Self::Grid(Box::new(Problem::from_spec(&file, &cx)?))
        })
    }

    /// The problem's name (the default output is `<name>.rtab`).
    pub fn name(&self) -> &str {
        match self {
            Self::Grid(p) => &p.name,
            Self::Capture(p) => &p.name,
            Self::SafeDistance(p) => &p.name,
            Self::Occupancy(p) => &p.name,
        }
    }

    /// A relative estimate of the solve's cost, for balancing specs across machines (`batch
    /// --shard`): for a grid solve `nodes x horizon x the largest axis's node count` (the
    /// CFL step shrinks with the spacing), for an occupancy maneuver `steps x order x 600`,
    /// for the closed-form kinds a constant. Scaled so that air3D at 51 x 40 x 50 to 2.8 s
    /// (1.5e7, a solve of about 1 s on 2 cores) and the 4 s swerve at order 20 (4.8e6, 0.3 s
    /// on one) are comparable; only the ratios matter.
    pub fn cost_estimate(&self) -> f64 {
        match self {
            Self::Grid(p) => {
                let nodes = p.grid.len() as f64;
                let widest = p.grid.axes().iter().map(|a| a.n).max().unwrap_or(1) as f64;
                nodes * p.settings.horizon.max(0.0) * widest
            }
            Self::Occupancy(p) => p.steps as f64 * p.settings.order as f64 * 600.0,
            Self::Capture(_) | Self::SafeDistance(_) => 1e6,
        }
    }
}

impl AnyProblem {
    /// An upper bound of the memory (bytes) that a `solve` of this spec holds beyond the
    /// process's own baseline, known before it starts: for a grid solve the solver's grids
    /// ([`solver::memory_bound`]) plus the table it writes (a checkpoint is built while the
    /// grids are held; the final table after all but the value are dropped); for the other
    /// kinds a bound on their sets and tables. `batch --max-memory` schedules by it.
    pub fn memory_estimate(&self) -> u128 {
        const MIB: u128 = 1 << 20;
        match self {
            Self::Grid(p) => {
                let nodes = p.grid.len() as u128;
                let s = &p.settings;
                let table = (1 + u128::from(s.time_to_reach) + s.save_times.len() as u128) * 4 * nodes;
                solver::memory_bound(&p.job()) + table + MIB
            }
            // Each step's stored zonotope, polygon and working sets, generously.
            Self::Occupancy(p) => 4 * MIB + p.steps as u128 * (64 << 10),
            Self::SafeDistance(p) => 2 * 4 * (p.axes[0].n as u128) * (p.axes[1].n as u128) + 2 * MIB,
            Self::Capture(_) => 2 * MIB,
        }
    }
}

/// Everything a solve needs, validated.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Problem name (spec `name`, or the file stem).
    pub name: String,
    /// The spec text as read.
    pub spec_text: String,
    /// Where it was read from.
    pub spec_path: Option<PathBuf>,
    /// The state grid.
    pub grid: Grid,
    /// Each axis's name and unit for the table (the model's, or the spec's `grid.names` and
    /// `grid.units`; empty strings where neither gives one).
    pub axis_labels: Vec<(String, String)>,
    /// The dynamics, if any.
    pub model: Option<ModelSpec>,
    /// Role of the control.
    pub control_role: Role,
    /// Role of the disturbance.
    pub disturbance_role: Role,
    /// Target set; its signed distance is l(x).
    pub target: Shape,
    /// Obstacle set, if any.
    pub obstacle: Option<Shape>,
    /// What to compute and how.
    pub settings: Settings,
    /// The tracking problem this is, if it is one (its model, roles, target and mode were
    /// derived from it).
    pub tracking: Option<Tracking>,
}

impl Problem {
    /// Reads and validates a spec file.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = crate::spec::read(path)?;
        Self::from_str(&text, Some(path))
    }

    /// Validates spec text (`path` is for messages and the default name).
    pub fn from_str(text: &str, path: Option<&Path>) -> Result<Self, SpecError> {
        Self::from_spec(&spec::parse(text, path)?, &Ctx { text, path })
    }

    /// Validates a parsed grid-solve spec.
    pub(crate) fn from_spec(file: &SpecFile, cx: &Ctx<'_>) -> Result<Self, SpecError> {
        let (text, path) = (cx.text, cx.path);
        if file.intersection.is_some() {
            return Err(cx.err("intersection", "a capture-set spec, not a grid solve (read it as a capture problem)"));
        }
        for key in ["estimator", "check"] {
            if cx.has(key) {
                return Err(cx.err(key, format!("[{key}] belongs to a capture-set spec (with [intersection])")));
            }
        }
        if file.safe_distance.is_some() {
            return Err(cx.err("safe_distance", "a safe-distance spec, not a grid solve"));
        }
        if file.occupancy.is_some() {
            return Err(cx.err("occupancy", "an occupancy spec, not a grid solve"));
        }
        let grid = grid(cx, file)?;
        let mut settings = file.solve.clone();
        let (model, control_role, disturbance_role, target, tracking);
        if let Some(t) = &file.tracking {
            for (present, key) in [
                (file.model.is_some(), "model"),
                (file.game.is_some(), "game"),
                (file.target.is_some(), "target"),
                (file.obstacle.is_some(), "obstacle"),
            ] {
                if present {
                    return Err(cx.err(key, format!("a [tracking] problem derives its own [{key}]; remove this table")));
                }
            }
            let (tr, relative) = crate::tracking::pairs::from_spec(cx, t, &grid)?;
            model = Some(relative);
            // The tracker minimizes the largest distance; planner and disturbance maximize it.
            (control_role, disturbance_role) = (Role::Minimize, Role::Maximize);
            target = crate::tracking::error_shape(&tr, grid.ndim());
            if cx.has("solve.mode") && settings.mode != Mode::MaxOverTime {
                return Err(cx.err(
                    "solve.mode",
                    format!("a [tracking] problem is solved max_over_time, not {}", settings.mode.name()),
                ));
            }
            settings.mode = Mode::MaxOverTime;
            if settings.converge_tol.is_none() {
                return Err(cx.err(
                    "solve",
                    "a [tracking] problem stops on convergence: give solve.converge_tol (value units, e.g. 0.03 m per \
                     solve.converge_window) and a horizon long enough to reach it",
                ));
            }
            tracking = Some(tr);
        } else {
            model = self::model(cx, file, grid.ndim())?;
            (control_role, disturbance_role) = roles(cx, file.game.as_ref(), model.is_some())?;
            let Some(t) = &file.target else {
                return Err(cx.err("target", "missing [target] (the set whose signed distance is l(x))"));
            };
            target = shape(cx, t, "target", grid.ndim())?;
            tracking = None;
        }
        let obstacle = file.obstacle.as_ref().map(|o| shape(cx, o, "obstacle", grid.ndim())).transpose()?;
        let axis_labels = axis_labels(cx, file, model.as_ref().map(|m| m.id), grid.ndim())?;
        settings.validate().map_err(|e| settings_error(cx, &e))?;
        needs_of(cx, &settings, model.is_some(), obstacle.is_some())?;
        let name = match &file.name {
            Some(n) if n.trim().is_empty() => return Err(cx.err("name", "must not be empty")),
            Some(n) => n.clone(),
            None => path.and_then(|p| p.file_stem()).map_or("table".into(), |s| s.to_string_lossy().into_owned()),
        };
        Problem {
            name,
            spec_text: text.to_string(),
            spec_path: path.map(Path::to_path_buf),
            grid,
            axis_labels,
            model,
            control_role,
            disturbance_role,
            target,
            obstacle,
            settings,
            tracking,
        }
        .checked(cx)
    }

    fn checked(self, cx: &Ctx<'_>) -> Result<Self, SpecError> {
        solver::check(&self.job()).map_err(|e| settings_error(cx, &e))?;
        Ok(self)
    }

    /// What the solver reads of this problem.
    pub fn job(&self) -> Job<'_> {
        Job {
            grid: &self.grid,
            model: self.model.as_ref(),
            roles: (self.control_role, self.disturbance_role),
            target: &self.target,
            obstacle: self.obstacle.as_ref(),
            settings: &self.settings,
            region: self.tracking.as_ref().map(|t| t as &dyn ConvergeRegion),
        }
    }

    /// The runtime model (the same code the controller runs).
    pub fn runtime_model(&self) -> Option<Model> {
        // Parameters were validated by this very call when the problem was made.
        self.model.as_ref().and_then(|m| Model::from_params(m.id as u32, &m.params).ok())
    }

    /// l(x): the target's signed distance at every node.
    pub fn initial_value(&self) -> Vec<f32> {
        self.job().initial_value()
    }
}

/// The axes' names and units: the spec's where given, else the model's state names and units.
fn axis_labels(
    cx: &Ctx<'_>,
    f: &SpecFile,
    model: Option<ModelId>,
    ndim: usize,
) -> Result<Vec<(String, String)>, SpecError> {
    let g = f.grid.as_ref();
    let mut labels: Vec<(String, String)> = (0..ndim)
        .map(|i| {
            let of = |list: Option<&'static [&'static str]>| list.and_then(|l| l.get(i)).map_or("", |s| s).to_string();
            (of(model.map(ModelId::state_names)), of(model.map(ModelId::state_units)))
        })
        .collect();
    for (key, given, unit) in
        [("names", g.and_then(|g| g.names.as_ref()), false), ("units", g.and_then(|g| g.units.as_ref()), true)]
    {
        let Some(given) = given else { continue };
        if given.len() != ndim {
            return Err(cx.err(format!("grid.{key}"), format!("{} entries for {ndim} axes", given.len())));
        }
        for (i, text) in given.iter().enumerate() {
            let slot = &mut labels[i];
            if unit { slot.1.clone_from(text) } else { slot.0.clone_from(text) }
        }
    }
    for (i, (name, unit)) in labels.iter().enumerate() {
        if reachtab_tables::AxisLabel::new(name, "").is_none() {
            return Err(cx.err(format!("grid.names[{i}]"), "at most 24 bytes, no control characters"));
        }
        if reachtab_tables::AxisLabel::new("", unit).is_none() {
            return Err(cx.err(format!("grid.units[{i}]"), "at most 24 bytes, no control characters"));
        }
    }
    Ok(labels)
}

fn grid(cx: &Ctx<'_>, f: &SpecFile) -> Result<Grid, SpecError> {
    let Some(g) = &f.grid else {
        return Err(cx.err("grid", "missing [grid] (lo, hi, n, and periodic per axis)"));
    };
    let d = g.lo.len();
    if d == 0 {
        return Err(cx.err("grid.lo", "empty grid: give at least one axis"));
    }
    if d > MAX_DIMS {
        return Err(cx.err("grid.lo", format!("{d} axes; at most {MAX_DIMS} are supported")));
    }
    if g.hi.len() != d {
        return Err(cx.err("grid.hi", format!("{} entries, but grid.lo has {d}", g.hi.len())));
    }
    if g.n.len() != d {
        return Err(cx.err("grid.n", format!("{} entries, but grid.lo has {d}", g.n.len())));
    }
    let periodic = match &g.periodic {
        Some(p) if p.len() != d => {
            return Err(cx.err("grid.periodic", format!("{} entries, but grid.lo has {d}", p.len())));
        }
        Some(p) => p.clone(),
        None => vec![false; d],
    };
    let mut axes = Vec::with_capacity(d);
    let mut nodes: u64 = 1;
    for (i, (((&lo, &hi), &n), &periodic)) in g.lo.iter().zip(&g.hi).zip(&g.n).zip(&periodic).enumerate() {
        if !lo.is_finite() {
            return Err(cx.err(format!("grid.lo[{i}]"), "must be finite"));
        }
        if !hi.is_finite() {
            return Err(cx.err(format!("grid.hi[{i}]"), "must be finite"));
        }
        if lo >= hi {
            return Err(cx.err(format!("grid.hi[{i}]"), format!("{hi} is not above grid.lo[{i}] = {lo}")));
        }
        if n < 2 {
            return Err(cx.err(format!("grid.n[{i}]"), format!("{n} nodes; at least 2 are needed")));
        }
        if n > MAX_AXIS_NODES {
            return Err(cx.err(format!("grid.n[{i}]"), format!("{n} nodes; at most {MAX_AXIS_NODES} per axis")));
        }
        nodes = nodes.saturating_mul(n);
        axes.push(Axis { lo, hi, n, periodic });
    }
    if nodes > MAX_GRID_NODES {
        return Err(cx.err("grid.n", format!("{nodes} nodes in all; at most {MAX_GRID_NODES}")));
    }
    Ok(Grid::new(axes))
}

fn model(cx: &Ctx<'_>, f: &SpecFile, ndim: usize) -> Result<Option<ModelSpec>, SpecError> {
    let Some(table) = &f.model else { return Ok(None) };
    let known = || ModelId::ALL.iter().map(|m| m.name()).collect::<Vec<_>>().join(", ");
    let name = match table.get("type") {
        Some(toml::Value::String(s)) => s.as_str(),
        Some(_) => return Err(cx.err("model.type", "must be a string naming the model")),
        None => return Err(cx.err("model", format!("missing `type` (one of: {})", known()))),
    };
    let id = ModelId::from_name(name)
        .ok_or_else(|| cx.err("model.type", format!("unknown model `{name}` (known: {})", known())))?;
    let names = id.param_names();
    for key in table.keys() {
        if key != "type" && !names.contains(&key.as_str()) {
            return Err(cx.err(
                format!("model.{key}"),
                format!("unknown parameter of model {name} (expected: {})", names.join(", ")),
            ));
        }
    }
    let mut params = Vec::with_capacity(names.len());
    for p in names {
        let v = match table.get(*p) {
            Some(toml::Value::Float(v)) => *v,
            Some(toml::Value::Integer(v)) => *v as f64,
            Some(_) => return Err(cx.err(format!("model.{p}"), "must be a number")),
            None => return Err(cx.err("model", format!("missing parameter `{p}` of model {name}"))),
        };
        params.push(v);
    }
    if let Err(e) = Model::from_params(id as u32, &params) {
        let key = match e {
            reachtab_runtime::models::ModelError::BadParam { name } => format!("model.{name}"),
            _ => "model".into(),
        };
        return Err(cx.err(key, e.to_string()));
    }
    if id.state_dim() != ndim {
        return Err(
            cx.err("model.type", format!("model {name} has {} states but the grid has {ndim} axes", id.state_dim()))
        );
    }
    Ok(Some(ModelSpec { id, params }))
}

fn roles(cx: &Ctx<'_>, game: Option<&GameSpec>, has_model: bool) -> Result<(Role, Role), SpecError> {
    let to = |r: RoleSpec| match r {
        RoleSpec::Maximize => Role::Maximize,
        RoleSpec::Minimize => Role::Minimize,
    };
    match (game, has_model) {
        (None, false) => Ok((Role::Absent, Role::Absent)),
        (None, true) => {
            Err(cx.err("model", "a model needs a [game] table: control = \"maximize\" (avoid) or \"minimize\" (reach)"))
        }
        (Some(_), false) => Err(cx.err("game", "[game] without a [model]")),
        (Some(g), true) => {
            let c = to(g.control);
            let d = match g.disturbance {
                Some(d) => to(d),
                None if c == Role::Maximize => Role::Minimize,
                None => Role::Maximize,
            };
            Ok((c, d))
        }
    }
}

fn shape(cx: &Ctx<'_>, s: &ShapeSpec, key: &str, ndim: usize) -> Result<Shape, SpecError> {
    let check_axes = |axes: &[usize], what: &str| -> Result<(), SpecError> {
        if axes.is_empty() {
            return Err(cx.err(format!("{key}.axes"), "must list at least one axis"));
        }
        for (i, &a) in axes.iter().enumerate() {
            if a >= ndim {
                return Err(cx.err(format!("{key}.axes[{i}]"), format!("axis {a} does not exist (grid has {ndim})")));
            }
            if axes[..i].contains(&a) {
                return Err(cx.err(format!("{key}.axes[{i}]"), format!("axis {a} listed twice in the {what}")));
            }
        }
        Ok(())
    };
    let check_len = |v: &[f64], field: &str, want: usize| -> Result<(), SpecError> {
        if v.len() != want {
            return Err(cx.err(format!("{key}.{field}"), format!("{} entries for {want} axes", v.len())));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(cx.err(format!("{key}.{field}[{i}]"), "must be finite"));
        }
        Ok(())
    };
    let all = || (0..ndim).collect::<Vec<_>>();
    let ball = |axes: Vec<usize>, center: &[f64], radius: f64, what: &str| -> Result<Shape, SpecError> {
        check_axes(&axes, what)?;
        check_len(center, "center", axes.len())?;
        // Radius 0 is a point (or a line, for a cylinder): l is then the distance to it, the
        // error function of tracking problems.
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(cx.err(format!("{key}.radius"), "must be finite and non-negative"));
        }
        Ok(Shape::Ball { axes, center: center.to_vec(), radius })
    };
    Ok(match s {
        ShapeSpec::Ball { axes, center, radius } => ball(axes.clone().unwrap_or_else(all), center, *radius, "ball")?,
        ShapeSpec::Cylinder { axes, center, radius } => ball(axes.clone(), center, *radius, "cylinder")?,
        ShapeSpec::Box { axes, lo, hi } => {
            let axes = axes.clone().unwrap_or_else(all);
            check_axes(&axes, "box")?;
            check_len(lo, "lo", axes.len())?;
            check_len(hi, "hi", axes.len())?;
            if let Some(i) = lo.iter().zip(hi).position(|(l, h)| l >= h) {
                return Err(cx.err(format!("{key}.hi[{i}]"), format!("{} is not above lo[{i}] = {}", hi[i], lo[i])));
            }
            Shape::Box { axes, lo: lo.clone(), hi: hi.clone() }
        }
        ShapeSpec::HalfSpace { normal, offset } => {
            check_len(normal, "normal", ndim)?;
            let norm = normal.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm == 0.0 {
                return Err(cx.err(format!("{key}.normal"), "must not be zero"));
            }
            if !offset.is_finite() {
                return Err(cx.err(format!("{key}.offset"), "must be finite"));
            }
            Shape::HalfSpace { normal: normal.iter().map(|v| v / norm).collect(), offset: offset / norm }
        }
        ShapeSpec::Union { of } | ShapeSpec::Intersection { of } => {
            if of.is_empty() {
                return Err(cx.err(format!("{key}.of"), "must list at least one shape"));
            }
            let members = of
                .iter()
                .enumerate()
                .map(|(i, m)| shape(cx, m, &format!("{key}.of[{i}]"), ndim))
                .collect::<Result<Vec<_>, _>>()?;
            if matches!(s, ShapeSpec::Union { .. }) { Shape::Union(members) } else { Shape::Intersection(members) }
        }
        ShapeSpec::Complement { of } => Shape::Complement(Box::new(shape(cx, of, &format!("{key}.of"), ndim)?)),
    })
}

/// A settings error as a spec error: the key under `[solve]` (or the grid's) and its line.
fn settings_error(cx: &Ctx<'_>, e: &SettingsError) -> SpecError {
    let field = e.field();
    let key = if field.starts_with("grid.") { field } else { format!("solve.{field}") };
    cx.err(key, e.to_string())
}

/// What the settings need of the rest of the spec.
fn needs_of(cx: &Ctx<'_>, settings: &Settings, has_model: bool, has_obstacle: bool) -> Result<(), SpecError> {
    if settings.horizon > 0.0 && !has_model {
        return Err(cx.err("solve.horizon", "a horizon above 0 needs a [model] to integrate"));
    }
    if settings.mode == Mode::ReachAvoid && !has_obstacle {
        return Err(cx.err("solve.mode", "reach_avoid needs an [obstacle]"));
    }
    if settings.mode == Mode::MaxOverTime && has_obstacle {
        return Err(cx.err("obstacle", "max_over_time takes no obstacle"));
    }
    Ok(())
}
