//! The tracker/planner pairs a `[tracking]` table may name: for each tracker type, its relative
//! model, its position axes and parameters, and the physical checks its grid must pass
//! (the quadrotor's attitude box, the 5D car's envelope). Every refusal names its spec key.

use super::Tracking;
use crate::grid::Grid;
use crate::solver::ModelSpec;
use crate::spec::{Ctx, PlannerSpec, SpecError, TrackingSpec};
use reachtab_runtime::models::{Model, ModelError, ModelId};

/// A tracker type with a relative map to a point planner.
struct Pair {
    /// The relative model the solve uses.
    relative: ModelId,
    /// The grid axes that are position coordinates.
    position_axes: Vec<usize>,
    /// The tracker's parameters this problem needs, in the order the spec lists them.
    params: &'static [&'static str],
    /// Parameters accepted but not needed here (those of the tracker's other subsystems).
    accepted: &'static [&'static str],
    /// The planner's position coordinates (entries of `max_speed` and `disturbance`).
    planner_dim: usize,
    /// The planner coordinates this problem tracks, one per position axis.
    planner_axes: Vec<usize>,
    /// Names of the position axes (`teb_<name>`).
    axis_names: Vec<String>,
    /// The subsystem, for trackers solved by decomposition.
    subsystem: Option<String>,
}

/// The near-hover quadrotor's parameters (FaSTrack's 10D model, `runtime::models::quadrotor`).
const QUAD_LATERAL: &[&str] = &["gravity", "d0", "d1", "n0", "max_angle"];
const QUAD_VERTICAL: &[&str] = &["gravity", "thrust_gain", "max_thrust"];
const QUAD_ALL: &[&str] = &["gravity", "d0", "d1", "n0", "max_angle", "thrust_gain", "max_thrust"];

/// The 5D car's parameters (`runtime::models::DynamicCarRelative`, less the planner's).
const DYNAMIC_CAR: &[&str] = &[
    "max_accel",
    "max_angular_accel",
    "min_speed",
    "max_speed",
    "max_turn_rate",
    "max_accel_disturbance",
    "max_angular_disturbance",
];

/// Fewest cells a 5D car's speed or turn-rate limits may span.
const ENVELOPE_MIN_CELLS: f64 = 5.0;

const SUPPORTED_TRACKERS: &str = "dubins_car, double_integrator, planar_point_mass, near_hover_quadrotor (point planners); \
                                  dynamic_car (dubins planner)";

/// The trackers with a relative map to their planner, by spec name.
fn tracking_pair(cx: &Ctx<'_>, name: &str, t: &TrackingSpec) -> Result<Pair, SpecError> {
    let supported = SUPPORTED_TRACKERS;
    let states = |id: ModelId, axes: &[usize]| axes.iter().map(|&k| id.state_names()[k].to_string()).collect();
    let whole = |relative: ModelId, axes: Vec<usize>, params: &'static [&'static str]| Pair {
        relative,
        axis_names: states(relative, &axes),
        planner_dim: axes.len(),
        planner_axes: (0..axes.len()).collect(),
        position_axes: axes,
        params,
        accepted: &[],
        subsystem: None,
    };
    let sub = t.tracker.get("subsystem");
    if name != "near_hover_quadrotor" && sub.is_some() {
        return Err(cx.err("tracking.tracker.subsystem", format!("tracker {name} is solved whole (no subsystems)")));
    }
    Ok(match name {
        "dubins_car" => whole(ModelId::DubinsCar, vec![0, 1], &["speed", "max_turn_rate"]),
        "double_integrator" => whole(ModelId::TrackingIntegrator, vec![0], &["max_accel", "max_disturbance"]),
        "planar_point_mass" => whole(ModelId::PlanarTrackingIntegrator, vec![0, 2], &["max_accel", "max_disturbance"]),
        "dynamic_car" => whole(ModelId::DynamicCarRelative, vec![0, 1], DYNAMIC_CAR),
        "near_hover_quadrotor" => {
            // The 10D model is solved by exact decomposition: one spec per chain.
            let sub = match sub {
                Some(toml::Value::String(s)) => s.as_str(),
                Some(_) => return Err(cx.err("tracking.tracker.subsystem", "must be \"x\", \"y\" or \"z\"")),
                None => {
                    return Err(cx.err(
                        "tracking.tracker",
                        "missing `subsystem`: the 10D near-hover quadrotor is solved by decomposition, one spec \
                         per chain (\"x\" and \"y\": 4D position, velocity, angle, angle rate; \"z\": 2D)",
                    ));
                }
            };
            let (relative, axis, params) = match sub {
                "x" => (ModelId::QuadrotorLateral, 0, QUAD_LATERAL),
                "y" => (ModelId::QuadrotorLateral, 1, QUAD_LATERAL),
                "z" => (ModelId::QuadrotorVertical, 2, QUAD_VERTICAL),
                other => {
                    return Err(cx.err(
                        "tracking.tracker.subsystem",
                        format!("`{other}` is not a subsystem of near_hover_quadrotor (x, y or z)"),
                    ));
                }
            };
            Pair {
                relative,
                position_axes: vec![0],
                params,
                accepted: QUAD_ALL,
                planner_dim: 3,
                planner_axes: vec![axis],
                axis_names: vec![sub.to_string()],
                subsystem: Some(sub.to_string()),
            }
        }
        _ => {
            return Err(cx.err(
                "tracking.tracker.type",
                format!("`{name}` has no relative map to a planner yet (supported trackers: {supported})"),
            ));
        }
    })
}

/// The tracking problem a `[tracking]` table gives on `grid`, and its relative model.
pub(crate) fn from_spec(cx: &Ctx<'_>, t: &TrackingSpec, grid: &Grid) -> Result<(Tracking, ModelSpec), SpecError> {
    let mut tracking = tracking_problem(cx, t, grid)?;
    let model = relative_model(cx, &mut tracking, grid)?;
    Ok((tracking, model))
}

fn tracking_problem(cx: &Ctx<'_>, t: &TrackingSpec, grid: &Grid) -> Result<Tracking, SpecError> {
    let supported = SUPPORTED_TRACKERS;
    let name = match t.tracker.get("type") {
        Some(toml::Value::String(s)) => s.as_str(),
        Some(_) => return Err(cx.err("tracking.tracker.type", "must be a string naming the tracker model")),
        None => return Err(cx.err("tracking.tracker", format!("missing `type` (supported trackers: {supported})"))),
    };
    let pair = tracking_pair(cx, name, t)?;
    let relative = pair.relative;
    for key in t.tracker.keys() {
        // The Dubins car's own disturbance acts on its position rates: that is
        // tracking.disturbance. A point mass's acts on its acceleration: its own.
        if key == "max_disturbance" && name == "dubins_car" {
            return Err(cx.err(
                "tracking.tracker.max_disturbance",
                "give the disturbance of a tracking problem as tracking.disturbance (one bound per position axis)",
            ));
        }
        let known = pair.params.contains(&key.as_str()) || pair.accepted.contains(&key.as_str());
        if key != "type" && key != "subsystem" && !known {
            let all = if pair.accepted.is_empty() { pair.params } else { pair.accepted };
            return Err(cx.err(
                format!("tracking.tracker.{key}"),
                format!("unknown parameter of tracker {name} (expected: {})", all.join(", ")),
            ));
        }
    }
    let number = |p: &str| match t.tracker.get(p) {
        Some(toml::Value::Float(v)) => Ok(Some(*v)),
        Some(toml::Value::Integer(v)) => Ok(Some(*v as f64)),
        Some(_) => Err(cx.err(format!("tracking.tracker.{p}"), "must be a number")),
        None => Ok(None),
    };
    for p in pair.accepted {
        number(p)?;
    }
    let mut params = Vec::new();
    for p in pair.params {
        let v = match number(p)? {
            Some(v) => v,
            // A tracker's own disturbances (a point mass's on its acceleration, a 5D car's on
            // its accelerations) may be left out.
            None if p.ends_with("_disturbance") => 0.0,
            None => return Err(cx.err("tracking.tracker", format!("missing parameter `{p}` of tracker {name}"))),
        };
        params.push((p.to_string(), v));
    }
    let np = pair.planner_dim;
    let dubins_only = pair.relative == ModelId::DynamicCarRelative;
    let (max_speed, planner_turn_rate) = match &t.planner {
        PlannerSpec::Point { .. } if dubins_only => {
            return Err(cx.err(
                "tracking.planner.type",
                format!(
                    "the {name} tracker follows a Dubins planner (type = \"dubins\", speed, max_turn_rate): a point \
                     planner can stop and turn on the spot, which a car with bounded accelerations cannot follow"
                ),
            ));
        }
        PlannerSpec::Point { max_speed } => (max_speed.clone(), None),
        PlannerSpec::Dubins { .. } if !dubins_only => {
            return Err(cx.err(
                "tracking.planner.type",
                format!("a dubins planner is followed by the dynamic_car tracker; {name} follows a point planner"),
            ));
        }
        PlannerSpec::Dubins { speed, max_turn_rate } => {
            for (key, v) in [("tracking.planner.speed", speed), ("tracking.planner.max_turn_rate", max_turn_rate)] {
                if !(v.is_finite() && *v >= 0.0) {
                    return Err(cx.err(key, "must be finite and non-negative"));
                }
            }
            (vec![*speed; np], Some(*max_turn_rate))
        }
    };
    let max_speed = &max_speed;
    if max_speed.len() != np {
        let coords = if pair.subsystem.is_some() {
            "x, y, z (each subsystem spec gives the whole planner and takes its own axis)".to_string()
        } else {
            pair.axis_names.join(", ")
        };
        return Err(cx.err(
            "tracking.planner.max_speed",
            format!(
                "{} entries, but the tracker {name} has {np} position coordinates ({coords}): the relative state \
                 is tracker minus planner in each, so the planner must move in the same {np}",
                max_speed.len(),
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
        let what = pair
            .subsystem
            .as_ref()
            .map_or_else(|| format!("a {name} tracker"), |s| format!("subsystem {s} of a {name}"));
        return Err(cx.err(
            "grid.lo",
            format!(
                "{} axes, but the relative state of {what} has {} ({})",
                grid.ndim(),
                relative.state_dim(),
                relative.state_names().join(", ")
            ),
        ));
    }
    for &k in &pair.position_axes {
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
        tracker: name.to_string(),
        subsystem: pair.subsystem,
        relative,
        tracker_params: params,
        planner_max_speed: if planner_turn_rate.is_some() {
            vec![max_speed[0]]
        } else {
            pair.planner_axes.iter().map(|&i| max_speed[i]).collect()
        },
        planner_turn_rate,
        disturbance: pair.planner_axes.iter().map(|&i| disturbance[i]).collect(),
        position_axes: pair.position_axes,
        axis_names: pair.axis_names,
        internal: Vec::new(),
        origin: Vec::new(),
        envelope: Vec::new(),
        error: t.error,
    })
}

/// The relative dynamics as a registered model; fills in `t.internal` (the invariant box of
/// states the error does not drive, which the grid must hold).
fn relative_model(cx: &Ctx<'_>, t: &mut Tracking, grid: &Grid) -> Result<ModelSpec, SpecError> {
    if t.relative == ModelId::DynamicCarRelative {
        return dynamic_car_model(cx, t, grid);
    }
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
        ModelId::QuadrotorLateral => vec![get("gravity"), get("d0"), get("d1"), get("n0"), get("max_angle"), b[0]],
        ModelId::QuadrotorVertical => vec![get("gravity"), get("thrust_gain"), get("max_thrust"), b[0]],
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
        let hint = if t.relative == ModelId::QuadrotorLateral && key == "tracking.tracker.max_angle" {
            " (a tilt in (0, pi/2) rad)"
        } else {
            ""
        };
        return Err(cx.err(key, format!("{e}{hint}")));
    }
    if t.relative == ModelId::QuadrotorVertical && get("thrust_gain") * get("max_thrust") <= get("gravity") {
        return Err(cx.err(
            "tracking.tracker.max_thrust",
            format!(
                "thrust_gain * max_thrust = {} does not exceed gravity {}: the quadrotor cannot hover, let alone climb",
                get("thrust_gain") * get("max_thrust"),
                get("gravity")
            ),
        ));
    }
    if t.relative == ModelId::QuadrotorLateral {
        // The attitude chain is driven by the command alone: from rest it stays in a box the
        // grid must hold with room for the stencil, and no angle may reach pi/2 (tan).
        let (angle, rate) =
            super::attitude_box(get("d0"), get("d1"), get("n0"), get("max_angle")).ok_or_else(|| {
                cx.err(
                    "tracking.tracker.d0",
                    "the attitude loop s^2 + d1 s + d0 must be stable (d0, d1 > 0) and settle within 1e7 ms-steps",
                )
            })?;
        let axes = grid.axes();
        if angle + super::MIN_CLEARANCE_CELLS as f64 * axes[2].spacing() >= std::f64::consts::FRAC_PI_2 {
            return Err(cx.err(
                "tracking.tracker.max_angle",
                format!(
                    "from rest the angle reaches +-{angle:.4} rad, too close to pi/2 (where tan is infinite) for a grid \
                     to hold it: lower max_angle or n0"
                ),
            ));
        }
        for (k, bound, what) in [(2usize, angle, "angle"), (3, rate, "angle rate")] {
            if bound < axes[k].spacing() {
                return Err(cx.err(
                    format!("grid.n[{k}]"),
                    format!(
                        "the {what} box +-{bound:.4} is narrower than a cell ({:.4}): refine the axis so the box holds \
                         nodes around 0",
                        axes[k].spacing()
                    ),
                ));
            }
        }
        for (k, bound, what) in [(2usize, angle, "angle"), (3, rate, "angle rate")] {
            let a = &axes[k];
            let need = bound + super::MIN_CLEARANCE_CELLS as f64 * a.spacing();
            if a.periodic || a.lo > -need || a.hi < need {
                return Err(cx.err(
                    format!("grid.lo[{k}]"),
                    format!(
                        "the {what} of the quadrotor reaches +-{bound:.4} from rest under |S| <= max_angle; the grid \
                         must hold [-{need:.4}, {need:.4}] (that plus {} cells), got [{}, {}]",
                        super::MIN_CLEARANCE_CELLS,
                        a.lo,
                        a.hi
                    ),
                ));
            }
        }
        t.internal = vec![(2, angle), (3, rate)];
    }
    Ok(ModelSpec { id: t.relative, params })
}

/// The 5D car against a Dubins planner: the relative model, and the checks its grid needs.
fn dynamic_car_model(cx: &Ctx<'_>, t: &mut Tracking, grid: &Grid) -> Result<ModelSpec, SpecError> {
    let get = |n: &str| t.tracker_params.iter().find(|(k, _)| k == n).map_or(0.0, |(_, v)| *v);
    let (speed, turn) = (t.planner_max_speed[0], t.planner_turn_rate.unwrap_or(0.0));
    if (t.disturbance[0] - t.disturbance[1]).abs() > 1e-12 * t.disturbance[0].abs().max(1.0) {
        return Err(cx.err(
            "tracking.disturbance",
            format!(
                "the planner's frame turns, so the position disturbance is one bound for both axes there (got {:?}); \
                 a world-frame box of half-width d is covered by [d*sqrt(2), d*sqrt(2)]",
                t.disturbance
            ),
        ));
    }
    let params = vec![
        speed,
        get("max_accel"),
        get("max_angular_accel"),
        turn,
        t.disturbance[0],
        get("max_accel_disturbance"),
        get("max_angular_disturbance"),
    ];
    if let Err(e) = Model::from_params(ModelId::DynamicCarRelative as u32, &params) {
        let key = match e {
            ModelError::BadParam { name: "max_position_disturbance" } => "tracking.disturbance".to_string(),
            ModelError::BadParam { name: "planner_speed" } => "tracking.planner.speed".to_string(),
            ModelError::BadParam { name: "planner_max_turn_rate" } => "tracking.planner.max_turn_rate".to_string(),
            ModelError::BadParam { name } => format!("tracking.tracker.{name}"),
            _ => "tracking.tracker".into(),
        };
        return Err(cx.err(key, e.to_string()));
    }
    // The tracker must be able to hold its speed and turn rate against their disturbances,
    // or they drift to the grid's edge whatever it does.
    for (u, d) in [("max_accel", "max_accel_disturbance"), ("max_angular_accel", "max_angular_disturbance")] {
        if get(u) <= get(d) {
            return Err(cx.err(
                format!("tracking.tracker.{u}"),
                format!(
                    "{u} = {} does not exceed {d} = {}: the tracker cannot hold its state against the disturbance",
                    get(u),
                    get(d)
                ),
            ));
        }
    }
    // The physical envelope: the tracker must be able to match the planner.
    let (vmin, vmax, wmax) = (get("min_speed"), get("max_speed"), get("max_turn_rate"));
    for (key, v) in [("min_speed", vmin), ("max_speed", vmax), ("max_turn_rate", wmax)] {
        if !v.is_finite() {
            return Err(cx.err(format!("tracking.tracker.{key}"), "must be finite"));
        }
    }
    if vmin >= vmax {
        return Err(cx.err("tracking.tracker.max_speed", format!("must exceed min_speed ({vmax} <= {vmin})")));
    }
    if !(vmin <= speed && speed <= vmax) {
        let key = if vmin > speed { "tracking.tracker.min_speed" } else { "tracking.tracker.max_speed" };
        return Err(
            cx.err(key, format!("the tracker's speeds [{vmin}, {vmax}] must include the planner's speed {speed}"))
        );
    }
    if wmax <= 0.0 {
        return Err(cx.err("tracking.tracker.max_turn_rate", "must be positive"));
    }
    if wmax < turn {
        return Err(cx.err(
            "tracking.tracker.max_turn_rate",
            format!("{wmax} is below the planner's max_turn_rate {turn}: the tracker cannot turn with the planner"),
        ));
    }
    let axes = grid.axes();
    let h = &axes[2];
    if !h.periodic || ((h.hi - h.lo) - std::f64::consts::TAU).abs() > 1e-9 {
        return Err(cx.err(
            "grid.periodic[2]",
            format!(
                "axis 2 is the heading difference: it must be periodic with period 2 pi (got [{}, {}), periodic {})",
                h.lo, h.hi, h.periodic
            ),
        ));
    }
    // The grid holds the envelope with room for the stencil (the sublevel sets end just
    // outside it; the solve checks their clearance).
    for (k, lo, hi, what) in [(3usize, vmin, vmax, "speed"), (4, -wmax, wmax, "turn rate")] {
        let a = &axes[k];
        let room = super::MIN_CLEARANCE_CELLS as f64 * a.spacing();
        let slack = 1e-9 * a.spacing();
        if a.periodic || a.lo > lo - room + slack || a.hi < hi + room - slack {
            let key = if a.periodic {
                format!("grid.periodic[{k}]")
            } else if a.lo > lo - room + slack {
                format!("grid.lo[{k}]")
            } else {
                format!("grid.hi[{k}]")
            };
            return Err(cx.err(
                key,
                format!(
                    "axis {k} is the tracker's {what}: it must be non-periodic and hold its limits [{lo}, {hi}] with {} \
                     cells to spare ([{:.4}, {:.4}]), got [{}, {}]",
                    super::MIN_CLEARANCE_CELLS,
                    lo - room,
                    hi + room,
                    a.lo,
                    a.hi
                ),
            ));
        }
        // The limits are kinks of l; a band a few cells wide is all kink to the WENO stencil,
        // and the dissipation then pins V to l (measured: 2 cells across the speed limits
        // froze V at l; 5 cells gave the expected growth).
        let cells = (hi - lo) / a.spacing();
        if cells < ENVELOPE_MIN_CELLS - 1e-9 {
            return Err(cx.err(
                format!("grid.n[{k}]"),
                format!(
                    "the {what} limits [{lo}, {hi}] span {cells:.1} cells; at least {ENVELOPE_MIN_CELLS} are needed \
                     (the value is not resolved between them): refine axis {k}"
                ),
            ));
        }
    }
    // At rest with the planner the tracker moves at the planner's speed and does not turn.
    t.origin = vec![(3, speed)];
    t.envelope = vec![(3, vmin, vmax), (4, -wmax, wmax)];
    Ok(ModelSpec { id: ModelId::DynamicCarRelative, params })
}
