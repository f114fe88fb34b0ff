//! The switching supervisor of Kogiso et al. (2010) for the pursuer–evader game: a nominal
//! controller drives the evader until the pursuer comes close enough to threaten capture, then
//! the evader plays its optimal (bang-bang) evasive turn from the table's gradient until the
//! threat has passed. Two thresholds give hysteresis, so the mode does not chatter.
//!
//! The switching sets are sublevel sets of the table's value. The table is an air3D
//! backward reachable tube whose target function is the signed distance to the capture circle
//! (`l(x) = |(x1, x2)| - β`, in metres), so `V(x)` is the smallest distance beyond `β` the
//! pursuer can force from `x` within the horizon, whatever the evader does; and
//! `S(α) = {x : V(x) <= α}` holds the states from which the pursuer can force the pair within
//! `β + α`. `S(0)` is the capture tube itself, `S(α)` grows with `α`, and `α` is a worst-case
//! distance margin in metres (see docs/pursuit_evasion.md for why this and not a Euclidean
//! distance in the mixed-unit state space).
//!
//! ```no_run
//! use reachtab_runtime::{Table, supervisor::{Mode, Air3dSupervisor}};
//! # fn bytes() -> &'static [u8] { &[] }
//! let table = Table::from_bytes(bytes())?;
//! let mut sup = Air3dSupervisor::new(&table, 0.01, 0.08)?; // enter at 1 cm, leave at 8 cm
//! # let (relative_state, mpc_yaw_rate) = ([0.3f32, 0.1, 1.0], 0.2f32);
//! let d = sup.filter(&relative_state, mpc_yaw_rate)?; // one value-and-gradient read
//! let yaw_rate = d.control; // the nominal command, or the evasive one when d.mode == Mode::Avoid
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use crate::models::{Air3d, Float, Model, optimal_control};
use crate::value_table::{DomainPolicy, QueryError, ValueTable, ViewError};
use core::fmt;
use reachtab_tables::{Role, Table};

/// Which controller drives the evader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The nominal (tracking) controller's command passes through.
    Track,
    /// The evasive bang-bang turn from the table.
    Avoid,
}

/// What the supervisor decided at one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// The mode after this tick.
    pub mode: Mode,
    /// The evader's yaw rate to apply (rad/s).
    pub control: f32,
    /// `V` at the state: the worst-case distance margin beyond the capture radius (m);
    /// `f32::MAX` where the pursuer is beyond the grid (far). Always finite.
    pub value: f32,
    /// Whether the mode changed at this tick.
    pub switched: bool,
}

/// Why a supervisor cannot be built on a table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SupervisorError {
    /// The table is not a 3-axis value table.
    View(ViewError),
    /// The table was not computed for the air3D game (model id found; 0: none).
    NotAir3d {
        /// The table's model id.
        model: u32,
    },
    /// The evader (control) must maximize the value: the table is a capture (avoid) tube.
    Roles {
        /// The control's role in the table.
        control: Role,
    },
    /// The thresholds must be finite with `0 < enter < leave` (or `0 < enter = leave` for a
    /// supervisor built [without hysteresis](Air3dSupervisor::single_threshold)).
    Thresholds {
        /// Threshold to enter avoidance (m).
        enter: f32,
        /// Threshold to leave it (m).
        leave: f32,
    },
    /// Somewhere on the grid's outer faces `V <= leave`: the switching set reaches the edge of
    /// the grid, so a pursuer beyond the grid could not safely be called far. Solve on a
    /// larger domain or use a smaller `leave`.
    DomainTooSmall {
        /// The smallest value on the grid's outer faces (m).
        boundary_min: f32,
        /// Threshold to leave avoidance (m).
        leave: f32,
    },
}

impl fmt::Display for SupervisorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::View(e) => write!(f, "not a 3-axis value table: {e}"),
            Self::NotAir3d { model: 0 } => write!(f, "the table records no model; the supervisor needs an air3d table"),
            Self::NotAir3d { model } => write!(f, "the table's model (id {model}) is not air3d"),
            Self::Roles { control } => {
                write!(
                    f,
                    "the evader (control) must maximize the value of a capture tube; the table has it {control:?}"
                )
            }
            Self::Thresholds { enter, leave } => {
                write!(f, "thresholds must be finite with 0 < alpha1 < alpha2; got alpha1 = {enter}, alpha2 = {leave}")
            }
            Self::DomainTooSmall { boundary_min, leave } => write!(
                f,
                "V = {boundary_min} <= alpha2 = {leave} on the grid's edge: the switching set reaches the edge of the \
                 grid; solve on a larger domain or lower alpha2"
            ),
        }
    }
}

impl core::error::Error for SupervisorError {}

impl From<ViewError> for SupervisorError {
    fn from(e: ViewError) -> Self {
        Self::View(e)
    }
}

/// The hysteresis switch between tracking and evasion (no allocation, one table read per
/// tick). Enter avoidance when `V(x) <= enter`; stay until `V(x) > leave`.
#[derive(Clone, Copy, Debug)]
pub struct Air3dSupervisor<'a> {
    table: ValueTable<'a, 3>,
    game: Air3d<f32>,
    enter: f32,
    leave: f32,
    mode: Mode,
    /// Sampling period for the one-period look-ahead (s); 0: none.
    period: f32,
}

impl<'a> Air3dSupervisor<'a> {
    /// A supervisor on an air3D capture tube with thresholds `0 < enter < leave` (m): the
    /// paper's `α1` and `α2`.
    pub fn new(table: &Table<'a>, enter: f32, leave: f32) -> Result<Self, SupervisorError> {
        if !(enter.is_finite() && leave.is_finite() && enter > 0.0 && enter < leave) {
            return Err(SupervisorError::Thresholds { enter, leave });
        }
        Self::build(table, enter, leave)
    }

    /// The same switch with one threshold (`enter = leave = alpha`): no hysteresis, for
    /// comparisons. It chatters where the state hovers near the level.
    pub fn single_threshold(table: &Table<'a>, alpha: f32) -> Result<Self, SupervisorError> {
        if !(alpha.is_finite() && alpha > 0.0) {
            return Err(SupervisorError::Thresholds { enter: alpha, leave: alpha });
        }
        Self::build(table, alpha, alpha)
    }

    fn build(table: &Table<'a>, enter: f32, leave: f32) -> Result<Self, SupervisorError> {
        let view = ValueTable::<3>::new(table)?.with_policy(DomainPolicy::Reject);
        let game = match view.model() {
            Some(Model::Air3d(m)) => *m,
            Some(m) => return Err(SupervisorError::NotAir3d { model: m.id() as u32 }),
            None => return Err(SupervisorError::NotAir3d { model: 0 }),
        };
        let (control, _) = view.roles();
        if control != Role::Maximize {
            return Err(SupervisorError::Roles { control });
        }
        let boundary_min = view.boundary_min();
        if boundary_min.is_nan() || boundary_min <= leave {
            return Err(SupervisorError::DomainTooSmall { boundary_min, leave });
        }
        Ok(Self { table: view, game, enter, leave, mode: Mode::Track, period: 0.0 })
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Thresholds `(enter, leave)` (m).
    pub fn thresholds(&self) -> (f32, f32) {
        (self.enter, self.leave)
    }

    /// The game the table was solved for (speeds and turn-rate bounds).
    pub fn game(&self) -> &Air3d<f32> {
        &self.game
    }

    /// Back to tracking (a new run).
    pub fn reset(&mut self) {
        self.mode = Mode::Track;
    }

    /// Look one sampling period ahead (see [`Air3dSupervisor::filter`]): for a controller that
    /// holds its command for `period` seconds. The paper's rule only checks the state at the
    /// samples; at 80 ms and a closing speed of up to 0.84 m/s, V can drop by several
    /// centimetres between two samples, straight past `S(α1)` into the capture tube. A
    /// non-positive or non-finite period turns the look-ahead off.
    pub fn with_lookahead(mut self, period: f32) -> Self {
        self.period = if period.is_finite() && period > 0.0 { period } else { 0.0 };
        self
    }

    /// The look-ahead period (s; 0 when off).
    pub fn lookahead(&self) -> f32 {
        self.period
    }

    /// The evasive turn to hold for one period: of the gradient's bang-bang turn `bang`, going
    /// straight and the opposite turn, the one whose worst predicted V is largest (ties go in
    /// that order). Held for a whole period, the bang-bang turn alone zig-zags across the
    /// switching surface where the continuous game's answer is to go straight (a pursuer
    /// right behind), and loses distance at every tick.
    fn best_held_turn(&self, x: &[f32; 3], bang: f32) -> Result<f32, QueryError> {
        let we = self.game.evader_turn_rate;
        let [first, rest @ ..] = if bang == 0.0 { [0.0, we, -we] } else { [bang, 0.0, -bang] };
        let arcs = self.pursuer_arcs(x);
        let mut best = (first, self.predicted_min(&arcs, first)?);
        for u in rest {
            let v = self.predicted_min(&arcs, u)?;
            if v > best.1 {
                best = (u, v);
            }
        }
        Ok(best.0)
    }

    /// Where the pursuer is one period on (in the evader's starting frame) if it holds its
    /// largest left turn, goes straight, or holds its largest right turn (exact arcs).
    fn pursuer_arcs(&self, x: &[f32; 3]) -> [(f32, f32, f32); 3] {
        let (dt, vp, wp) = (self.period, self.game.pursuer_speed, self.game.pursuer_turn_rate);
        let (s0, c0) = Float::sin_cos(x[2]);
        let straight = (x[0] + vp * dt * c0, x[1] + vp * dt * s0, x[2]);
        let turn = |up: f32| {
            if Float::abs(up * dt) < 1e-6 {
                return straight;
            }
            let h1 = x[2] + up * dt;
            let (s1, c1) = Float::sin_cos(h1);
            (x[0] + vp / up * (s1 - s0), x[1] - vp / up * (c1 - c0), h1)
        };
        [turn(-wp), straight, turn(wp)]
    }

    /// The smallest V one period ahead if the evader holds `u` and the pursuer is at one of
    /// `arcs` ([`Air3dSupervisor::pursuer_arcs`]). `f32::MAX` where every predicted state is beyond
    /// the grid.
    fn predicted_min(&self, arcs: &[(f32, f32, f32); 3], u: f32) -> Result<f32, QueryError> {
        let (dt, ve) = (self.period, self.game.evader_speed);
        // The evader leaves the origin of its starting frame along an arc.
        let eh = u * dt;
        let (s, c) = Float::sin_cos(eh);
        let (ex, ey) = if Float::abs(eh) < 1e-6 { (ve * dt, 0.0) } else { (ve / u * s, -ve / u * (c - 1.0)) };
        let mut min = f32::MAX;
        for &(px, py, ph) in arcs {
            let (dx, dy) = (px - ex, py - ey);
            let next = [c * dx + s * dy, -s * dx + c * dy, ph - eh];
            match self.table.value(&next) {
                Ok(v) => min = min.min(v),
                Err(QueryError::OutOfDomain { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(min)
    }

    /// One tick without a nominal command: updates the mode from the relative state and says
    /// what to do (see [`Verdict`]). For controllers that compute the nominal command only
    /// when it will be used; the look-ahead then assumes the evader's held command is its
    /// largest turn either way (the worse of the two). Errors as [`Air3dSupervisor::filter`].
    pub fn update(&mut self, x: &[f32; 3]) -> Result<Verdict, QueryError> {
        self.step(x, None)
    }

    /// One tick: from the relative state `x = (x1, x2, x3)` (the pursuer's position in the
    /// evader's frame, m, and its heading relative to the evader's, rad) and the nominal
    /// controller's yaw rate, the yaw rate to apply and the mode.
    ///
    /// Tracking turns to avoidance where `V(x) <= enter`, or, with a
    /// [look-ahead](Air3dSupervisor::with_lookahead), where V one period ahead under the held
    /// nominal command could be `<= enter` (three pursuer turns are tried). Avoidance turns
    /// back to tracking where `V(x) > leave`. A pursuer beyond the grid's position range is
    /// far (the set lies inside the grid: checked when the supervisor was built). A
    /// non-finite state or nominal command is an error and leaves the mode as it was.
    pub fn filter(&mut self, x: &[f32; 3], nominal: f32) -> Result<Decision, QueryError> {
        if !nominal.is_finite() {
            return Err(QueryError::NonFiniteInput { what: "nominal command" });
        }
        let v = self.step(x, Some(nominal))?;
        Ok(Decision { mode: v.mode, control: v.evasive.unwrap_or(nominal), value: v.value, switched: v.switched })
    }

    fn step(&mut self, x: &[f32; 3], nominal: Option<f32>) -> Result<Verdict, QueryError> {
        let sample = match self.table.value_and_gradient(x) {
            Ok(s) => Some(s),
            Err(QueryError::OutOfDomain { .. }) => None,
            Err(e) => return Err(e),
        };
        let value = sample.map_or(f32::MAX, |s| s.value);
        let before = self.mode;
        self.mode = match self.mode {
            Mode::Track if value <= self.enter => Mode::Avoid,
            // Only near the set: V cannot fall by more than the closing speed times the period
            // per unit of |∇V| (V is a distance); twice that bound is the cut-off.
            Mode::Track
                if self.period > 0.0
                    && value <= self.enter + 2.0 * (self.game.evader_speed + self.game.pursuer_speed) * self.period =>
            {
                let arcs = self.pursuer_arcs(x);
                let worst = match nominal {
                    Some(u) => self.predicted_min(&arcs, u)?,
                    None => {
                        let we = self.game.evader_turn_rate;
                        self.predicted_min(&arcs, we)?.min(self.predicted_min(&arcs, -we)?)
                    }
                };
                if worst <= self.enter { Mode::Avoid } else { Mode::Track }
            }
            Mode::Avoid if value > self.leave => Mode::Track,
            m => m,
        };
        // In avoidance the state is on the grid (V <= leave there, beyond it V = f32::MAX).
        let evasive = match (self.mode, sample) {
            (Mode::Avoid, Some(s)) => {
                let [u] = optimal_control::<f32, _, 3, 1, 1>(&self.game, x, &s.gradient, Role::Maximize);
                Some(if self.period > 0.0 { self.best_held_turn(x, u)? } else { u })
            }
            _ => None,
        };
        Ok(Verdict { mode: self.mode, evasive, value, switched: self.mode != before })
    }
}

/// What [`Air3dSupervisor::update`] decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// The mode after this tick.
    pub mode: Mode,
    /// In avoidance, the evasive yaw rate to apply (rad/s); `None` in tracking: apply the
    /// nominal command.
    pub evasive: Option<f32>,
    /// `V` at the state (m); `f32::MAX` beyond the grid. Always finite.
    pub value: f32,
    /// Whether the mode changed at this tick.
    pub switched: bool,
}
