//! Air3D (Mitchell, Bayen, Tomlin 2005): two vehicles at constant speed with bounded turn rates,
//! in the evader's frame. State `(x1, x2, x3)`: the pursuer's position relative to the evader
//! and its relative heading. The evader's turn rate is the control, the pursuer's the
//! disturbance:
//!
//! ```text
//! x1' = -ve + vp cos x3 + ue x2
//! x2' =        vp sin x3 - ue x1
//! x3' = up - ue
//! ```
//!
//! The evader escapes capture by maximizing; its optimal turn rate is
//! `ue = we sign(p1 x2 - p2 x1 - p3)` for `p = ∇V` (Kogiso et al. orient x3 the other way,
//! which flips signs but not the game).

use super::{Bounds, ControlAffine, Float, ModelError};

/// Air3D parameters. Parameter vector order: `[evader_speed, pursuer_speed,
/// evader_turn_rate, pursuer_turn_rate]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Air3d<T> {
    /// Evader speed `ve` (m/s).
    pub evader_speed: T,
    /// Pursuer speed `vp` (m/s).
    pub pursuer_speed: T,
    /// Bound `we` on the evader's turn rate (rad/s).
    pub evader_turn_rate: T,
    /// Bound `wp` on the pursuer's turn rate (rad/s).
    pub pursuer_turn_rate: T,
}

impl<T: Float> Air3d<T> {
    /// Names of the parameter vector's entries, in order.
    pub const PARAMS: [&'static str; 4] = ["evader_speed", "pursuer_speed", "evader_turn_rate", "pursuer_turn_rate"];
    /// Names of the state coordinates.
    pub const STATES: [&'static str; 3] = ["x_rel", "y_rel", "heading_rel"];
    /// Units of the state coordinates (for labels; every computation is unit-free).
    pub const UNITS: [&'static str; 3] = ["m", "m", "rad"];

    /// From the parameter vector; every entry must be finite and non-negative.
    pub fn from_params(p: &[f64]) -> Result<Self, ModelError> {
        let v = super::registry::params::<T, 4>(p, &Self::PARAMS, &[0.0; 4])?;
        let [evader_speed, pursuer_speed, evader_turn_rate, pursuer_turn_rate] = v;
        Ok(Self { evader_speed, pursuer_speed, evader_turn_rate, pursuer_turn_rate })
    }

    /// The parameter vector.
    pub fn to_params(&self) -> [f64; 4] {
        let f = |v: T| v.to_f64().unwrap_or(f64::NAN);
        [f(self.evader_speed), f(self.pursuer_speed), f(self.evader_turn_rate), f(self.pursuer_turn_rate)]
    }

    /// The relative state of a pursuer at world pose `pursuer = (x, y, θ)` to an evader at
    /// `evader`: the pursuer's position in the evader's frame and the heading difference
    /// wrapped to `[0, 2π)` (the table's periodic axis).
    pub fn relative_state(evader: [T; 3], pursuer: [T; 3]) -> [T; 3] {
        let (s, c) = evader[2].sin_cos();
        let (dx, dy) = (pursuer[0] - evader[0], pursuer[1] - evader[1]);
        let two_pi = T::from(core::f64::consts::TAU).unwrap_or(T::zero());
        let r = (pursuer[2] - evader[2]) % two_pi;
        let th = if r < T::zero() { r + two_pi } else { r };
        [c * dx + s * dy, -s * dx + c * dy, th]
    }
}

impl<T: Float> ControlAffine<T, 3, 1, 1> for Air3d<T> {
    #[inline]
    fn drift(&self, x: &[T; 3]) -> [T; 3] {
        let [_, _, th] = *x;
        [-self.evader_speed + self.pursuer_speed * th.cos(), self.pursuer_speed * th.sin(), T::zero()]
    }
    #[inline]
    fn control_matrix(&self, x: &[T; 3]) -> [[T; 1]; 3] {
        let [x1, x2, _] = *x;
        [[x2], [-x1], [-T::one()]]
    }
    #[inline]
    fn disturbance_matrix(&self, _x: &[T; 3]) -> [[T; 1]; 3] {
        [[T::zero()], [T::zero()], [T::one()]]
    }
    #[inline]
    fn control_bounds(&self) -> Bounds<T, 1> {
        Bounds::symmetric(self.evader_turn_rate)
    }
    #[inline]
    fn disturbance_bounds(&self) -> Bounds<T, 1> {
        Bounds::symmetric(self.pursuer_turn_rate)
    }
}
