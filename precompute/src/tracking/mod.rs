//! FaSTrack tracking problems (Herbert, Chen et al. 2017): a tracker with rich dynamics follows
//! a planner with simple ones; in relative coordinates the tracker (control) plays against the
//! planner's velocity plus a disturbance (adversary). The value `V(r)`, the max over time of
//! the distance `l(r)` between the two in the position coordinates, is solved to convergence;
//! its smallest level `teb = min V` is the tracking-error bound: from a relative state with
//! `V(r) <= c`, `c >= teb`, the tracker's optimal control keeps the distance within `c`
//! forever, whatever the planner and disturbance do.
//!
//! Pairs supported so far:
//!
//! | tracker | planner | relative state | relative model |
//! |---|---|---|---|
//! | `dubins_car` (speed `v`, turn rate `ω_max`) | `point` in (x, y), `\|v_i\| <= s_i` | (x_T - x_P, y_T - y_P, θ_T) | [`DubinsCar`](reachtab_runtime::models::DubinsCar) with `max_disturbance = s + d` |
//! | `double_integrator` (`max_accel`, `max_disturbance` on the acceleration) | `point` on a line | (p_T - p_P, v_T) | [`TrackingIntegrator`](reachtab_runtime::models::TrackingIntegrator) |
//! | `planar_point_mass` (same) | `point` in (x, y) | (x_T - x_P, vx_T, y_T - y_P, vy_T) | [`PlanarTrackingIntegrator`](reachtab_runtime::models::PlanarTrackingIntegrator) |
//! | `near_hover_quadrotor`, `subsystem = "x"` or `"y"` | `point` in (x, y, z) | (p_T - p_P, v_T, θ_T, ω_T) of that axis | [`QuadrotorLateral`](reachtab_runtime::models::QuadrotorLateral) |
//! | `near_hover_quadrotor`, `subsystem = "z"` | `point` in (x, y, z) | (z_T - z_P, vz_T) | [`QuadrotorVertical`](reachtab_runtime::models::QuadrotorVertical) |
//! | `dynamic_car` (5D: position, heading, speed `v`, turn rate `ω`; accelerations bounded) | `dubins` (speed `v̂`, `\|ω̂\| <= ω̂_max`) | tracker in the planner's frame, θ_T - θ_P, v, ω | [`DynamicCarRelative`](reachtab_runtime::models::DynamicCarRelative) |
//!
//! The 10D quadrotor is solved by decomposition: its x, y and z chains share no state, control
//! or disturbance, and against a point planner with a box of velocities neither do the
//! relative chains, so each is its own game with `l = |r_axis|` and the three bounds make a
//! box that holds the whole 10D tracking error (exact for the max-axis error, and the box's
//! half-diagonal bounds the Euclidean one). One spec per chain; each gives the whole tracker
//! and planner and names its `subsystem`.
//!
//! The planner's velocity enters the relative dynamics exactly like a disturbance on the
//! tracker's position rates, so both become one adversary bounded by their sum per axis.
//!
//! What is computed from the converged value is [`Bound`]; where no bound can honestly be
//! given (the value did not settle, or its level sets reach the grid's boundary, where the
//! boundary condition and not the dynamics sets the value) the answer is a [`BoundError`] and
//! no table is written.

pub(crate) mod pairs;

use crate::solver::{Job, Solution};
use reachtab_runtime::models::ModelId;

/// Cells of clearance the level set `V <= value_at_origin` must keep from every non-periodic
/// boundary. Values within a few cells of the boundary come from the extrapolated ghost nodes
/// (the WENO5 stencil reaches three nodes), not from the dynamics.
pub const MIN_CLEARANCE_CELLS: usize = 3;

/// Metres of error that one unit (m/s, rad/s) outside a [`Tracking::envelope`] costs in `l`.
/// With it, the sublevel sets the bound uses end just outside the envelope (a level of 0.2 m
/// lets the state leave it by 0.02), so the grid need hold only the envelope and a margin.
pub const ENVELOPE_WEIGHT: f64 = 10.0;

/// See [`Tracking::converge_cap`].
pub const CONVERGE_REGION_FACTOR: f64 = 1.5;

/// A validated tracking problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// The tracker's spec name (`tracking.tracker.type`).
    pub tracker: String,
    /// The subsystem solved, for trackers solved by decomposition (`x`, `y`, `z`).
    pub subsystem: Option<String>,
    /// The relative model the solve uses.
    pub relative: ModelId,
    /// The tracker's parameters, by name (without the disturbance).
    pub tracker_params: Vec<(String, f64)>,
    /// The planner's speed bound per position axis (a point planner), or its one constant
    /// speed (a Dubins planner).
    pub planner_max_speed: Vec<f64>,
    /// A Dubins planner's turn-rate bound (`None`: a point planner).
    pub planner_turn_rate: Option<f64>,
    /// The disturbance bound per position axis.
    pub disturbance: Vec<f64>,
    /// The grid axes that are position coordinates (where `l` measures distance).
    pub position_axes: Vec<usize>,
    /// Names of the position axes (`teb_<name>`, `planner_speed_<name>`, ...).
    pub axis_names: Vec<String>,
    /// Axes of states the tracking error does not drive (a quadrotor's attitude): `(axis, b)`
    /// says that from rest the state stays in `|x_axis| <= b`. The bound and its checks look
    /// only at nodes inside that box (the grid holds it with room to spare; beyond it the
    /// grid's edge, not the dynamics, sets the value, and no tracker starting at rest gets
    /// there).
    pub internal: Vec<(usize, f64)>,
    /// Axes whose state "at rest with the planner" is not 0: a 5D car's speed, which matches
    /// the planner's. [`origin_value`] reads V there.
    pub origin: Vec<(usize, f64)>,
    /// The tracker's physical envelope, `(axis, lo, hi)`: a 5D car's speed and turn-rate
    /// limits. `l` adds [`ENVELOPE_WEIGHT`] times the distance outside it, so `V(r) <= c`
    /// also keeps the state within `c / ENVELOPE_WEIGHT` of the envelope.
    pub envelope: Vec<(usize, f64, f64)>,
    /// How `l` measures the error.
    pub error: crate::spec::ErrorNorm,
}

impl Tracking {
    /// Whether grid node `i` lies in the internal box (always, when there is none).
    /// Also false outside the [`Tracking::envelope`]: the tracker stays within
    /// `V / ENVELOPE_WEIGHT` of it, and beside it `l` is a steep ramp (10 per unit) whose
    /// smoothing by the scheme keeps moving values that all lie far above the levels the bound
    /// uses (the clearance check in [`bound`] still looks past the envelope, see
    /// [`Tracking::in_attitude_box`]).
    pub fn in_internal_box(&self, grid: &crate::grid::Grid, i: usize) -> bool {
        let (axes, strides) = (grid.axes(), grid.strides());
        let x = |k: usize| axes[k].lo + ((i / strides[k]) % axes[k].n as usize) as f64 * axes[k].spacing();
        let eps = |k: usize| 1e-9 * axes[k].spacing();
        self.in_attitude_box(grid, i)
            && self.envelope.iter().all(|&(k, lo, hi)| x(k) >= lo - eps(k) && x(k) <= hi + eps(k))
    }

    /// Whether grid node `i` lies in the [`Tracking::internal`] box alone (the envelope not
    /// applied).
    pub fn in_attitude_box(&self, grid: &crate::grid::Grid, i: usize) -> bool {
        let (axes, strides) = (grid.axes(), grid.strides());
        let x = |k: usize| axes[k].lo + ((i / strides[k]) % axes[k].n as usize) as f64 * axes[k].spacing();
        self.internal.iter().all(|&(k, b)| x(k).abs() <= b)
    }

    /// The part of the grid whose change the convergence test of a tracking solve measures:
    /// nodes in the internal box whose value at the window's start is at most
    /// [`CONVERGE_REGION_FACTOR`] times the current `V(0)`. The bound reads only the set
    /// `V <= V(0)` (and the tracker the gradient just above it); V never decreases in a
    /// max-over-time solve (the exact value; the scheme follows it up to its error), so no node
    /// above the cap can fall into that set later. Far from
    /// it, along the grid's edges, the extrapolated values keep creeping for long after the
    /// bound has settled (measured on the quadrotor's chains: the edge moved 0.05-0.13 per
    /// second at V ~ 13 while the set V <= 1 moved under 0.01). `None` (measure every node)
    /// when `V(0)` is not finite, so a divergence is still seen.
    pub fn converge_cap(&self, grid: &crate::grid::Grid, v: &[f32]) -> Option<f32> {
        let v0 = origin_value(grid, self, v);
        v0.is_finite().then_some((CONVERGE_REGION_FACTOR * v0) as f32)
    }
    /// One line naming the model pair, for the table's notes.
    pub fn describe(&self) -> String {
        let params: Vec<String> = self.tracker_params.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let sub = self.subsystem.as_ref().map_or_else(String::new, |s| format!(" subsystem {s}"));
        let planner = match self.planner_turn_rate {
            Some(w) => format!("dubins(speed={}, max_turn_rate={w})", self.planner_max_speed[0]),
            None => format!("point(max_speed={:?})", self.planner_max_speed),
        };
        let frame = if self.planner_turn_rate.is_some() { " in the planner's frame" } else { "" };
        format!(
            "tracking: tracker {}({}){sub} vs planner {planner}, disturbance {:?}; relative model {}, tracker - planner{frame} in position axes {:?}, error {:?}",
            self.tracker,
            params.join(", "),
            self.disturbance,
            self.relative.name(),
            self.position_axes,
            self.error
        )
    }
}

/// A tracking solve's convergence test measures the region its bound reads:
/// [`Tracking::converge_cap`] within [`Tracking::in_internal_box`].
impl crate::solver::ConvergeRegion for Tracking {
    fn cap(&self, grid: &crate::grid::Grid, v: &[f32]) -> Option<f32> {
        self.converge_cap(grid, v)
    }
    fn counts(&self, grid: &crate::grid::Grid, i: usize) -> bool {
        self.in_internal_box(grid, i)
    }
}

/// The error function l as a shape: a ball of radius 0 at the origin of the position axes
/// (Euclidean distance), or the intersection of the half-spaces `±r_i <= 0` (signed distance
/// `max_i |r_i|`); intersected with the scaled half-spaces of the envelope, if any.
pub fn error_shape(t: &Tracking, ndim: usize) -> crate::Shape {
    use crate::Shape;
    let axes = &t.position_axes;
    let error = match t.error {
        crate::spec::ErrorNorm::Euclidean => {
            Shape::Ball { axes: axes.clone(), center: vec![0.0; axes.len()], radius: 0.0 }
        }
        crate::spec::ErrorNorm::MaxAxis => Shape::Intersection(
            axes.iter()
                .flat_map(|&k| {
                    [1.0, -1.0].map(|s| Shape::HalfSpace {
                        normal: (0..ndim).map(|i| if i == k { s } else { 0.0 }).collect(),
                        offset: 0.0,
                    })
                })
                .collect(),
        ),
    };
    if t.envelope.is_empty() {
        return error;
    }
    // l = max(error, w (x_k - hi), w (lo - x_k)): the half-spaces' signed distances, scaled.
    let side = |k: usize, s: f64, offset: f64| Shape::HalfSpace {
        normal: (0..ndim).map(|i| if i == k { s * ENVELOPE_WEIGHT } else { 0.0 }).collect(),
        offset: offset * ENVELOPE_WEIGHT,
    };
    let mut all = vec![error];
    for &(k, lo, hi) in &t.envelope {
        all.push(side(k, 1.0, hi));
        all.push(side(k, -1.0, -lo));
    }
    Shape::Intersection(all)
}

/// What the converged value gives: the bound and the facts behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    /// The tracking-error bound `min V` (position units).
    pub teb: f64,
    /// Per position axis, the bound on `|r_i|`: `teb` itself for one table (see [`bound`]).
    pub per_axis: Vec<(String, f64)>,
    /// `V` at the relative state zero (position, and velocities where the state has them; a
    /// 5D car's speed at the planner's, [`Tracking::origin`]), maximized over headings: the
    /// bound for a tracker that starts at rest with the planner, exactly at it.
    pub value_at_origin: f64,
    /// τ at which the convergence test passed.
    pub converged_at: f64,
    /// The change the convergence test saw over its last window.
    pub residual: f64,
    /// Fewest cells between the set `V <= value_at_origin` and a non-periodic boundary.
    pub clearance_cells: usize,
    /// Whether `min V` equals `l` at the node where it is reached: the discrete game says the
    /// tracker can hold the error at that node's distance for ever. Every semi-Lagrangian table
    /// measured with this signature failed its own closed loop (docs/fastrack.md); local-LF
    /// tables are not marked by it.
    pub min_at_l: bool,
}

impl Bound {
    /// The scalars written into the table, with the names `inspect` shows.
    pub fn scalars(&self) -> Vec<(String, f64)> {
        let mut v = vec![("teb".to_string(), self.teb)];
        v.extend(self.per_axis.iter().map(|(n, b)| (format!("teb_{n}"), *b)));
        v.push(("value_at_origin".into(), self.value_at_origin));
        v.push(("converged_at".into(), self.converged_at));
        v.push(("residual".into(), self.residual));
        v.push(("clearance_cells".into(), self.clearance_cells as f64));
        v
    }
}

/// Why a tracking solve gives no bound.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// The value kept changing up to the horizon.
    #[error(
        "no tracking-error bound: V did not settle within the horizon ({horizon} s, status {status}; there \
         min V is {min_value:.4} and V(0) {value_at_origin:.4}); either no level of V is invariant (the \
         planner plus disturbance is faster than the tracker can follow: V grows without limit) or it \
         converges more slowly than `solve.converge_tol` allows (raise `solve.horizon`)"
    )]
    NotConverged {
        /// The horizon solved to.
        horizon: f64,
        /// How the solve ended.
        status: &'static str,
        /// min V (inside the internal box) at the horizon: when the planner outruns the
        /// tracker, at least the rate it outruns by times the horizon.
        min_value: f64,
        /// V at r = 0 at the horizon.
        value_at_origin: f64,
    },
    /// A level set the bound relies on comes too close to the grid's edge.
    #[error(
        "no tracking-error bound: the set V <= {level:.4} (the bound from r = 0) reaches within {cells} \
         cells of the {side} end of axis {axis} ({name}); there the boundary condition, not the \
         dynamics, sets the value. Enlarge grid.lo/grid.hi along that axis (at least {MIN_CLEARANCE_CELLS} \
         cells of clearance are needed)"
    )]
    Clipped {
        /// The level whose set is too large.
        level: f64,
        /// Axis index.
        axis: usize,
        /// Axis name.
        name: String,
        /// `lower` or `upper`.
        side: &'static str,
        /// Cells of clearance found.
        cells: usize,
    },
    /// The value holds NaN or infinities.
    #[error("no tracking-error bound: the value is not finite everywhere (the solve diverged)")]
    NotFinite,
}

/// A warning for a semi-Lagrangian bound whose minimum sits at `l` ([`Bound::min_at_l`]), for
/// the table's notes and the solve's output; `None` otherwise.
pub fn pinned_warning(job: &Job<'_>, b: &Bound) -> Option<String> {
    (b.min_at_l && job.settings.scheme == crate::solver::Scheme::SemiLagrangian).then(|| {
        format!(
            "warning: min V = {:.4} equals l at its node: semi-Lagrangian tables with this signature failed \
             their own closed loop in every case measured (docs/fastrack.md); check this one with \
             `reachtab simulate fastrack` before trusting its bound",
            b.teb
        )
    })
}

/// The bound from a tracking job's solution, or why there is none.
pub fn bound(job: &Job<'_>, tracking: &Tracking, solution: &Solution) -> Result<Bound, BoundError> {
    let v = solution.values();
    if solution.status == crate::SolveStatus::Diverged || v.iter().any(|x| !x.is_finite()) {
        return Err(BoundError::NotFinite);
    }
    let grid = job.grid;
    // Nodes inside the internal box (all nodes when there is none).
    let inside = |i: usize| tracking.in_internal_box(grid, i);
    let (argmin, min) = v
        .iter()
        .enumerate()
        .filter(|(i, _)| inside(*i))
        .fold((usize::MAX, f32::INFINITY), |m, (i, &x)| if x < m.1 { (i, x) } else { m });
    let teb = min as f64;
    let value_at_origin = origin_value(grid, tracking, v);
    let Some((converged_at, residual)) = solution.converged else {
        return Err(BoundError::NotConverged {
            horizon: job.settings.horizon,
            status: solution.status.name(),
            min_value: teb,
            value_at_origin,
        });
    };
    let axes = grid.axes();
    let strides = grid.strides();
    if !teb.is_finite() {
        return Err(BoundError::NotFinite);
    }
    let names = job.model.map(|m| m.id.state_names()).unwrap_or(&[]);
    let name = |a: usize| names.get(a).map_or_else(|| format!("x{a}"), |s| s.to_string());

    // Clearance of {V <= value_at_origin} from every non-periodic boundary (the internal
    // axes: validated to hold their box with room to spare). Nodes outside an envelope count
    // here: V <= c lets the state leave it by c / ENVELOPE_WEIGHT, which must still be clear.
    let level = value_at_origin as f32;
    let mut lo_idx = vec![usize::MAX; axes.len()];
    let mut hi_idx = vec![0usize; axes.len()];
    for (i, &x) in v.iter().enumerate() {
        if x <= level && tracking.in_attitude_box(grid, i) {
            for (k, ax) in axes.iter().enumerate() {
                let j = (i / strides[k]) % ax.n as usize;
                lo_idx[k] = lo_idx[k].min(j);
                hi_idx[k] = hi_idx[k].max(j);
            }
        }
    }
    let mut clearance = usize::MAX;
    for (k, ax) in axes.iter().enumerate() {
        if ax.periodic || tracking.internal.iter().any(|&(a, _)| a == k) {
            continue;
        }
        let (below, above) = (lo_idx[k], ax.n as usize - 1 - hi_idx[k]);
        let (cells, side) = if below <= above { (below, "lower") } else { (above, "upper") };
        if cells < MIN_CLEARANCE_CELLS {
            return Err(BoundError::Clipped { level: value_at_origin, axis: k, name: name(k), side, cells });
        }
        clearance = clearance.min(cells);
    }

    // The bound per position axis. |r_i| <= l <= V, so teb bounds every axis; a tighter
    // per-axis bound would be the extent of the TEB set, but on a grid that set is not
    // resolved: the numerical V along the trajectories from the minimum sits above the
    // minimum (the viscosity at a kink, docs/fastrack.md), so a thin band {V <= teb + tol}
    // holds only the nodes next to the minimizer and its extent can fall far below what the
    // trajectories visit (measured: 0.23 m against teb 0.61 m for a double integrator). Only
    // decomposition gives honest tighter per-axis bounds (each subsystem's own teb).
    let per_axis = tracking.axis_names.iter().map(|n| (n.clone(), teb)).collect();
    // l at the minimizing node, as the initial value tabulates it.
    let mut x = vec![0.0; grid.ndim()];
    grid.coords(argmin, &mut x);
    let l_min = job.target.signed_distance(&x, &grid.periods()) as f32;
    let min_at_l = min <= l_min;
    Ok(Bound { teb, per_axis, value_at_origin, converged_at, residual, clearance_cells: clearance, min_at_l })
}

/// The box the attitude `(θ, ω)` of a near-hover quadrotor chain stays in from rest under
/// `|S| <= s_max`: `θ' = -d1 θ + ω`, `ω' = -d0 θ + n0 S` is linear, so from rest
/// `|θ(t)| <= n0 s_max ∫|h_θ|` and `|ω(t)| <= n0 s_max ∫|h_ω|`, with `h` the responses to a
/// unit impulse on `ω'` (the worst input is bang-bang with the sign of `h(t - s)`). Real poles:
/// in closed form; complex ones: integrated numerically (RK4, step <= 1 ms, to 40 time
/// constants). Padded by 1%. `None` for an unstable loop (`d0 <= 0` or `d1 <= 0`) or one too
/// slow to integrate (more than 1e7 steps).
pub fn attitude_box(d0: f64, d1: f64, n0: f64, s_max: f64) -> Option<(f64, f64)> {
    if !(d0 > 0.0 && d1 > 0.0 && d0.is_finite() && d1.is_finite()) {
        return None;
    }
    if d1 * d1 >= 4.0 * d0 {
        // Real poles p1, p2 > 0 with p1 + p2 = d1: h_θ = (e^-p1t - e^-p2t) / (p2 - p1) and
        // h_ω = (p2 e^-p1t - p1 e^-p2t) / (p2 - p1) are positive, so their L1 norms are their
        // DC gains 1/d0 and d1/d0 (exact; the same limits at a double pole).
        return Some((1.01 * n0 * s_max / d0, 1.01 * n0 * s_max * d1 / d0));
    }
    let f = |x: [f64; 2]| [-d1 * x[0] + x[1], -d0 * x[0]];
    // Complex poles: decay rate d1/2, frequency sqrt(d0 - d1^2/4).
    let slow = d1 / 2.0;
    let h = 1e-3_f64.min(0.05 / d0.sqrt());
    let steps = (40.0 / slow) / h;
    if steps.is_nan() || steps > 1e7 {
        return None;
    }
    let (mut x, mut l1) = ([0.0, 1.0], [0.0f64, 0.0f64]);
    for _ in 0..steps.ceil() as usize {
        let a = f(x);
        let b = f([x[0] + 0.5 * h * a[0], x[1] + 0.5 * h * a[1]]);
        let c = f([x[0] + 0.5 * h * b[0], x[1] + 0.5 * h * b[1]]);
        let d = f([x[0] + h * c[0], x[1] + h * c[1]]);
        let next = [
            x[0] + h / 6.0 * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0]),
            x[1] + h / 6.0 * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1]),
        ];
        // Trapezoid on |h|.
        l1[0] += 0.5 * h * (x[0].abs() + next[0].abs());
        l1[1] += 0.5 * h * (x[1].abs() + next[1].abs());
        x = next;
    }
    Some((1.01 * n0 * s_max * l1[0], 1.01 * n0 * s_max * l1[1]))
}

/// `V` at the relative state zero (or the axis's [`Tracking::origin`] value), multilinear in
/// the axes interpolated there, maximized over the nodes of periodic axes and axes that do not
/// contain it.
pub fn origin_value(grid: &crate::grid::Grid, tracking: &Tracking, v: &[f32]) -> f64 {
    let axes = grid.axes();
    let strides = grid.strides();
    let spacing = grid.spacing();
    // Zero relative position, and zero along every other non-periodic axis that contains 0
    // (a point-mass tracker's velocity: at rest at the planner); the maximum over periodic
    // axes (a heading: any) and axes without 0. Cell and weight of 0 along each interpolated
    // axis (validation keeps 0 inside the position axes).
    let rest = |k: usize| tracking.origin.iter().find(|(a, _)| *a == k).map_or(0.0, |(_, x)| *x);
    let at_zero: Vec<usize> = (0..axes.len())
        .filter(|&k| {
            tracking.position_axes.contains(&k) || (!axes[k].periodic && axes[k].lo <= rest(k) && axes[k].hi >= rest(k))
        })
        .collect();
    let cells: Vec<(usize, usize, f64)> = at_zero
        .iter()
        .map(|&k| {
            let s = (rest(k) - axes[k].lo) / spacing[k];
            let j = (s.floor() as usize).min(axes[k].n as usize - 2);
            (k, j, s - j as f64)
        })
        .collect();
    let others: Vec<usize> = (0..axes.len()).filter(|k| !at_zero.contains(k)).collect();
    let count: usize = others.iter().map(|&k| axes[k].n as usize).product();
    let mut best = f64::NEG_INFINITY;
    for mut o in 0..count {
        let mut base = 0usize;
        for &k in others.iter().rev() {
            let n = axes[k].n as usize;
            base += (o % n) * strides[k];
            o /= n;
        }
        let mut sum = 0.0;
        for corner in 0..1usize << cells.len() {
            let (mut idx, mut w) = (base, 1.0);
            for (b, &(k, j, t)) in cells.iter().enumerate() {
                let up = corner >> b & 1 == 1;
                idx += (j + usize::from(up)) * strides[k];
                w *= if up { t } else { 1.0 - t };
            }
            sum += w * f64::from(v[idx]);
        }
        best = best.max(sum);
    }
    best
}
