//! The solver's own inputs: what to compute and how ([`Settings`]), each field checked by
//! [`Settings::validate`] with a typed error naming the field ([`SettingsError`]). A spec's
//! `[solve]` table deserializes straight into [`Settings`] (one list of keys, unknown keys
//! refused); the solver never sees the spec.

use serde::Deserialize;

/// Spatial scheme for the one-sided derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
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
pub enum Integrator {
    /// Forward Euler.
    Rk1,
    /// Second-order TVD RK (Heun).
    Rk2,
    /// Third-order TVD RK (Shu–Osher).
    #[default]
    Rk3,
}

impl Integrator {
    /// The order of the step.
    pub fn order(self) -> u32 {
        match self {
            Self::Rk1 => 1,
            Self::Rk2 => 2,
            Self::Rk3 => 3,
        }
    }
}

/// The numerical Hamiltonian's dissipation: Lax–Friedrichs (three ways) or Godunov.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Dissipation {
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
pub enum Mode {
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

impl Mode {
    /// The name a spec gives it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Brs => "brs",
            Self::Brt => "brt",
            Self::ReachAvoid => "reach_avoid",
            Self::MaxOverTime => "max_over_time",
        }
    }
}

/// How a backward reachable tube is kept from shrinking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Tube {
    /// `min(H, 0)`: the Hamiltonian may only lower V (as hj_reachability's tube).
    #[default]
    Hamiltonian,
    /// `V = min(V, l)` after every step (needs one more grid: l).
    Value,
}

/// What to compute and how: a spec's `[solve]` table, key for key, with its defaults. The last
/// two fields say how the run is carried out and never change the result.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// What to compute (a `[tracking]` problem is always [`Mode::MaxOverTime`]).
    pub mode: Mode,
    /// For [`Mode::Brt`]: how the tube is formed.
    pub tube: Tube,
    /// Time horizon T in seconds; 0 keeps l(x) itself.
    pub horizon: f64,
    /// Spatial scheme.
    pub scheme: Scheme,
    /// Time integrator.
    pub integrator: Integrator,
    /// Dissipation.
    pub dissipation: Dissipation,
    /// CFL number: in (0, 1] for finite differences, (0, 8] for semi-Lagrangian steps.
    pub cfl: f64,
    /// Extra times in (0, horizon] at which to store the value as well.
    pub save_times: Vec<f64>,
    /// Stop once V changes by less than this (value units) over a whole `converge_window`.
    pub converge_tol: Option<f64>,
    /// Length of the convergence window (s).
    pub converge_window: f64,
    /// Also record the time to reach (earliest τ with V <= 0) per node.
    pub time_to_reach: bool,
    /// With [`Scheme::SemiLagrangian`]: groups of axes whose sub-steps compose each step
    /// (Lie splitting); empty: one group of all axes.
    pub split: Vec<Vec<usize>>,
    /// Wall-clock seconds between checkpoints.
    pub checkpoint_every: f64,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            mode: Mode::Brt,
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
            split: Vec::new(),
            checkpoint_every: 60.0,
            threads: 0,
        }
    }
}

/// Why [`Settings`] (alone, or with the model and grid they are for) cannot be solved.
/// [`SettingsError::field`] names the field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// `horizon` is negative or not finite.
    #[error("must be finite and >= 0")]
    Horizon,
    /// `cfl` is outside the scheme's range.
    #[error("{}", if *semi_lagrangian { "must be in (0, 8] with semi_lagrangian (CFL steps per step)" } else { "must be in (0, 1]" })]
    Cfl {
        /// Whether the scheme is semi-Lagrangian (range (0, 8]) or not ((0, 1]).
        semi_lagrangian: bool,
    },
    /// Semi-Lagrangian steps with a mode other than max over time.
    #[error("semi_lagrangian is built for max_over_time solves (tracking) only")]
    SemiLagrangianMode,
    /// Semi-Lagrangian steps with `time_to_reach`.
    #[error("not recorded by semi_lagrangian steps")]
    SemiLagrangianTimeToReach,
    /// `split` without semi-Lagrangian steps.
    #[error("splits semi_lagrangian steps only (set solve.scheme = \"semi_lagrangian\")")]
    SplitNeedsSemiLagrangian,
    /// A stored time outside (0, horizon].
    #[error("{time} is not in (0, horizon = {horizon}]")]
    SaveTime {
        /// Its index in `save_times`.
        index: usize,
        /// The time.
        time: f64,
        /// The horizon.
        horizon: f64,
    },
    /// `converge_tol` is not positive.
    #[error("must be positive")]
    ConvergeTol,
    /// `converge_window` is not positive.
    #[error("must be positive")]
    ConvergeWindow,
    /// `checkpoint_every` is not positive.
    #[error("must be positive (seconds)")]
    CheckpointEvery,
    /// The integrator's order is too low for the scheme (unstable for transport).
    #[error("{} needs a runge–kutta step of order {order} or more (it is unstable with lower)", format!("{scheme:?}").to_lowercase())]
    Integrator {
        /// The scheme.
        scheme: Scheme,
        /// The lowest stable order.
        order: u32,
    },
    /// Semi-Lagrangian steps in more than 4 dimensions without a split.
    #[error(
        "semi_lagrangian reads 4^N nodes per foot: up to 4 dimensions, not {dims} (or split the axes into groups of \
         at most 4 with solve.split)"
    )]
    SemiLagrangianDims {
        /// The grid's dimension.
        dims: usize,
    },
    /// Semi-Lagrangian steps on an axis of fewer than 4 nodes.
    #[error("semi_lagrangian needs at least 4 nodes per axis")]
    SemiLagrangianAxis {
        /// The axis.
        axis: usize,
    },
    /// The semi-Lagrangian feet would not fit [`SEMI_LAGRANGIAN_FEET_LIMIT`].
    #[error(
        "semi_lagrangian would hold {:.1} GiB of trajectory feet (nodes x input candidates x dimensions), more than \
         the {} GiB allowed: use a coarser grid or finite differences",
        *bytes as f64 / f64::from(1u32 << 30),
        SEMI_LAGRANGIAN_FEET_LIMIT >> 30
    )]
    SemiLagrangianFeet {
        /// Bytes the feet would take.
        bytes: u128,
    },
    /// `split` does not split this model's steps.
    #[error("{0}")]
    Split(String),
    /// Godunov's flux on a Hamiltonian that is not separable by axis.
    #[error("godunov needs a Hamiltonian separable by axis, and this one is not: {0}; use local")]
    Inseparable(String),
}

impl SettingsError {
    /// The [`Settings`] field at fault (`"cfl"`, `"save_times[2]"`), or for the grid's
    /// fault, `"grid.n[k]"`.
    pub fn field(&self) -> String {
        match self {
            Self::Horizon => "horizon".into(),
            Self::Cfl { .. } => "cfl".into(),
            Self::SemiLagrangianMode | Self::SemiLagrangianDims { .. } | Self::SemiLagrangianFeet { .. } => {
                "scheme".into()
            }
            Self::SemiLagrangianTimeToReach => "time_to_reach".into(),
            Self::SplitNeedsSemiLagrangian | Self::Split(_) => "split".into(),
            Self::SaveTime { index, .. } => format!("save_times[{index}]"),
            Self::ConvergeTol => "converge_tol".into(),
            Self::ConvergeWindow => "converge_window".into(),
            Self::CheckpointEvery => "checkpoint_every".into(),
            Self::Integrator { .. } => "integrator".into(),
            Self::SemiLagrangianAxis { axis } => format!("grid.n[{axis}]"),
            Self::Inseparable(_) => "dissipation".into(),
        }
    }
}

/// The most memory semi-Lagrangian feet may take (bytes): beyond it a solve is refused rather
/// than the process aborted by a failed allocation.
pub const SEMI_LAGRANGIAN_FEET_LIMIT: u128 = 16 << 30;

impl Settings {
    /// Checks every field on its own and against the others (the model and grid are checked
    /// by [`check`](super::check)); the first fault found.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if !(self.horizon.is_finite() && self.horizon >= 0.0) {
            return Err(SettingsError::Horizon);
        }
        if self.scheme == Scheme::SemiLagrangian {
            if !(self.cfl.is_finite() && self.cfl > 0.0 && self.cfl <= 8.0) {
                return Err(SettingsError::Cfl { semi_lagrangian: true });
            }
            if self.mode != Mode::MaxOverTime {
                return Err(SettingsError::SemiLagrangianMode);
            }
            if self.time_to_reach {
                return Err(SettingsError::SemiLagrangianTimeToReach);
            }
        } else if !self.split.is_empty() {
            return Err(SettingsError::SplitNeedsSemiLagrangian);
        } else if !(self.cfl.is_finite() && self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(SettingsError::Cfl { semi_lagrangian: false });
        }
        for (index, &time) in self.save_times.iter().enumerate() {
            if !(time.is_finite() && time > 0.0 && time <= self.horizon) {
                return Err(SettingsError::SaveTime { index, time, horizon: self.horizon });
            }
        }
        if let Some(tol) = self.converge_tol
            && !(tol.is_finite() && tol > 0.0)
        {
            return Err(SettingsError::ConvergeTol);
        }
        // High-order spatial schemes with a lower-order Runge–Kutta step are unstable for
        // transport (forward Euler with ENO2/WENO5, RK2 with ENO3): refuse rather than diverge.
        let order = match self.scheme {
            Scheme::Upwind1 | Scheme::SemiLagrangian => 1,
            Scheme::Eno2 | Scheme::Weno5 => 2,
            Scheme::Eno3 => 3,
        };
        if self.integrator.order() < order {
            return Err(SettingsError::Integrator { scheme: self.scheme, order });
        }
        if !(self.converge_window.is_finite() && self.converge_window > 0.0) {
            return Err(SettingsError::ConvergeWindow);
        }
        if !(self.checkpoint_every.is_finite() && self.checkpoint_every > 0.0) {
            return Err(SettingsError::CheckpointEvery);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(f: impl FnOnce(&mut Settings)) -> Result<(), SettingsError> {
        let mut s = Settings { horizon: 1.0, ..Settings::default() };
        f(&mut s);
        s.validate()
    }

    #[test]
    fn each_range_edge_is_where_the_spec_says() {
        assert_eq!(with(|_| {}), Ok(()));
        assert_eq!(with(|s| s.cfl = 1.0), Ok(()));
        assert_eq!(with(|s| s.cfl = 1.0 + 1e-12), Err(SettingsError::Cfl { semi_lagrangian: false }));
        assert_eq!(with(|s| s.cfl = 0.0), Err(SettingsError::Cfl { semi_lagrangian: false }));
        let sl = |s: &mut Settings| {
            s.scheme = Scheme::SemiLagrangian;
            s.mode = Mode::MaxOverTime;
        };
        assert_eq!(
            with(|s| {
                sl(s);
                s.cfl = 8.0;
            }),
            Ok(())
        );
        assert_eq!(
            with(|s| {
                sl(s);
                s.cfl = 8.5;
            }),
            Err(SettingsError::Cfl { semi_lagrangian: true })
        );
        assert_eq!(with(|s| s.horizon = f64::NAN), Err(SettingsError::Horizon));
        assert_eq!(with(|s| s.horizon = -1.0), Err(SettingsError::Horizon));
        assert_eq!(with(|s| s.save_times = vec![1.0]), Ok(()));
        assert_eq!(
            with(|s| s.save_times = vec![0.5, 1.5]),
            Err(SettingsError::SaveTime { index: 1, time: 1.5, horizon: 1.0 })
        );
        assert_eq!(with(|s| s.converge_tol = Some(0.0)), Err(SettingsError::ConvergeTol));
        assert_eq!(with(|s| s.converge_window = 0.0), Err(SettingsError::ConvergeWindow));
        assert_eq!(with(|s| s.checkpoint_every = f64::NAN), Err(SettingsError::CheckpointEvery));
        assert_eq!(with(|s| s.split = vec![vec![0]]), Err(SettingsError::SplitNeedsSemiLagrangian));
        assert_eq!(with(|s| s.scheme = Scheme::SemiLagrangian), Err(SettingsError::SemiLagrangianMode));
        assert_eq!(
            with(|s| {
                sl(s);
                s.time_to_reach = true;
            }),
            Err(SettingsError::SemiLagrangianTimeToReach)
        );
    }

    #[test]
    fn integrators_below_the_schemes_order_are_refused() {
        for (scheme, order) in [(Scheme::Upwind1, 1), (Scheme::Eno2, 2), (Scheme::Eno3, 3), (Scheme::Weno5, 2)] {
            for integrator in [Integrator::Rk1, Integrator::Rk2, Integrator::Rk3] {
                let got = with(|s| {
                    s.scheme = scheme;
                    s.integrator = integrator;
                });
                let want =
                    if integrator.order() < order { Err(SettingsError::Integrator { scheme, order }) } else { Ok(()) };
                assert_eq!(got, want, "{scheme:?} with {integrator:?}");
            }
        }
        let e = SettingsError::Integrator { scheme: Scheme::Weno5, order: 2 };
        assert_eq!(e.to_string(), "weno5 needs a runge–kutta step of order 2 or more (it is unstable with lower)");
        assert_eq!(e.field(), "integrator");
    }

    #[test]
    fn fields_name_the_keys() {
        assert_eq!(SettingsError::SaveTime { index: 3, time: 0.0, horizon: 1.0 }.field(), "save_times[3]");
        assert_eq!(SettingsError::SemiLagrangianAxis { axis: 2 }.field(), "grid.n[2]");
        assert_eq!(SettingsError::SemiLagrangianFeet { bytes: 1 }.field(), "scheme");
        assert_eq!(SettingsError::Inseparable(String::new()).field(), "dissipation");
        assert_eq!(SettingsError::SemiLagrangianTimeToReach.field(), "time_to_reach");
    }
}
