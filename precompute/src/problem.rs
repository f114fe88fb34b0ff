//! A validated problem: what a spec means, with every inconsistency reported against the key
//! that causes it.

use crate::grid::Grid;
use crate::shapes::Shape;
use crate::spec::{self, GameSpec, PlannerSpec, RoleSpec, ShapeSpec, SolveSpec, SpecError, SpecFile, TrackingSpec};
use crate::tracking::Tracking;
use reachtab_runtime::Role;
use reachtab_runtime::models::{Model, ModelError, ModelId};
use reachtab_tables::{Axis, MAX_AXIS_NODES, MAX_DIMS};
use std::path::{Path, PathBuf};

/// Largest grid a spec may ask for (nodes). Keeps a typo from asking for terabytes.
pub const MAX_GRID_NODES: u64 = 1 << 34;

/// The model of a problem: registry id plus the `f64` parameter vector in registry order.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// Registry id.
    pub id: ModelId,
    /// Parameters, in the order of `id.param_names()`.
    pub params: Vec<f64>,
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
    /// Solver settings.
    pub solve: SolveSpec,
    /// The tracking problem this is, if it is one (its model, roles, target and mode were
    /// derived from it).
    pub tracking: Option<Tracking>,
}

struct Ctx<'a> {
    text: &'a str,
    path: Option<&'a Path>,
}

impl Ctx<'_> {
    fn err(&self, key: impl Into<String>, message: impl Into<String>) -> SpecError {
        let key = key.into();
        SpecError {
            path: self.path.map(Path::to_path_buf),
            line: spec::line_of(self.text, &key),
            key,
            message: message.into(),
        }
    }
}

impl Problem {
    /// Reads and validates a spec file.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|e| SpecError {
            path: Some(path.to_path_buf()),
            key: String::new(),
            line: None,
            message: format!("cannot read spec: {e}"),
        })?;
        Self::from_str(&text, Some(path))
    }

    /// Validates spec text (`path` is for messages and the default name).
    pub fn from_str(text: &str, path: Option<&Path>) -> Result<Self, SpecError> {
        let file = spec::parse(text, path)?;
        let cx = Ctx { text, path };
        let grid = grid(&cx, &file)?;
        let (model, control_role, disturbance_role, target, tracking, mut solve_spec);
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
            let tr = tracking_problem(&cx, t, &grid)?;
            let relative = relative_model(&cx, &tr)?;
            model = Some(relative);
            // The tracker minimizes the largest distance; planner and disturbance maximize it.
            (control_role, disturbance_role) = (Role::Minimize, Role::Maximize);
            target = crate::tracking::error_shape(&tr, grid.ndim());
            solve_spec = file.solve.clone();
            match mode_key(text) {
                None => solve_spec.mode = crate::spec::ModeSpec::MaxOverTime,
                Some(m) if m == "max_over_time" => {}
                Some(m) => {
                    return Err(cx.err("solve.mode", format!("a [tracking] problem is solved max_over_time, not {m}")));
                }
            }
            if solve_spec.converge_tol.is_none() {
                return Err(cx.err(
                    "solve",
                    "a [tracking] problem stops on convergence: give solve.converge_tol (value units, e.g. 0.03 m per \
                     solve.converge_window) and a horizon long enough to reach it",
                ));
            }
            tracking = Some(tr);
        } else {
            model = self::model(&cx, &file, grid.ndim())?;
            (control_role, disturbance_role) = roles(&cx, file.game.as_ref(), model.is_some())?;
            let Some(t) = &file.target else {
                return Err(cx.err("target", "missing [target] (the set whose signed distance is l(x))"));
            };
            target = shape(&cx, t, "target", grid.ndim())?;
            solve_spec = file.solve.clone();
            tracking = None;
        }
        let obstacle = file.obstacle.as_ref().map(|o| shape(&cx, o, "obstacle", grid.ndim())).transpose()?;
        let solve = solve(&cx, &solve_spec, model.is_some(), obstacle.is_some())?;
        let name = match &file.name {
            Some(n) if n.trim().is_empty() => return Err(cx.err("name", "must not be empty")),
            Some(n) => n.clone(),
            None => path.and_then(|p| p.file_stem()).map_or("table".into(), |s| s.to_string_lossy().into_owned()),
        };
        Ok(Problem {
            name,
            spec_text: text.to_string(),
            spec_path: path.map(Path::to_path_buf),
            grid,
            model,
            control_role,
            disturbance_role,
            target,
            obstacle,
            solve,
            tracking,
        })
    }

    /// The runtime model (the same code the controller runs).
    pub fn runtime_model(&self) -> Option<Model> {
        // Parameters were validated by this very call when the problem was made.
        self.model.as_ref().and_then(|m| Model::from_params(m.id as u32, &m.params).ok())
    }

    /// l(x): the target's signed distance at every node.
    pub fn initial_value(&self) -> Vec<f32> {
        let periods = self.grid.periods();
        self.grid.tabulate(|x| self.target.signed_distance(x, &periods))
    }
}

fn grid(cx: &Ctx<'_>, f: &SpecFile) -> Result<Grid, SpecError> {
    let g = &f.grid;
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

/// `solve.mode` as written, if it is.
fn mode_key(text: &str) -> Option<String> {
    let doc: toml::Table = text.parse().ok()?;
    Some(doc.get("solve")?.get("mode")?.as_str()?.to_string())
}

/// The tracker models with a relative map to a point planner: the relative model, the
/// position axes and the tracker's own parameters (others are refused).
fn tracking_pair(id: ModelId) -> Option<(ModelId, Vec<usize>, &'static [&'static str])> {
    Some(match id {
        ModelId::DubinsCar => (ModelId::DubinsCar, vec![0, 1], &["speed", "max_turn_rate"]),
        ModelId::DoubleIntegrator => (ModelId::TrackingIntegrator, vec![0], &["max_accel", "max_disturbance"]),
        ModelId::PlanarPointMass => (ModelId::PlanarTrackingIntegrator, vec![0, 2], &["max_accel", "max_disturbance"]),
        _ => return None,
    })
}

fn tracking_problem(cx: &Ctx<'_>, t: &TrackingSpec, grid: &Grid) -> Result<Tracking, SpecError> {
    let supported = "dubins_car, double_integrator, planar_point_mass";
    let name = match t.tracker.get("type") {
        Some(toml::Value::String(s)) => s.as_str(),
        Some(_) => return Err(cx.err("tracking.tracker.type", "must be a string naming the tracker model")),
        None => return Err(cx.err("tracking.tracker", format!("missing `type` (supported trackers: {supported})"))),
    };
    let Some((id, (relative, position_axes, names))) =
        ModelId::from_name(name).and_then(|id| tracking_pair(id).map(|p| (id, p)))
    else {
        return Err(cx.err(
            "tracking.tracker.type",
            format!("`{name}` has no relative map to a point planner yet (supported trackers: {supported})"),
        ));
    };
    for key in t.tracker.keys() {
        // The Dubins car's own disturbance acts on its position rates: that is
        // tracking.disturbance. A point mass's acts on its acceleration: its own.
        if key == "max_disturbance" && id == ModelId::DubinsCar {
            return Err(cx.err(
                "tracking.tracker.max_disturbance",
                "give the disturbance of a tracking problem as tracking.disturbance (one bound per position axis)",
            ));
        }
        if key != "type" && !names.contains(&key.as_str()) {
            return Err(cx.err(
                format!("tracking.tracker.{key}"),
                format!("unknown parameter of tracker {name} (expected: {})", names.join(", ")),
            ));
        }
    }
    let mut params = Vec::new();
    for p in names {
        let v = match t.tracker.get(*p) {
            Some(toml::Value::Float(v)) => *v,
            Some(toml::Value::Integer(v)) => *v as f64,
            Some(_) => return Err(cx.err(format!("tracking.tracker.{p}"), "must be a number")),
            // A point mass's acceleration disturbance may be left out.
            None if *p == "max_disturbance" => 0.0,
            None => return Err(cx.err("tracking.tracker", format!("missing parameter `{p}` of tracker {name}"))),
        };
        params.push((p.to_string(), v));
    }
    let PlannerSpec::Point { max_speed } = &t.planner;
    let np = position_axes.len();
    let axis_names: Vec<&str> = position_axes.iter().map(|&k| relative.state_names()[k]).collect();
    if max_speed.len() != np {
        return Err(cx.err(
            "tracking.planner.max_speed",
            format!(
                "{} entries, but the tracker {name} has {np} position coordinates ({}): the relative state \
                 is tracker minus planner in each, so the planner must move in the same {np}",
                max_speed.len(),
                axis_names.join(", ")
            ),
        ));
    }
    let disturbance = t.disturbance.clone().unwrap_or_else(|| vec![0.0; np]);
    if disturbance.len() != np {
        return Err(cx.err(
            "tracking.disturbance",
            format!("{} entries for the tracker's {np} position coordinates", disturbance.len()),
        ));
    }
    for (key, v) in [("tracking.planner.max_speed", max_speed), ("tracking.disturbance", &disturbance)] {
        if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(cx.err(format!("{key}[{i}]"), "must be finite and non-negative"));
        }
    }
    if grid.ndim() != relative.state_dim() {
        return Err(cx.err(
            "grid.lo",
            format!(
                "{} axes, but the relative state of a {name} tracker has {} ({})",
                grid.ndim(),
                relative.state_dim(),
                relative.state_names().join(", ")
            ),
        ));
    }
    for &k in &position_axes {
        let a = &grid.axes()[k];
        if a.periodic || !(a.lo < 0.0 && a.hi > 0.0) {
            return Err(cx.err(
                format!("grid.lo[{k}]"),
                format!(
                    "position axis {k} must be non-periodic and contain 0 inside (tracker at the planner); got [{}, {}]",
                    a.lo, a.hi
                ),
            ));
        }
    }
    Ok(Tracking {
        tracker: id,
        relative,
        tracker_params: params,
        planner_max_speed: max_speed.clone(),
        disturbance,
        position_axes,
        error: t.error,
    })
}

/// The relative dynamics as a registered model.
fn relative_model(cx: &Ctx<'_>, t: &Tracking) -> Result<ModelSpec, SpecError> {
    let b: Vec<f64> = t.planner_max_speed.iter().zip(&t.disturbance).map(|(p, d)| p + d).collect();
    // The relative models take one adversary bound for all position axes.
    if b.iter().any(|v| (v - b[0]).abs() > 1e-12 * b[0].abs().max(1.0)) {
        return Err(cx.err(
            "tracking.planner.max_speed",
            format!(
                "the {} relative model takes one adversary bound for every position axis, but planner speed + \
                 disturbance is {b:?}",
                t.relative.name()
            ),
        ));
    }
    let get = |n: &str| t.tracker_params.iter().find(|(k, _)| k == n).map_or(0.0, |(_, v)| *v);
    let params = match t.relative {
        ModelId::DubinsCar => vec![get("speed"), get("max_turn_rate"), b[0]],
        _ => vec![get("max_accel"), b[0], get("max_disturbance")],
    };
    if let Err(e) = Model::from_params(t.relative as u32, &params) {
        let key = match e {
            // The adversary's bound comes from the planner and the disturbance.
            ModelError::BadParam { name: "max_rate_disturbance" } => "tracking.planner.max_speed".to_string(),
            ModelError::BadParam { name: "max_disturbance" } if t.relative == ModelId::DubinsCar => {
                "tracking.planner.max_speed".to_string()
            }
            ModelError::BadParam { name: "max_accel_disturbance" } => "tracking.tracker.max_disturbance".to_string(),
            reachtab_runtime::models::ModelError::BadParam { name } => format!("tracking.tracker.{name}"),
            _ => "tracking.tracker".into(),
        };
        return Err(cx.err(key, e.to_string()));
    }
    Ok(ModelSpec { id: t.relative, params })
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

fn solve(cx: &Ctx<'_>, s: &SolveSpec, has_model: bool, has_obstacle: bool) -> Result<SolveSpec, SpecError> {
    if !(s.horizon.is_finite() && s.horizon >= 0.0) {
        return Err(cx.err("solve.horizon", "must be finite and >= 0"));
    }
    if !(s.cfl.is_finite() && s.cfl > 0.0 && s.cfl <= 1.0) {
        return Err(cx.err("solve.cfl", "must be in (0, 1]"));
    }
    for (i, t) in s.save_times.iter().enumerate() {
        if !(t.is_finite() && *t > 0.0 && *t <= s.horizon) {
            return Err(cx.err(format!("solve.save_times[{i}]"), format!("{t} is not in (0, horizon = {}]", s.horizon)));
        }
    }
    if let Some(tol) = s.converge_tol
        && !(tol.is_finite() && tol > 0.0)
    {
        return Err(cx.err("solve.converge_tol", "must be positive"));
    }
    if s.horizon > 0.0 && !has_model {
        return Err(cx.err("solve.horizon", "a horizon above 0 needs a [model] to integrate"));
    }
    // High-order spatial schemes with a lower-order Runge–Kutta step are unstable for
    // transport (forward Euler with ENO2/WENO5, RK2 with ENO3): refuse rather than diverge.
    use crate::spec::{IntegratorSpec as I, SchemeSpec as S};
    let needed = match s.scheme {
        S::Upwind1 => I::Rk1,
        S::Eno2 | S::Weno5 => I::Rk2,
        S::Eno3 => I::Rk3,
    };
    let order = |i: I| match i {
        I::Rk1 => 1,
        I::Rk2 => 2,
        I::Rk3 => 3,
    };
    if order(s.integrator) < order(needed) {
        return Err(cx.err(
            "solve.integrator",
            format!(
                "{:?} needs a Runge–Kutta step of order {} or more (it is unstable with lower)",
                s.scheme,
                order(needed)
            )
            .to_lowercase(),
        ));
    }
    if !(s.converge_window.is_finite() && s.converge_window > 0.0) {
        return Err(cx.err("solve.converge_window", "must be positive"));
    }
    if !(s.checkpoint_every.is_finite() && s.checkpoint_every > 0.0) {
        return Err(cx.err("solve.checkpoint_every", "must be positive (seconds)"));
    }
    if s.mode == crate::spec::ModeSpec::ReachAvoid && !has_obstacle {
        return Err(cx.err("solve.mode", "reach_avoid needs an [obstacle]"));
    }
    if s.mode == crate::spec::ModeSpec::MaxOverTime && has_obstacle {
        return Err(cx.err("obstacle", "max_over_time takes no obstacle"));
    }
    Ok(s.clone())
}
