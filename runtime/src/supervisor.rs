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
//! use reachtab_runtime::{Table, supervisor::{Mode, Supervisor}};
//! # fn bytes() -> &'static [u8] { &[] }
//! let table = Table::from_bytes(bytes())?;
//! let mut sup = Supervisor::new(&table, 0.01, 0.08)?; // enter at 1 cm, leave at 8 cm
//! # let (relative_state, mpc_yaw_rate) = ([0.3f32, 0.1, 1.0], 0.2f32);
//! let d = sup.filter(&relative_state, mpc_yaw_rate)?; // one value-and-gradient read
//! let yaw_rate = d.control; // the nominal command, or the evasive one when d.mode == Mode::Avoid
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use crate::models::{Air3d, Model, optimal_control};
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
    /// `+inf` where the pursuer is beyond the grid.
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
    /// supervisor built [without hysteresis](Supervisor::single_threshold)).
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
pub struct Supervisor<'a> {
    table: ValueTable<'a, 3>,
    game: Air3d<f32>,
    enter: f32,
    leave: f32,
    mode: Mode,
}

impl<'a> Supervisor<'a> {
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
        Ok(Self { table: view, game, enter, leave, mode: Mode::Track })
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

    /// One tick without a nominal command: updates the mode from the relative state and says
    /// what to do (see [`Verdict`]). For controllers that compute the nominal command only
    /// when it will be used. Errors as [`Supervisor::filter`].
    pub fn update(&mut self, x: &[f32; 3]) -> Result<Verdict, QueryError> {
        let sample = match self.table.value_and_gradient(x) {
            Ok(s) => Some(s),
            Err(QueryError::OutOfDomain { .. }) => None,
            Err(e) => return Err(e),
        };
        let value = sample.map_or(f32::INFINITY, |s| s.value);
        let before = self.mode;
        self.mode = match self.mode {
            Mode::Track if value <= self.enter => Mode::Avoid,
            Mode::Avoid if value > self.leave => Mode::Track,
            m => m,
        };
        // In avoidance the state is on the grid (V <= leave there, beyond it V = +inf).
        let evasive = match (self.mode, sample) {
            (Mode::Avoid, Some(s)) => {
                let [u] = optimal_control::<f32, _, 3, 1, 1>(&self.game, x, &s.gradient, Role::Maximize);
                Some(u)
            }
            _ => None,
        };
        Ok(Verdict { mode: self.mode, evasive, value, switched: self.mode != before })
    }

    /// One tick: from the relative state `x = (x1, x2, x3)` (the pursuer's position in the
    /// evader's frame, m, and its heading relative to the evader's, rad) and the nominal
    /// controller's yaw rate, the yaw rate to apply and the mode. A pursuer beyond the grid's
    /// position range is far (the set lies inside the grid: checked when the supervisor was
    /// built). A non-finite state is an error and leaves the mode as it was.
    pub fn filter(&mut self, x: &[f32; 3], nominal: f32) -> Result<Decision, QueryError> {
        let v = self.update(x)?;
        Ok(Decision { mode: v.mode, control: v.evasive.unwrap_or(nominal), value: v.value, switched: v.switched })
    }
}

/// What [`Supervisor::update`] decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// The mode after this tick.
    pub mode: Mode,
    /// In avoidance, the evasive yaw rate to apply (rad/s); `None` in tracking: apply the
    /// nominal command.
    pub evasive: Option<f32>,
    /// `V` at the state (m); `+inf` beyond the grid.
    pub value: f32,
    /// Whether the mode changed at this tick.
    pub switched: bool,
}
