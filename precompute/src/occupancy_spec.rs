//! Occupancy specs (`[occupancy]`, Althoff & Dolan) and their tables (format kind 5).
//!
//! A spec names a reference maneuver (an evasive swerve or a straight braking), the vehicle,
//! its initial set and sensor noise. `solve` computes the closed loop's reachable sets step
//! by step ([`crate::reach::ClosedLoop`]), one time interval per reference sample, and turns
//! each interval's sets into the road area the body may occupy
//! ([`crate::reach::occupancy::occupancy_polygon_of`]). A step whose linearization error
//! cannot be bounded stops the solve with [`OccupancyError::Diverged`]: no table is written.
//!
//! **The reference.** Both maneuvers start at the origin heading along `+x` at `speed`.
//!
//! - `"evasive"`: the swerve `y(t) = (d/2)(1 - cos(π t / T₁))` to the lateral offset `d`
//!   (`offset`, towards `+y` for `side = "left"`, `-y` for `"right"`) with peak lateral
//!   acceleration `lateral`, so `T₁ = π √(d / (2 lateral))`, braking at `brake` meanwhile;
//!   then back, `y(t) = d - (d/2)(1 - cos(π (t - T₁) / T₂))` over `T₂ = return_time` at
//!   constant speed, then straight on. The paper's maneuver brakes at 0.2 g while swerving at
//!   0.8 g into the oncoming lane.
//! - `"brake"`: straight on, braking at `brake` for the whole `duration`.
//!
//! The longitudinal motion `x(t)` has speed `u(t)`; the samples are
//! `w = (x, y, atan2(y', u), (y'' u - y' u') / (u² + y'²), hypot(u, y'))` at `t_k = k r`,
//! each held over `[t_k, t_{k+1}]`. The single-track model divides by the speed, so every
//! reference speed must stay at or above [`MIN_SPEED`].

use crate::reach::interval::Interval;
use crate::reach::nonlinear::{NonlinearError, Settings, Step};
use crate::reach::occupancy::occupancy_polygon_of;
use crate::reach::vehicle::{NOISE, REFERENCE, STATES, Vehicle};
use crate::reach::{ClosedLoop, Zonotope};
use crate::spec::{Ctx, SpecError, SpecFile};
use crate::table::SOLVER;
use reachtab_tables::{
    Axis, METADATA_VERSION, Metadata, SectionKind, SolveStatus, TableBuilder, TableKind, WriteError,
};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Standard gravity (m/s²), for specs that think in g.
pub const G: f64 = 9.80665;
/// Lowest reference speed a maneuver may reach (m/s): the model's `1/v` and `1/v²` terms make
/// the linearization error explode near standstill.
pub const MIN_SPEED: f64 = 2.0;
/// Support directions of each occupancy polygon (its vertex count before the hull).
pub const DIRECTIONS: usize = 32;
/// Most steps of one maneuver.
pub const MAX_STEPS: usize = 100_000;
/// Number of model parameters stored with the table: vehicle (13), initial set (12), noise
/// (5), step (1).
pub const PARAMS: usize = 31;

/// `[occupancy]`: the maneuver, the vehicle, the uncertainty and the numerical settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OccupancySpec {
    /// `"evasive"` or `"brake"`.
    pub maneuver: String,
    /// Evasive only: `"left"` (`+y`, default) or `"right"`.
    pub side: Option<String>,
    /// Initial reference speed (m/s).
    pub speed: f64,
    /// Length of the maneuver (s).
    pub duration: f64,
    /// Reference sample period `r` (s, default 0.01): one table interval per sample.
    #[serde(default = "default_step")]
    pub step: f64,
    /// Deceleration (m/s², >= 0): during the swerve, or throughout for `"brake"` (default 0.2 g).
    #[serde(default = "default_brake")]
    pub brake: f64,
    /// Evasive only: peak lateral acceleration of the swerve (m/s², default 0.8 g).
    pub lateral: Option<f64>,
    /// Evasive only: lateral offset of the swerve (m, default 3.5, one lane).
    pub offset: Option<f64>,
    /// Evasive only: duration of the way back (s, default 2).
    pub return_time: Option<f64>,
    /// Lower corner of the initial set `(β, ψ, ψ', v, s_x, s_y)` (rad, rad, rad/s, m/s, m, m).
    pub initial_lo: [f64; STATES],
    /// Upper corner of the initial set.
    pub initial_hi: [f64; STATES],
    /// Half-widths of the sensor noise `(u_x, u_y, u_ψ, u_ψ', u_v)` (m, m, rad, rad/s, m/s).
    pub noise: [f64; NOISE],
    /// The vehicle and its controller (default: the paper's Table I).
    pub vehicle: Option<Vehicle>,
    /// Numerical settings.
    #[serde(default)]
    pub reach: ReachSpec,
    /// The traffic scene `reachtab simulate occupancy` judges the maneuver in.
    pub scenario: Option<ScenarioSpec>,
}

fn default_step() -> f64 {
    0.01
}
fn default_brake() -> f64 {
    0.2 * G
}

/// `[occupancy.reach]`: the set computation's settings (defaults: [`Settings::default`]).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachSpec {
    /// Zonotope order kept after each step.
    pub order: Option<usize>,
    /// Tries of the remainder's bound per step.
    pub max_tries: Option<usize>,
    /// Box in the linearization's eigenbasis when reducing.
    pub eigen_frame: Option<bool>,
}

/// `[occupancy.scenario]`: the road and one oncoming car (the paper's scene by default).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// The road's lateral extent `[y_min, y_max]` (m).
    pub road: [f64; 2],
    /// The oncoming car's lane `[y_min, y_max]` (m); it may use all of it.
    pub oncoming_lane: [f64; 2],
    /// Its initial position along the road (m).
    pub oncoming_position: [f64; 2],
    /// Its initial speed (m/s, towards `-x`).
    pub oncoming_speed: [f64; 2],
    /// Its top speed (m/s).
    pub oncoming_speed_max: f64,
    /// Its acceleration bound, braking and accelerating (m/s²).
    pub oncoming_accel: f64,
    /// Its length (m).
    pub oncoming_length: f64,
}

impl ScenarioSpec {
    /// The paper's scene: road `[-1.75, 5.25]`, the oncoming car in `[1.75, 5.25]` at
    /// `[110, 120]` m with `[13, 15]` m/s, at most 20 % above the 15 m/s limit, 0.7 g.
    pub fn paper() -> Self {
        Self {
            road: [-1.75, 5.25],
            oncoming_lane: [1.75, 5.25],
            oncoming_position: [110.0, 120.0],
            oncoming_speed: [13.0, 15.0],
            oncoming_speed_max: 18.0,
            oncoming_accel: 0.7 * G,
            oncoming_length: 4.5,
        }
    }

    /// The scene mirrored across `y = 0` (for a swerve to the right).
    pub fn mirrored(&self) -> Self {
        let m = |[a, b]: [f64; 2]| [-b, -a];
        Self { road: m(self.road), oncoming_lane: m(self.oncoming_lane), ..*self }
    }
}

/// The reference maneuver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// Swerve by `offset` (signed: `+` left) at peak lateral acceleration `lateral` while
    /// braking at `brake`, back over `return_time`, then straight on.
    Evasive {
        /// Initial speed (m/s).
        speed: f64,
        /// Deceleration during the swerve (m/s²).
        brake: f64,
        /// Peak lateral acceleration of the swerve (m/s²).
        lateral: f64,
        /// Signed lateral offset (m).
        offset: f64,
        /// Duration of the way back (s).
        return_time: f64,
    },
    /// Straight on, braking at `brake`.
    Brake {
        /// Initial speed (m/s).
        speed: f64,
        /// Deceleration (m/s²).
        brake: f64,
    },
}

impl Reference {
    /// Duration of the swerve `T₁` (0 for braking).
    pub fn swerve_time(&self) -> f64 {
        match *self {
            Self::Evasive { lateral, offset, .. } => core::f64::consts::PI * (offset.abs() / (2.0 * lateral)).sqrt(),
            Self::Brake { .. } => 0.0,
        }
    }

    /// Longitudinal position, speed and acceleration at `t`.
    fn longitudinal(&self, t: f64) -> (f64, f64, f64) {
        let (v0, a, tb) = match *self {
            Self::Evasive { speed, brake, .. } => (speed, brake, self.swerve_time()),
            Self::Brake { speed, brake } => (speed, brake, f64::INFINITY),
        };
        if t <= tb {
            (v0 * t - 0.5 * a * t * t, v0 - a * t, -a)
        } else {
            let (x1, v1) = (v0 * tb - 0.5 * a * tb * tb, v0 - a * tb);
            (x1 + v1 * (t - tb), v1, 0.0)
        }
    }

    /// Lateral position and its first two derivatives at `t`.
    fn lateral(&self, t: f64) -> (f64, f64, f64) {
        use core::f64::consts::PI;
        let Self::Evasive { offset: d, return_time: t2, .. } = *self else {
            return (0.0, 0.0, 0.0);
        };
        let t1 = self.swerve_time();
        let half = 0.5 * d;
        if t < t1 {
            let w = PI / t1;
            (half * (1.0 - (w * t).cos()), half * w * (w * t).sin(), half * w * w * (w * t).cos())
        } else if t < t1 + t2 {
            let w = PI / t2;
            let s = t - t1;
            (d - half * (1.0 - (w * s).cos()), -half * w * (w * s).sin(), -half * w * w * (w * s).cos())
        } else {
            (0.0, 0.0, 0.0)
        }
    }

    /// The reference `(s_x,d, s_y,d, ψ_d, ψ'_d, v_d)` at `t`.
    pub fn at(&self, t: f64) -> [f64; REFERENCE] {
        let (x, u, du) = self.longitudinal(t);
        let (y, dy, ddy) = self.lateral(t);
        let speed2 = u * u + dy * dy;
        [x, y, dy.atan2(u), (ddy * u - dy * du) / speed2, speed2.sqrt()]
    }
}

/// A validated occupancy spec.
#[derive(Debug, Clone)]
pub struct OccupancyProblem {
    /// The spec's name (default output `<name>.rtab`).
    pub name: String,
    /// One line for people.
    pub description: Option<String>,
    /// The reference maneuver.
    pub reference: Reference,
    /// Reference sample period (s).
    pub step: f64,
    /// Number of steps (intervals).
    pub steps: usize,
    /// The vehicle.
    pub vehicle: Vehicle,
    /// The initial set's corners.
    pub initial: [[f64; STATES]; 2],
    /// Noise half-widths.
    pub noise: [f64; NOISE],
    /// Set computation settings.
    pub settings: Settings,
    /// The scene the maneuver is judged in.
    pub scenario: ScenarioSpec,
    /// The spec's text, for the metadata.
    pub spec_text: String,
    /// Where it was read from.
    pub spec_path: Option<PathBuf>,
}

impl OccupancyProblem {
    /// Reads and validates a spec file.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let text = crate::spec::read(path)?;
        Self::from_str(&text, Some(path))
    }

    /// Validates spec text.
    pub fn from_str(text: &str, path: Option<&Path>) -> Result<Self, SpecError> {
        Self::from_spec(&crate::spec::parse(text, path)?, &Ctx { text, path })
    }

    /// Validates a parsed spec: `[occupancy]` and no table of another kind of spec.
    pub(crate) fn from_spec(f: &SpecFile, cx: &Ctx<'_>) -> Result<Self, SpecError> {
        let err = |key: &str, message: String| cx.err(key, message);
        for key in [
            "grid",
            "model",
            "game",
            "target",
            "obstacle",
            "tracking",
            "solve",
            "intersection",
            "estimator",
            "check",
            "safe_distance",
        ] {
            if cx.has(key) {
                return Err(err(key, format!("an occupancy spec ([occupancy]) takes no [{key}]")));
            }
        }
        let Some(s) = &f.occupancy else {
            return Err(err("occupancy", "missing [occupancy]".into()));
        };
        let positive = |key: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(v)
            } else {
                Err(err(&format!("occupancy.{key}"), format!("{v}: need 0 < {key} <= {max}")))
            }
        };
        let speed = positive("speed", s.speed, 100.0)?;
        let step = positive("step", s.step, 0.1)?;
        let duration = positive("duration", s.duration, 600.0)?;
        let steps = (duration / step).round();
        if (steps * step - duration).abs() > 1e-9 * duration || steps < 1.0 || steps > MAX_STEPS as f64 {
            return Err(err(
                "occupancy.duration",
                format!("{duration} s: need a whole number (1 to {MAX_STEPS}) of steps of {step} s"),
            ));
        }
        let steps = steps as usize;
        if !(s.brake.is_finite() && (0.0..=3.0 * G).contains(&s.brake)) {
            return Err(err("occupancy.brake", format!("{}: need 0 <= brake <= 3 g (m/s²)", s.brake)));
        }
        let reference = match s.maneuver.as_str() {
            "evasive" => {
                let sign = match s.side.as_deref().unwrap_or("left") {
                    "left" => 1.0,
                    "right" => -1.0,
                    other => return Err(err("occupancy.side", format!("`{other}`: expected \"left\" or \"right\""))),
                };
                let lateral = positive("lateral", s.lateral.unwrap_or(0.8 * G), 3.0 * G)?;
                let offset = positive("offset", s.offset.unwrap_or(3.5), 20.0)?;
                let return_time = positive("return_time", s.return_time.unwrap_or(2.0), 600.0)?;
                Reference::Evasive { speed, brake: s.brake, lateral, offset: sign * offset, return_time }
            }
            "brake" => {
                for key in ["side", "lateral", "offset", "return_time"] {
                    if cx.has(&format!("occupancy.{key}")) {
                        return Err(err(&format!("occupancy.{key}"), "only an evasive maneuver has it".into()));
                    }
                }
                Reference::Brake { speed, brake: s.brake }
            }
            other => return Err(err("occupancy.maneuver", format!("`{other}`: expected \"evasive\" or \"brake\""))),
        };
        // The lowest reference speed is at the end of the braking (it is linear in t).
        let t_brake = match reference {
            Reference::Evasive { .. } => reference.swerve_time().min(duration),
            Reference::Brake { .. } => duration,
        };
        let v_end = speed - s.brake * t_brake;
        if v_end < MIN_SPEED {
            return Err(err(
                "occupancy.brake",
                format!(
                    "the reference speed falls to {v_end:.2} m/s at t = {t_brake:.2} s; the single-track model \
                     needs at least {MIN_SPEED} m/s: brake less or end the maneuver sooner"
                ),
            ));
        }
        let vehicle = s.vehicle.unwrap_or_else(Vehicle::paper);
        vehicle.check().map_err(|p| err("occupancy.vehicle", format!("`{p}` must be finite and positive")))?;
        let (lo, hi) = (s.initial_lo, s.initial_hi);
        for i in 0..STATES {
            if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]) {
                return Err(err(
                    &format!("occupancy.initial_hi[{i}]"),
                    format!("need finite initial_lo[{i}] <= initial_hi[{i}], got {} and {}", lo[i], hi[i]),
                ));
            }
        }
        if lo[3] < MIN_SPEED {
            return Err(err(
                "occupancy.initial_lo[3]",
                format!("{}: the speed must be at least {MIN_SPEED} m/s", lo[3]),
            ));
        }
        for (i, n) in s.noise.iter().enumerate() {
            if !(n.is_finite() && *n >= 0.0) {
                return Err(err(&format!("occupancy.noise[{i}]"), format!("{n}: a half-width is finite and >= 0")));
            }
        }
        let mut settings = Settings::default();
        if let Some(o) = s.reach.order {
            if !(1..=1000).contains(&o) {
                return Err(err("occupancy.reach.order", format!("{o}: 1 to 1000")));
            }
            settings.order = o;
        }
        if let Some(t) = s.reach.max_tries {
            if !(1..=100).contains(&t) {
                return Err(err("occupancy.reach.max_tries", format!("{t}: 1 to 100")));
            }
            settings.max_tries = t;
        }
        if let Some(e) = s.reach.eigen_frame {
            settings.eigen_frame = e;
        }
        let scenario = match (s.scenario, reference) {
            (Some(sc), _) => sc,
            (None, Reference::Evasive { offset, .. }) if offset < 0.0 => ScenarioSpec::paper().mirrored(),
            (None, _) => ScenarioSpec::paper(),
        };
        check_scenario(&scenario).map_err(|(k, why)| err(&format!("occupancy.scenario.{k}"), why.into()))?;
        let name = f
            .name
            .clone()
            .or_else(|| cx.path.and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "occupancy".into());
        Ok(Self {
            name,
            description: f.description.clone(),
            reference,
            step,
            steps,
            vehicle,
            initial: [lo, hi],
            noise: s.noise,
            settings,
            scenario,
            spec_text: cx.text.to_string(),
            spec_path: cx.path.map(Path::to_path_buf),
        })
    }

    /// The reference sample held over step `k`.
    pub fn reference_at(&self, k: usize) -> [f64; REFERENCE] {
        self.reference.at(k as f64 * self.step)
    }

    /// The maneuver's length (s).
    pub fn duration(&self) -> f64 {
        self.steps as f64 * self.step
    }

    /// The model parameters stored with the table ([`PARAMS`] numbers, `docs/FORMAT.md`).
    pub fn params(&self) -> Vec<f64> {
        let v = &self.vehicle;
        let mut p = vec![v.m, v.iz, v.cf, v.cr, v.lf, v.lr];
        p.extend(v.k);
        p.extend([v.length, v.width]);
        p.extend(self.initial[0]);
        p.extend(self.initial[1]);
        p.extend(self.noise);
        p.push(self.step);
        p
    }
}

fn check_scenario(s: &ScenarioSpec) -> Result<(), (&'static str, &'static str)> {
    let ordered = |[a, b]: [f64; 2]| a.is_finite() && b.is_finite() && a < b;
    if !ordered(s.road) {
        return Err(("road", "need finite road[0] < road[1]"));
    }
    if !ordered(s.oncoming_lane) {
        return Err(("oncoming_lane", "need finite oncoming_lane[0] < oncoming_lane[1]"));
    }
    if !(s.oncoming_position.iter().all(|x| x.is_finite()) && s.oncoming_position[0] <= s.oncoming_position[1]) {
        return Err(("oncoming_position", "need finite oncoming_position[0] <= oncoming_position[1]"));
    }
    let [v0, v1] = s.oncoming_speed;
    if !(v0.is_finite() && v1.is_finite() && 0.0 <= v0 && v0 <= v1 && v1 <= s.oncoming_speed_max) {
        return Err(("oncoming_speed", "need 0 <= oncoming_speed[0] <= oncoming_speed[1] <= oncoming_speed_max"));
    }
    if !(s.oncoming_speed_max.is_finite() && s.oncoming_speed_max <= 1e3) {
        return Err(("oncoming_speed_max", "need a finite top speed up to 1000 m/s"));
    }
    if !(s.oncoming_accel.is_finite() && (0.0..=1e3).contains(&s.oncoming_accel)) {
        return Err(("oncoming_accel", "need 0 <= oncoming_accel <= 1000 (m/s²)"));
    }
    if !(s.oncoming_length.is_finite() && s.oncoming_length > 0.0 && s.oncoming_length <= 100.0) {
        return Err(("oncoming_length", "need 0 < oncoming_length <= 100 (m)"));
    }
    Ok(())
}

/// Why an occupancy solve stopped.
#[derive(Debug, thiserror::Error)]
pub enum OccupancyError {
    /// A step's linearization error could not be bounded.
    #[error("{0}")]
    Diverged(#[from] NonlinearError),
    /// A set could not be turned into a polygon.
    #[error("interval {interval}: {why}")]
    Polygon {
        /// The interval.
        interval: usize,
        /// What failed.
        why: String,
    },
    /// The closed loop's parameters were refused.
    #[error("{0}")]
    Setup(String),
}

/// What `solve` computed for an occupancy spec.
#[derive(Debug, Clone)]
pub struct OccupancySolution {
    /// Each interval's occupancy polygon (counter-clockwise, `f32`).
    pub polygons: Vec<Vec<[f32; 2]>>,
    /// One zonotope per interval holding every state during it (the parts' convex hull,
    /// reduced on the axes to the settings' order or [`STORED_ORDER`], the lower).
    pub zonotopes: Vec<Zonotope>,
    /// The reference samples, one per interval.
    pub reference: Vec<[f64; REFERENCE]>,
    /// Each interval's confirmed remainder bound.
    pub remainders: Vec<[Interval; STATES]>,
    /// Tries of the remainder bound per step (the most).
    pub max_tries: usize,
    /// Seconds.
    pub wall_time_s: f64,
}

/// The highest order of the stored zonotopes: a table of 400 intervals then holds at most
/// about 50 000 generators (2.4 MB), whatever order the sets are computed at.
pub const STORED_ORDER: usize = 20;

/// Computes the sets and polygons, interval by interval (one thread; `progress` is called
/// after each step with the number done).
pub fn solve(p: &OccupancyProblem, mut progress: impl FnMut(usize)) -> Result<OccupancySolution, OccupancyError> {
    let start = Instant::now();
    let noise = p.noise.map(Interval::symmetric);
    let cl = ClosedLoop::new(p.vehicle, noise, p.step, p.settings).map_err(OccupancyError::Setup)?;
    let sides: Vec<Interval> = (0..STATES).map(|i| Interval { lo: p.initial[0][i], hi: p.initial[1][i] }).collect();
    let mut z = Zonotope::from_intervals(&sides).map_err(|e| OccupancyError::Setup(e.to_string()))?;
    let mut guess = [Interval::point(0.0); STATES];
    let mut sol = OccupancySolution {
        polygons: Vec::with_capacity(p.steps),
        zonotopes: Vec::with_capacity(p.steps),
        reference: Vec::with_capacity(p.steps),
        remainders: Vec::with_capacity(p.steps),
        max_tries: 0,
        wall_time_s: 0.0,
    };
    for k in 0..p.steps {
        let w = p.reference_at(k);
        let s: Step = cl.step(k, &z, &w, &guess)?;
        let polygon = occupancy_polygon_of(&s.intervals, &p.vehicle, DIRECTIONS)
            .map_err(|e| OccupancyError::Polygon { interval: k, why: e.to_string() })?;
        if polygon.len() < 3 {
            return Err(OccupancyError::Polygon { interval: k, why: "the polygon is degenerate".into() });
        }
        let mut hull = s.intervals[0].clone();
        for part in &s.intervals[1..] {
            hull =
                hull.hull_enclosure(part).map_err(|e| OccupancyError::Polygon { interval: k, why: e.to_string() })?;
        }
        sol.zonotopes.push(hull.reduce_girard(p.settings.order.min(STORED_ORDER)));
        sol.polygons.push(polygon);
        sol.reference.push(w);
        sol.remainders.push(s.remainder);
        sol.max_tries = sol.max_tries.max(s.tries);
        guess = s.remainder;
        z = s.time_point;
        progress(k + 1);
    }
    sol.wall_time_s = start.elapsed().as_secs_f64();
    Ok(sol)
}

/// The polygon's area (shoelace, `f64`).
pub fn polygon_area(v: &[[f32; 2]]) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            f64::from(a[0]) * f64::from(b[1]) - f64::from(b[0]) * f64::from(a[1])
        })
        .sum::<f64>()
        * 0.5
}

/// The table for a solved occupancy spec.
pub fn table_builder(p: &OccupancyProblem, s: &OccupancySolution) -> Result<TableBuilder, WriteError> {
    let k = s.polygons.len() as u64;
    let axis = Axis::bounded(0.0, p.duration(), k + 1);
    let mut vertices: Vec<f32> = Vec::new();
    let mut offsets: Vec<u32> = vec![0];
    let mut bounds: Vec<f32> = Vec::with_capacity(4 * k as usize);
    for poly in &s.polygons {
        let (mut xl, mut xh, mut yl, mut yh) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
        for v in poly {
            vertices.extend(v);
            xl = xl.min(v[0]);
            xh = xh.max(v[0]);
            yl = yl.min(v[1]);
            yh = yh.max(v[1]);
        }
        bounds.extend([xl, xh, yl, yh]);
        offsets.push((vertices.len() / 2) as u32);
    }
    let mut centers: Vec<f64> = Vec::with_capacity(6 * k as usize);
    let mut generators: Vec<f64> = Vec::new();
    let mut zoff: Vec<u32> = vec![0];
    for z in &s.zonotopes {
        centers.extend(z.center().iter());
        let g = z.generators();
        for j in 0..g.ncols() {
            generators.extend(g.column(j).iter());
        }
        if g.ncols() == 0 {
            // A point: one zero generator, so that no section is empty.
            generators.extend([0.0; STATES]);
        }
        zoff.push((generators.len() / STATES) as u32);
    }
    let reference: Vec<f64> = s
        .reference
        .iter()
        .enumerate()
        .flat_map(|(i, w)| core::iter::once(i as f64 * p.step).chain(w.iter().copied()))
        .collect();
    let last = s.polygons.last().map_or(0.0, |v| polygon_area(v));
    let widest_y = (0..k as usize).map(|i| bounds[4 * i + 3] - bounds[4 * i + 2]).fold(0.0f32, f32::max);
    let remainder_max = s.remainders.iter().flat_map(|r| r.iter().map(Interval::mag)).fold(0.0, f64::max);
    let sc = &p.scenario;
    let settings = &p.settings;
    let (maneuver, side) = match p.reference {
        Reference::Evasive { offset, .. } => ("evasive", if offset > 0.0 { "left" } else { "right" }),
        Reference::Brake { .. } => ("brake", "straight"),
    };
    let meta = Metadata {
        version: METADATA_VERSION,
        solver: SOLVER.into(),
        created_unix_s: SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()),
        spec_name: p.name.clone(),
        spec_path: p.spec_path.as_ref().map(|q| q.display().to_string()),
        spec_toml: p.spec_text.clone(),
        settings: vec![
            ("maneuver".into(), maneuver.into()),
            ("side".into(), side.into()),
            ("order".into(), settings.order.to_string()),
            ("eigen_frame".into(), settings.eigen_frame.to_string()),
            ("directions".into(), DIRECTIONS.to_string()),
        ],
        status: SolveStatus::HorizonReached,
        steps: k,
        wall_time_s: s.wall_time_s,
        threads: 1,
        notes: vec![
            "each interval's polygon holds the body (length x width along psi) of every state the closed loop \
             may be in during the interval, under the initial set and the sensor noise (zonotopes, conservative \
             linearization, outward-rounded f32 vertices)"
                .into(),
            "interval k is [t_k, t_k+1] of the time axis; the reference sample k is held over it".into(),
        ],
    };
    let mut b = TableBuilder::new(TableKind::Occupancy, &[axis])
        .axis_labels(&[("t", "s")])
        .model(0, &p.params())
        .scalar("duration", p.duration())
        .scalar("step", p.step)
        .scalar(
            "speed",
            match p.reference {
                Reference::Evasive { speed, .. } | Reference::Brake { speed, .. } => speed,
            },
        )
        .scalar("swerve_time", p.reference.swerve_time())
        .scalar("road_lo", sc.road[0])
        .scalar("road_hi", sc.road[1])
        .scalar("oncoming_lane_lo", sc.oncoming_lane[0])
        .scalar("oncoming_lane_hi", sc.oncoming_lane[1])
        .scalar("oncoming_pos_lo", sc.oncoming_position[0])
        .scalar("oncoming_pos_hi", sc.oncoming_position[1])
        .scalar("oncoming_speed_lo", sc.oncoming_speed[0])
        .scalar("oncoming_speed_hi", sc.oncoming_speed[1])
        .scalar("oncoming_speed_max", sc.oncoming_speed_max)
        .scalar("oncoming_accel", sc.oncoming_accel)
        .scalar("oncoming_length", sc.oncoming_length)
        .scalar("final_area", last)
        .scalar("widest_y", f64::from(widest_y))
        .scalar("remainder_max", remainder_max)
        .scalar("max_tries", s.max_tries as f64);
    if let Reference::Evasive { offset, .. } = p.reference {
        b = b.scalar("offset", offset);
    }
    b.section_f64(SectionKind::Reference, &[k, 6], &reference)
        .section_f32(SectionKind::PolygonVertices, &[(vertices.len() / 2) as u64, 2], &vertices)
        .section_u32(SectionKind::PolygonOffsets, &[k + 1], &offsets)
        .section_f32(SectionKind::PolygonBounds, &[k, 4], &bounds)
        .section_f64(SectionKind::ZonotopeCenters, &[k, STATES as u64], &centers)
        .section_f64(SectionKind::ZonotopeGenerators, &[(generators.len() / STATES) as u64, STATES as u64], &generators)
        .section_u32(SectionKind::ZonotopeOffsets, &[k + 1], &zoff)
        .metadata(&meta)
}

/// A maneuver's closed loop as a table records it: what [`monte_carlo`] simulates.
#[derive(Debug, Clone)]
pub struct Recorded<'a> {
    /// The vehicle and controller.
    pub vehicle: Vehicle,
    /// Reference sample period (s).
    pub r: f64,
    /// One reference sample per interval.
    pub reference: &'a [[f64; REFERENCE]],
    /// The initial set's corners.
    pub initial: [[f64; STATES]; 2],
    /// Noise half-widths.
    pub noise: [f64; NOISE],
    /// One occupancy polygon per interval (counter-clockwise).
    pub polygons: &'a [&'a [[f32; 2]]],
}

/// What [`monte_carlo`] found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MonteCarlo {
    /// Runs simulated.
    pub runs: usize,
    /// Fraction of runs whose body's corners stayed inside the occupancy at every substep.
    pub contained: f64,
    /// The farthest a body corner came outside its interval's polygon (m; 0 when contained).
    pub max_outside_m: f64,
    /// The run and the time of that farthest point, when one left.
    pub worst: Option<(usize, f64)>,
    /// Per whole second `t` of the maneuver: the area of the occupancy of the interval that
    /// ends at `t` over the area of the convex hull of the runs' bodies during it.
    pub area_ratio: Vec<(f64, f64)>,
    /// Substeps per interval (RK4).
    pub substeps: usize,
}

/// Distance from `p` to the convex polygon `v` (counter-clockwise) when outside, 0 inside.
fn outside_distance(v: &[[f32; 2]], p: [f64; 2]) -> f64 {
    let n = v.len();
    let mut inside = true;
    let mut best = f64::INFINITY;
    for i in 0..n {
        let a = [f64::from(v[i][0]), f64::from(v[i][1])];
        let b = [f64::from(v[(i + 1) % n][0]), f64::from(v[(i + 1) % n][1])];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (px, py) = (p[0] - a[0], p[1] - a[1]);
        if dx * py - dy * px < 0.0 {
            inside = false;
        }
        let l2 = dx * dx + dy * dy;
        let s = if l2 > 0.0 { ((px * dx + py * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
        best = best.min((px - s * dx).hypot(py - s * dy));
    }
    if inside { 0.0 } else { best }
}

/// The body's four corners at state `x`.
pub fn body_corners(vehicle: &Vehicle, x: &[f64; STATES]) -> [[f64; 2]; 4] {
    let (c, s) = (x[1].cos(), x[1].sin());
    let (a, b) = (0.5 * vehicle.length, 0.5 * vehicle.width);
    [(a, b), (-a, b), (-a, -b), (a, -b)].map(|(u, v)| [x[4] + u * c - v * s, x[5] + u * s + v * c])
}

/// Area of the convex hull of `points` (`f64`).
pub fn hull_area(points: &mut [[f64; 2]]) -> f64 {
    let hull = hull_vertices(points);
    let n = hull.len();
    (0..n).map(|i| hull[i][0] * hull[(i + 1) % n][1] - hull[(i + 1) % n][0] * hull[i][1]).sum::<f64>() * 0.5
}

/// One RK4 step of length `h` of the closed loop under reference `w` and noise `u`.
pub fn rk4(veh: &Vehicle, x: &mut [f64; STATES], w: &[f64; REFERENCE], u: &[f64; NOISE], h: f64) {
    let f = |x: &[f64; STATES]| veh.flow(x, w, u);
    let add =
        |x: &[f64; STATES], d: &[f64; STATES], c: f64| -> [f64; STATES] { core::array::from_fn(|i| x[i] + c * d[i]) };
    let k1 = f(x);
    let k2 = f(&add(x, &k1, h / 2.0));
    let k3 = f(&add(x, &k2, h / 2.0));
    let k4 = f(&add(x, &k3, h));
    for i in 0..STATES {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// One run: how far it came outside, when, and its body's corners in the marked intervals.
type RunResult = (f64, Option<f64>, Vec<Vec<[f64; 2]>>);

/// Monte-Carlo runs of the nonlinear closed loop (RK4, `substeps` per interval, the
/// reference held over each interval): initial states at the set's 64 vertices first, then
/// uniform inside; noise per substep uniform in its box (even runs) or at its bounds,
/// switching at random substeps (odd runs). Each run's body corners are checked against the
/// polygon of the interval at every substep, both ends of each interval included. Runs in
/// parallel; the result depends on `seed` only.
pub fn monte_carlo(rec: &Recorded<'_>, runs: usize, seed: u64, substeps: usize) -> MonteCarlo {
    use crate::rng::SplitMix64;
    use rayon::prelude::*;
    let k_max = rec.polygons.len().min(rec.reference.len());
    let s = substeps.max(1);
    let h = rec.r / s as f64;
    // Intervals whose end is a whole second: the area ratio's.
    let marks: Vec<usize> = (0..k_max)
        .filter(|&k| {
            let t = (k + 1) as f64 * rec.r;
            (t - t.round()).abs() < 1e-9 && t.round() >= 1.0
        })
        .collect();
    let veh = rec.vehicle;
    let one = |run: usize| -> RunResult {
        let mut rng = SplitMix64::new(seed ^ (run as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let [lo, hi] = rec.initial;
        let mut x: [f64; STATES] = core::array::from_fn(|i| {
            if run < 64 {
                if (run >> i) & 1 == 1 { hi[i] } else { lo[i] }
            } else {
                lo[i] + (hi[i] - lo[i]) * rng.next_f64()
            }
        });
        let bang = run % 2 == 1;
        let mut u: [f64; NOISE] =
            core::array::from_fn(|i| if rng.next_f64() < 0.5 { -rec.noise[i] } else { rec.noise[i] });
        let mut worst = 0.0f64;
        let mut worst_t = None;
        let mut pts: Vec<Vec<[f64; 2]>> = vec![Vec::new(); marks.len()];
        let check = |x: &[f64; STATES],
                     k: usize,
                     t: f64,
                     worst: &mut f64,
                     worst_t: &mut Option<f64>,
                     pts: &mut Vec<Vec<[f64; 2]>>| {
            let corners = body_corners(&veh, x);
            for c in corners {
                let d =
                    if x.iter().all(|v| v.is_finite()) { outside_distance(rec.polygons[k], c) } else { f64::INFINITY };
                if d > *worst {
                    *worst = d;
                    *worst_t = Some(t);
                }
            }
            if let Ok(m) = marks.binary_search(&k) {
                pts[m].extend(corners);
            }
        };
        for k in 0..k_max {
            let w = rec.reference[k];
            check(&x, k, k as f64 * rec.r, &mut worst, &mut worst_t, &mut pts);
            for j in 0..s {
                if bang {
                    for (i, ui) in u.iter_mut().enumerate() {
                        if rng.next_f64() < 0.1 {
                            *ui = if rng.next_f64() < 0.5 { -rec.noise[i] } else { rec.noise[i] };
                        }
                    }
                } else {
                    for (i, ui) in u.iter_mut().enumerate() {
                        *ui = rec.noise[i] * (2.0 * rng.next_f64() - 1.0);
                    }
                }
                rk4(&veh, &mut x, &w, &u, h);
                check(&x, k, k as f64 * rec.r + (j + 1) as f64 * h, &mut worst, &mut worst_t, &mut pts);
            }
        }
        (worst, worst_t, pts)
    };
    // Chunks of runs keep the hull points' memory bounded: each chunk's points are reduced to
    // their hull's vertices before the next.
    let mut contained = 0usize;
    let mut max_outside = 0.0f64;
    let mut worst = None;
    let mut hull_pts: Vec<Vec<[f64; 2]>> = vec![Vec::new(); marks.len()];
    let chunk = 2048;
    for start in (0..runs).step_by(chunk) {
        let results: Vec<RunResult> = (start..(start + chunk).min(runs)).into_par_iter().map(one).collect();
        for (i, (d, t, pts)) in results.into_iter().enumerate() {
            if d == 0.0 {
                contained += 1;
            } else if d > max_outside {
                max_outside = d;
                worst = t.map(|t| (start + i, t));
            }
            for (m, p) in pts.into_iter().enumerate() {
                hull_pts[m].extend(p);
            }
        }
        for p in hull_pts.iter_mut() {
            *p = hull_vertices(p);
        }
    }
    let area_ratio = marks
        .iter()
        .zip(hull_pts.iter_mut())
        .map(|(&k, p)| {
            let occ = polygon_area(rec.polygons[k]);
            ((k + 1) as f64 * rec.r, occ / hull_area(p).max(f64::MIN_POSITIVE))
        })
        .collect();
    MonteCarlo {
        runs,
        contained: if runs == 0 { 0.0 } else { contained as f64 / runs as f64 },
        max_outside_m: max_outside,
        worst,
        area_ratio,
        substeps: s,
    }
}

/// The convex hull's vertices of `points` (any order in, counter-clockwise out).
fn hull_vertices(points: &mut [[f64; 2]]) -> Vec<[f64; 2]> {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(points.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(points.iter()) } else { Box::new(points.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The centre paths `(s_x, s_y)` of `runs` runs of [`monte_carlo`]'s kind (uniform initial
/// states and noise), one point per interval end, for pictures.
pub fn sample_paths(rec: &Recorded<'_>, runs: usize, seed: u64, substeps: usize) -> Vec<Vec<(f64, f64)>> {
    sample_states(rec, runs, seed, substeps).iter().map(|r| r.iter().map(|x| (x[4], x[5])).collect()).collect()
}

/// The states of `runs` runs of [`monte_carlo`]'s kind (uniform initial states and noise),
/// one per interval end from the start, for pictures.
pub fn sample_states(rec: &Recorded<'_>, runs: usize, seed: u64, substeps: usize) -> Vec<Vec<[f64; STATES]>> {
    use crate::rng::SplitMix64;
    let s = substeps.max(1);
    let h = rec.r / s as f64;
    let veh = rec.vehicle;
    (0..runs)
        .map(|run| {
            let mut rng = SplitMix64::new(seed ^ 0x5eed ^ (run as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            let [lo, hi] = rec.initial;
            let mut x: [f64; STATES] = core::array::from_fn(|i| lo[i] + (hi[i] - lo[i]) * rng.next_f64());
            let mut path = vec![x];
            for w in rec.reference.iter().take(rec.polygons.len()) {
                for _ in 0..s {
                    let u: [f64; NOISE] = core::array::from_fn(|i| rec.noise[i] * (2.0 * rng.next_f64() - 1.0));
                    rk4(&veh, &mut x, w, &u, h);
                }
                path.push(x);
            }
            path
        })
        .collect()
}
