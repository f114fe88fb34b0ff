//! The closed-loop study of Kogiso et al. (2010): a normal car (the evader) tracks an oval
//! with a linearized MPC, an abnormal car (the pursuer) comes at it, and the runtime
//! [`Air3dSupervisor`] switches the evader to its optimal evasive turn when the relative state
//! enters `S(α1) = {V <= α1}` and back when it leaves `S(α2)`.
//!
//! Both cars are unicycles at constant speed with bounded yaw rates, held for one sampling
//! period (80 ms) and integrated exactly (circular arcs). The distance between the cars is
//! checked at 8 points per period, not only at the samples.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use rayon::prelude::*;
use reachtab_precompute::rng::SplitMix64;
use reachtab_runtime::models::{Air3d, Model, dubins_arc};
use reachtab_runtime::supervisor::{Air3dSupervisor, Mode, SupervisorError};
use reachtab_runtime::{DomainPolicy, QueryError, Role, Table, ValueTable};
use std::f64::consts::{PI, TAU};

/// Sampling period of the paper's experiment (s).
pub const PERIOD: f64 = 0.08;
/// The paper's start point of the tracking experiment (m).
pub const START: [f64; 2] = [0.538, -0.462];
/// Distance checks per sampling period.
const SUBSTEPS: usize = 8;
/// How far along the oval the MPC's reference heading looks (m): 0.25 m left 5 cm of
/// cross-track error on the oval, 0.1 m 1 cm, 0.05 m 2 mm (after 6 s, no pursuer).
const LOOK_AHEAD: f64 = 0.05;

/// Why a study cannot run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The table cannot drive a supervisor.
    #[error(transparent)]
    Air3dSupervisor(#[from] SupervisorError),
    /// A query failed (a non-finite state: the simulation diverged).
    #[error("table query failed: {0}")]
    Query(#[from] QueryError),
    /// Settings out of range.
    #[error("{0}")]
    Settings(String),
    /// The MPC's quadratic program was not solved.
    #[error("MPC quadratic program not solved: {0}")]
    Mpc(String),
    /// No start state with the asked-for property was found.
    #[error("no start state {what} found in {tries} tries")]
    NoStart {
        /// What was asked for.
        what: &'static str,
        /// Tries made.
        tries: usize,
    },
}

/// The reference: an ellipse driven counter-clockwise. The paper shows an oval without
/// dimensions; this one (1.4 m x 1 m) fits its start point and needs at most 1.2 rad/s at
/// 0.42 m/s, well inside the 2.6 rad/s bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oval {
    /// Centre (m).
    pub center: [f64; 2],
    /// Semi-axes along x and y (m).
    pub semi_axes: [f64; 2],
}

impl Default for Oval {
    fn default() -> Self {
        Self { center: [0.0, 0.0], semi_axes: [0.7, 0.5] }
    }
}

impl Oval {
    /// The point at phase `phi`.
    pub fn point(&self, phi: f64) -> [f64; 2] {
        [self.center[0] + self.semi_axes[0] * phi.cos(), self.center[1] + self.semi_axes[1] * phi.sin()]
    }

    /// The direction of travel at phase `phi` (rad).
    pub fn heading(&self, phi: f64) -> f64 {
        (self.semi_axes[1] * phi.cos()).atan2(-self.semi_axes[0] * phi.sin())
    }

    fn speed_per_phase(&self, phi: f64) -> f64 {
        (self.semi_axes[0] * phi.sin()).hypot(self.semi_axes[1] * phi.cos())
    }

    /// The phase of the nearest point and the distance to it.
    pub fn nearest(&self, p: [f64; 2]) -> (f64, f64) {
        let d2 = |phi: f64| {
            let q = self.point(phi);
            (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)
        };
        let coarse = 256;
        let mut best = (0..coarse).map(|i| TAU * i as f64 / coarse as f64).fold((0.0, f64::INFINITY), |b, phi| {
            let d = d2(phi);
            if d < b.1 { (phi, d) } else { b }
        });
        // Golden-section refinement within the neighbouring coarse cells.
        let (mut lo, mut hi) = (best.0 - TAU / coarse as f64, best.0 + TAU / coarse as f64);
        let g = 0.618_033_988_749_895;
        for _ in 0..40 {
            let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if d2(a) < d2(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        let phi = 0.5 * (lo + hi);
        if d2(phi) < best.1 {
            best = (phi, d2(phi));
        }
        (best.0.rem_euclid(TAU), best.1.sqrt())
    }

    /// The MPC's references `r_1..r_N` for a car at `pose = (x, y, θ)` (θ unwrapped) moving at
    /// `speed`: path following. The reference starts at the oval's point nearest the car and
    /// moves along it at the car's speed (a time-indexed reference would run away from a car
    /// at the same speed after every evasion). Its heading points from the car to the oval a
    /// look-ahead distance further on: with the tangent's heading, N = 2 and q = (50, 50, 1),
    /// the QP hardly sees a cross-track error (a yaw rate moves the car sideways by only
    /// v Ts² u within two steps) and the car drifts off the oval.
    pub fn references(&self, pose: [f64; 3], speed: f64, horizon: usize) -> Vec<[f64; 3]> {
        self.references_from(self.nearest([pose[0], pose[1]]).0, pose, speed, horizon)
    }

    /// [`Oval::references`] with the nearest point's phase `phi` already known.
    pub fn references_from(&self, mut phi: f64, pose: [f64; 3], speed: f64, horizon: usize) -> Vec<[f64; 3]> {
        (0..horizon)
            .map(|_| {
                phi = self.advance(phi, speed * PERIOD);
                let [x, y] = self.point(phi);
                let [ax, ay] = self.point(self.advance(phi, LOOK_AHEAD));
                let toward = (ay - pose[1]).atan2(ax - pose[0]);
                [x, y, pose[2] + wrap_pi(toward - pose[2])]
            })
            .collect()
    }

    /// The phase reached from `phi` after arc length `s` (m).
    pub fn advance(&self, mut phi: f64, s: f64) -> f64 {
        let steps = 8;
        for _ in 0..steps {
            // Midpoint rule on dphi/ds = 1 / |r'(phi)|.
            let half = phi + 0.5 * (s / steps as f64) / self.speed_per_phase(phi);
            phi += (s / steps as f64) / self.speed_per_phase(half);
        }
        phi
    }
}

/// The tracking MPC's settings (paper: N = 2, q = (50, 50, 1), 80 ms).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcSettings {
    /// Prediction horizon N (1 to 10).
    pub horizon: usize,
    /// Weights on the x, y and heading errors.
    pub weights: [f64; 3],
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self { horizon: 2, weights: [50.0, 50.0, 1.0] }
    }
}

/// The paper's tracking MPC: the unicycle linearized about the previous step's state and
/// input, discretized with forward Euler, `min Σ |x_i - r_i|²_Q` over N yaw rates within
/// their bounds, solved as a QP by Clarabel.
#[derive(Clone, Debug)]
pub struct TrackingMpc {
    settings: MpcSettings,
    speed: f64,
    max_yaw_rate: f64,
    period: f64,
}

impl TrackingMpc {
    /// An MPC for a unicycle at `speed` with yaw rates in `±max_yaw_rate`, sampled every
    /// `period` seconds.
    pub fn new(settings: MpcSettings, speed: f64, max_yaw_rate: f64, period: f64) -> Result<Self, StudyError> {
        if !(1..=10).contains(&settings.horizon) {
            return Err(StudyError::Settings(format!("MPC horizon {} must be 1 to 10", settings.horizon)));
        }
        if settings.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) || settings.weights[2] <= 0.0 {
            return Err(StudyError::Settings(format!(
                "MPC weights {:?} must be finite and non-negative, the heading weight positive",
                settings.weights
            )));
        }
        if !(speed.is_finite() && speed > 0.0 && max_yaw_rate.is_finite() && max_yaw_rate > 0.0 && period > 0.0) {
            return Err(StudyError::Settings(format!(
                "speed {speed}, yaw-rate bound {max_yaw_rate} and period {period} must be positive"
            )));
        }
        Ok(Self { settings, speed, max_yaw_rate, period })
    }

    /// The yaw rate for state `x = (x, y, θ)` (θ unwrapped), given the previous state and
    /// input (the linearization point) and the references `r_1..r_N` (x, y, θ).
    #[allow(clippy::needless_range_loop)] // the QP assembly reads clearer with indices
    pub fn control(&self, x: [f64; 3], prev: ([f64; 3], f64), refs: &[[f64; 3]]) -> Result<f64, StudyError> {
        let n = self.settings.horizon;
        if refs.len() < n {
            return Err(StudyError::Settings(format!("{} references for an MPC horizon of {n}", refs.len())));
        }
        // The previous input only enters Ĉ's heading row, as Ts (u0 - u0) = 0.
        let (x0, _u0) = prev;
        let (v, ts) = (self.speed, self.period);
        let (s0, c0) = x0[2].sin_cos();
        // x(k+1) = Â x(k) + B̂ u(k) + Ĉ with Â = I + Ts A, B̂ = Ts B,
        // Ĉ = Ts (f(x0, u0) - A x0 - B u0), A = ∂f/∂x and B = ∂f/∂u at (x0, u0).
        let a = [[1.0, 0.0, -ts * v * s0], [0.0, 1.0, ts * v * c0], [0.0, 0.0, 1.0]];
        let b = [0.0, 0.0, ts];
        let c = [ts * (v * c0 + v * s0 * x0[2]), ts * (v * s0 - v * c0 * x0[2]), 0.0];
        // Free response F_i (all inputs zero) and input responses G[i][j] = Â^(i-1-j) B̂.
        let (free, g) = crate::condensed::responses(&a, b, c, x, n);
        let q = self.settings.weights;
        // Cost Σ_i (F_i + Σ_j G_ij u_j - r_i)ᵀ Q (…) = ½ uᵀ P u + qᵀ u + const.
        let mut p = vec![vec![0.0; n]; n];
        let mut lin = vec![0.0; n];
        for i in 0..n {
            let e: [f64; 3] = std::array::from_fn(|k| free[i][k] - refs[i][k]);
            for j in 0..n {
                lin[j] += 2.0 * (0..3).map(|k| g[i][j][k] * q[k] * e[k]).sum::<f64>();
                for l in 0..n {
                    p[j][l] += 2.0 * (0..3).map(|k| g[i][j][k] * q[k] * g[i][l][k]).sum::<f64>();
                }
            }
        }
        // Upper triangle of P by columns; constraints [I; -I] u <= u_max.
        let mut colptr = vec![0];
        let (mut rows, mut vals) = (Vec::new(), Vec::new());
        for (j, _) in p.iter().enumerate() {
            for (i, row) in p.iter().enumerate().take(j + 1) {
                rows.push(i);
                vals.push(row[j]);
            }
            colptr.push(rows.len());
        }
        let pm = CscMatrix::new(n, n, colptr, rows, vals);
        let am = CscMatrix::new(
            2 * n,
            n,
            (0..=n).map(|j| 2 * j).collect(),
            (0..n).flat_map(|j| [j, n + j]).collect(),
            (0..n).flat_map(|_| [1.0, -1.0]).collect(),
        );
        let bv = vec![self.max_yaw_rate; 2 * n];
        let cones = [SupportedConeT::NonnegativeConeT(2 * n)];
        let settings =
            DefaultSettingsBuilder::default().verbose(false).build().map_err(|e| StudyError::Mpc(e.to_string()))?;
        let mut solver =
            DefaultSolver::new(&pm, &lin, &am, &bv, &cones, settings).map_err(|e| StudyError::Mpc(e.to_string()))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                Ok(solver.solution.x[0].clamp(-self.max_yaw_rate, self.max_yaw_rate))
            }
            other => Err(StudyError::Mpc(format!("{other:?}"))),
        }
    }
}

/// How the pursuer steers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pursuer {
    /// The game's optimal pursuit from the table's gradient; pure pursuit where the table is
    /// indifferent to the pursuer's turn (|∂V/∂x3| <= 1e-3) or the pursuer is beyond the grid.
    Optimal,
    /// Pure pursuit: turn toward the evader as fast as allowed.
    Pursuit,
    /// A uniformly random yaw rate within the bound, drawn every period.
    Random,
}

/// How the evader steers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Evader {
    /// The MPC, overridden by the supervisor.
    Supervised,
    /// The optimal evasive turn at every tick (for the capture check).
    AlwaysEvade,
}

/// Where trials start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartSet {
    /// Outside `S(α1)`: `V > α1` (where the supervisor guarantees safety).
    OutsideEnter,
    /// Inside the capture tube but not yet in collision: `V <= 0`, distance > β.
    InsideTube,
}

/// One study: many seeded trials.
#[derive(Clone, Debug)]
pub struct StudyConfig {
    /// Trials.
    pub trials: usize,
    /// Seed; trial `i` uses a stream derived from `(seed, i)`.
    pub seed: u64,
    /// The pursuer's strategy.
    pub pursuer: Pursuer,
    /// The evader's policy.
    pub evader: Evader,
    /// Threshold to enter avoidance (m).
    pub alpha1: f64,
    /// Threshold to leave avoidance (m); equal to `alpha1` only with `hysteresis = false`.
    pub alpha2: f64,
    /// Whether to use two thresholds (else `alpha1` alone).
    pub hysteresis: bool,
    /// Whether the supervisor looks one period ahead (else the paper's rule at the samples).
    pub lookahead: bool,
    /// Simulated seconds per trial.
    pub duration: f64,
    /// The tracking MPC.
    pub mpc: MpcSettings,
    /// The reference.
    pub oval: Oval,
    /// Where trials start.
    pub start: StartSet,
    /// Initial distance between the cars, range (m).
    pub start_distance: (f64, f64),
    /// Collision radius β (m); `None`: `-V` at the origin of the table (its target function
    /// is `|(x1, x2)| - β`).
    pub collision_radius: Option<f64>,
}

impl Default for StudyConfig {
    fn default() -> Self {
        Self {
            trials: 100,
            seed: 1,
            pursuer: Pursuer::Optimal,
            evader: Evader::Supervised,
            alpha1: 0.01,
            alpha2: 0.08,
            hysteresis: true,
            lookahead: true,
            duration: 12.0,
            mpc: MpcSettings::default(),
            oval: Oval::default(),
            start: StartSet::OutsideEnter,
            start_distance: (0.15, 0.5),
            collision_radius: None,
        }
    }
}

/// What a study measured.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StudyReport {
    /// Trials run.
    pub trials: usize,
    /// Trials in which the cars came within the collision radius.
    pub collisions: usize,
    /// Smallest distance between the cars over all trials (m).
    pub min_distance: f64,
    /// Share of ticks spent in avoidance.
    pub avoid_fraction: f64,
    /// Mode switches per simulated minute.
    pub switches_per_minute: f64,
    /// RMS distance of the evader from the oval over all ticks (m).
    pub tracking_rms: f64,
    /// Ticks simulated.
    pub ticks: u64,
    /// Tracking QPs solved.
    pub mpc_solves: u64,
}

/// One trial's paths, for a picture.
#[derive(Clone, Debug, Default)]
pub struct TrialTrace {
    /// Evader positions at the ticks (m).
    pub evader: Vec<[f64; 2]>,
    /// Pursuer positions at the ticks (m).
    pub pursuer: Vec<[f64; 2]>,
    /// Whether the evader was in avoidance during the period from each tick.
    pub avoid: Vec<bool>,
    /// The table's V at the relative state of each tick (m; NaN beyond the grid, where the
    /// pursuer is far: V exceeds α2 all along the grid's edge).
    pub value: Vec<f64>,
    /// Seconds between ticks.
    pub period: f64,
    /// Whether the trial ended in a collision.
    pub collided: bool,
}

#[derive(Clone, Copy, Debug)]
struct Car {
    x: f64,
    y: f64,
    /// Unwrapped.
    heading: f64,
}

impl Car {
    /// Exact unicycle motion for `dt` at speed `v` and yaw rate `u`.
    fn moved(self, v: f64, u: f64, dt: f64) -> Self {
        let [x, y, heading] = dubins_arc([self.x, self.y, self.heading], v, u, [0.0, 0.0], dt);
        Self { x, y, heading }
    }
}

/// The pursuer's position in the evader's frame and its heading relative to the evader's.
fn relative(e: Car, p: Car) -> [f64; 3] {
    Air3d::relative_state([e.x, e.y, e.heading], [p.x, p.y, p.heading])
}

fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

fn to_f32(x: [f64; 3]) -> [f32; 3] {
    x.map(|v| v as f32)
}

/// Everything a trial reads, shared by all trials.
struct Setup<'t> {
    table: ValueTable<'t, 3>,
    supervisor: Air3dSupervisor<'t>,
    game: Air3d<f32>,
    mpc: TrackingMpc,
    cfg: StudyConfig,
    beta: f64,
}

#[derive(Default)]
struct TrialStats {
    ticks: u64,
    avoid_ticks: u64,
    switches: u64,
    mpc_solves: u64,
    tracking_sq: f64,
    min_distance: f64,
    collided: bool,
}

impl<'t> Setup<'t> {
    fn new(table: &Table<'t>, cfg: &StudyConfig) -> Result<Self, StudyError> {
        if cfg.trials == 0 {
            return Err(StudyError::Settings("at least one trial is needed".into()));
        }
        if !(cfg.duration.is_finite() && cfg.duration >= PERIOD) {
            return Err(StudyError::Settings(format!("duration {} s must be at least one period", cfg.duration)));
        }
        let (d0, d1) = cfg.start_distance;
        if !(d0.is_finite() && d1.is_finite() && 0.0 < d0 && d0 <= d1) {
            return Err(StudyError::Settings(format!("start distance range {d0}..{d1} is not valid")));
        }
        let supervisor = if cfg.hysteresis {
            Air3dSupervisor::new(table, cfg.alpha1 as f32, cfg.alpha2 as f32)?
        } else {
            Air3dSupervisor::single_threshold(table, cfg.alpha1 as f32)?
        };
        let supervisor = if cfg.lookahead { supervisor.with_lookahead(PERIOD as f32) } else { supervisor };
        let view = ValueTable::<3>::new(table).map_err(SupervisorError::View)?.with_policy(DomainPolicy::Reject);
        let Some(Model::Air3d(game)) = view.model().copied() else {
            return Err(SupervisorError::NotAir3d { model: 0 }.into());
        };
        // The table's l is |(x1, x2)| - β, so V = -β where the cars coincide.
        let beta = match cfg.collision_radius {
            Some(b) => b,
            None => -f64::from(view.value(&[0.0, 0.0, 0.0])?),
        };
        if !(beta.is_finite() && beta > 0.0) {
            return Err(StudyError::Settings(format!(
                "collision radius {beta} m is not positive (the table's value at the origin should be -beta)"
            )));
        }
        let mpc = TrackingMpc::new(cfg.mpc, f64::from(game.evader_speed), f64::from(game.evader_turn_rate), PERIOD)?;
        Ok(Self { table: view, supervisor, game, mpc, cfg: cfg.clone(), beta })
    }

    /// A start state for trial `i`: the evader at the paper's start point heading along the
    /// oval, the pursuer at a random distance, bearing and heading within the start set.
    fn start(&self, rng: &mut SplitMix64) -> Result<(Car, Car), StudyError> {
        let oval = &self.cfg.oval;
        let (phi, _) = oval.nearest(START);
        let e = Car { x: START[0], y: START[1], heading: oval.heading(phi) };
        let tries = 100_000;
        for _ in 0..tries {
            let (d0, d1) = self.cfg.start_distance;
            let r = d0 + (d1 - d0) * rng.next_f64();
            let bearing = TAU * rng.next_f64();
            let rel = [r * bearing.cos(), r * bearing.sin(), TAU * rng.next_f64()];
            let Ok(v) = self.table.value(&to_f32(rel)) else { continue };
            let ok = match self.cfg.start {
                StartSet::OutsideEnter => f64::from(v) > self.cfg.alpha1,
                StartSet::InsideTube => v <= 0.0 && r > self.beta,
            };
            if ok {
                let (s, c) = e.heading.sin_cos();
                let p = Car {
                    x: e.x + c * rel[0] - s * rel[1],
                    y: e.y + s * rel[0] + c * rel[1],
                    heading: e.heading + rel[2],
                };
                return Ok((e, p));
            }
        }
        let what = match self.cfg.start {
            StartSet::OutsideEnter => "outside S(alpha1)",
            StartSet::InsideTube => "inside the capture tube",
        };
        Err(StudyError::NoStart { what, tries })
    }

    fn mpc_refs(&self, e: Car, phi: f64) -> Vec<[f64; 3]> {
        self.cfg.oval.references_from(phi, [e.x, e.y, e.heading], self.mpc.speed, self.cfg.mpc.horizon)
    }

    fn pursuer_control(&self, e: Car, p: Car, rel: [f64; 3], rng: &mut SplitMix64) -> Result<f64, StudyError> {
        let wp = f64::from(self.game.pursuer_turn_rate);
        let pursuit = || {
            let bearing = wrap_pi((e.y - p.y).atan2(e.x - p.x) - p.heading);
            (4.0 * bearing).clamp(-wp, wp)
        };
        Ok(match self.cfg.pursuer {
            // Where the table's gradient is indifferent to the pursuer's turn (|∂V/∂x3| tiny:
            // beyond the tube's reach V is the plain distance) the pursuer closes in by pure
            // pursuit; beyond the grid too.
            Pursuer::Optimal => match self.table.value_and_gradient(&to_f32(rel)) {
                Ok(s) if s.gradient[2].abs() > 1e-3 => {
                    let [u] = reachtab_runtime::models::optimal_disturbance::<f32, _, 3, 1, 1>(
                        &self.game,
                        &to_f32(rel),
                        &s.gradient,
                        Role::Minimize,
                    );
                    f64::from(u)
                }
                Ok(_) | Err(QueryError::OutOfDomain { .. }) => pursuit(),
                Err(e) => return Err(e.into()),
            },
            Pursuer::Pursuit => pursuit(),
            Pursuer::Random => wp * (2.0 * rng.next_f64() - 1.0),
        })
    }

    fn trial(&self, index: usize, mut trace: Option<&mut TrialTrace>) -> Result<TrialStats, StudyError> {
        let mut rng = SplitMix64::for_stream(self.cfg.seed, index as u64);
        let (mut e, mut p) = self.start(&mut rng)?;
        let mut sup = self.supervisor;
        sup.reset();
        let (ve, vp) = (f64::from(self.game.evader_speed), f64::from(self.game.pursuer_speed));
        let mut prev = ([e.x, e.y, e.heading], 0.0);
        let beta = self.beta;
        let mut st = TrialStats { min_distance: (p.x - e.x).hypot(p.y - e.y), ..TrialStats::default() };
        let ticks = (self.cfg.duration / PERIOD).round() as u64;
        for _ in 0..ticks {
            let rel = relative(e, p);
            let (phi, off) = self.cfg.oval.nearest([e.x, e.y]);
            st.tracking_sq += off * off;
            st.ticks += 1;
            let (ue, avoiding) = match self.cfg.evader {
                Evader::Supervised => {
                    // The tracking command is needed while tracking (also by the look-ahead);
                    // in avoidance only once the supervisor hands back.
                    let mut nominal = None;
                    if sup.mode() == Mode::Track {
                        st.mpc_solves += 1;
                        nominal = Some(self.mpc.control([e.x, e.y, e.heading], prev, &self.mpc_refs(e, phi))?);
                    }
                    let v = match nominal {
                        Some(u) => {
                            sup.filter(&to_f32(rel), u as f32).map(|d| (d.mode, d.switched, f64::from(d.control)))?
                        }
                        None => sup
                            .update(&to_f32(rel))
                            .map(|d| (d.mode, d.switched, d.evasive.map_or(f64::NAN, f64::from)))?,
                    };
                    st.switches += u64::from(v.1);
                    match (v.0, nominal) {
                        (Mode::Avoid, _) => (v.2, true),
                        (Mode::Track, Some(u)) => (u, false),
                        (Mode::Track, None) => {
                            st.mpc_solves += 1;
                            (self.mpc.control([e.x, e.y, e.heading], prev, &self.mpc_refs(e, phi))?, false)
                        }
                    }
                }
                Evader::AlwaysEvade => match self.table.value_and_gradient(&to_f32(rel)) {
                    Ok(s) => {
                        let [u] = reachtab_runtime::models::optimal_control::<f32, _, 3, 1, 1>(
                            &self.game,
                            &to_f32(rel),
                            &s.gradient,
                            Role::Maximize,
                        );
                        (f64::from(u), true)
                    }
                    Err(QueryError::OutOfDomain { .. }) => (0.0, false),
                    Err(err) => return Err(err.into()),
                },
            };
            st.avoid_ticks += u64::from(avoiding);
            let up = self.pursuer_control(e, p, rel, &mut rng)?;
            if let Some(t) = trace.as_deref_mut() {
                t.evader.push([e.x, e.y]);
                t.pursuer.push([p.x, p.y]);
                t.avoid.push(avoiding);
                t.value.push(self.table.value(&to_f32(rel)).map_or(f64::NAN, f64::from));
                t.period = PERIOD;
            }
            // Every source of `ue` (the MPC's clamped QP, the supervisor's turns) is in bounds.
            prev = ([e.x, e.y, e.heading], ue);
            let dt = PERIOD / SUBSTEPS as f64;
            for _ in 0..SUBSTEPS {
                e = e.moved(ve, ue, dt);
                p = p.moved(vp, up, dt);
                let d = (p.x - e.x).hypot(p.y - e.y);
                st.min_distance = st.min_distance.min(d);
                if d < beta {
                    st.collided = true;
                }
            }
            if st.collided {
                break;
            }
        }
        if let Some(t) = trace {
            t.evader.push([e.x, e.y]);
            t.pursuer.push([p.x, p.y]);
            t.collided = st.collided;
        }
        Ok(st)
    }
}

/// Runs the study's trials (in parallel; the report does not depend on the thread count).
pub fn run_study(table: &Table<'_>, cfg: &StudyConfig) -> Result<StudyReport, StudyError> {
    let setup = Setup::new(table, cfg)?;
    let stats: Vec<TrialStats> =
        (0..cfg.trials).into_par_iter().map(|i| setup.trial(i, None)).collect::<Result<_, _>>()?;
    let ticks: u64 = stats.iter().map(|s| s.ticks).sum();
    let sum = |f: fn(&TrialStats) -> u64| stats.iter().map(f).sum::<u64>();
    let minutes = ticks as f64 * PERIOD / 60.0;
    Ok(StudyReport {
        trials: cfg.trials,
        collisions: stats.iter().filter(|s| s.collided).count(),
        min_distance: stats.iter().map(|s| s.min_distance).fold(f64::INFINITY, f64::min),
        avoid_fraction: sum(|s| s.avoid_ticks) as f64 / ticks.max(1) as f64,
        switches_per_minute: sum(|s| s.switches) as f64 / minutes.max(f64::MIN_POSITIVE),
        tracking_rms: (stats.iter().map(|s| s.tracking_sq).sum::<f64>() / ticks.max(1) as f64).sqrt(),
        ticks,
        mpc_solves: sum(|s| s.mpc_solves),
    })
}

/// Runs trial `index` of the study alone and returns its paths.
pub fn trace_trial(table: &Table<'_>, cfg: &StudyConfig, index: usize) -> Result<TrialTrace, StudyError> {
    let setup = Setup::new(table, cfg)?;
    let mut trace = TrialTrace::default();
    setup.trial(index, Some(&mut trace))?;
    Ok(trace)
}
