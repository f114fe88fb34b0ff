//! Dynamics models, written once and generic over the float type: the offline solver's
//! Hamiltonian and the controller's optimal control both call the functions here.
//!
//! Every model is control-affine, `x' = f0(x) + G(x) u + E(x) d`, with box bounds on the
//! control `u` and the disturbance `d`. For such a model the optimum of `p · f` over a box is
//! attained at a vertex, coordinate by coordinate (bang-bang), which gives closed forms for the
//! Hamiltonian, the optimal inputs and the dissipation bounds of Lax–Friedrichs schemes.

mod air3d;
mod double_integrator;
mod registry;

pub use air3d::Air3d;
pub use double_integrator::{DoubleIntegrator, PlanarPointMass, SpatialPointMass};
pub use num_traits::Float;
pub use registry::{InputVec, MAX_INPUTS, Model, ModelError, ModelId};

use reachtab_tables::Role;

/// Box bounds `lo <= v <= hi`, per coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds<T, const M: usize> {
    /// Lower bounds.
    pub lo: [T; M],
    /// Upper bounds.
    pub hi: [T; M],
}

impl<T: Float, const M: usize> Bounds<T, M> {
    /// `-r <= v <= r` in every coordinate.
    pub fn symmetric(r: T) -> Self {
        Self {
            lo: [-r; M],
            hi: [r; M],
        }
    }
    /// Whether `v` lies in the box.
    pub fn contains(&self, v: &[T; M]) -> bool {
        v.iter()
            .zip(&self.lo)
            .zip(&self.hi)
            .all(|((v, lo), hi)| *lo <= *v && *v <= *hi)
    }
}

/// A control-affine model with `N` states, `M` controls and `K` disturbances.
pub trait ControlAffine<T: Float, const N: usize, const M: usize, const K: usize> {
    /// The drift `f0(x)`.
    fn drift(&self, x: &[T; N]) -> [T; N];
    /// The control matrix `G(x)`, `N` rows of `M`.
    fn control_matrix(&self, x: &[T; N]) -> [[T; M]; N];
    /// The disturbance matrix `E(x)`, `N` rows of `K`.
    fn disturbance_matrix(&self, x: &[T; N]) -> [[T; K]; N];
    /// Bounds of the control.
    fn control_bounds(&self) -> Bounds<T, M>;
    /// Bounds of the disturbance.
    fn disturbance_bounds(&self) -> Bounds<T, K>;
}

/// `p^T B`: the coefficient of each input in `p · f`.
fn coefficients<T: Float, const N: usize, const M: usize>(b: &[[T; M]; N], p: &[T; N]) -> [T; M] {
    let mut c = [T::zero(); M];
    for (row, pi) in b.iter().zip(p) {
        for (cj, bij) in c.iter_mut().zip(row) {
            *cj = *cj + *pi * *bij;
        }
    }
    c
}

/// The input in `bounds` that optimizes `c · v` as `role` says. Where a coefficient is exactly
/// zero every value is optimal; the midpoint is returned (no needless full actuation).
pub fn bang_bang<T: Float, const M: usize>(c: &[T; M], bounds: &Bounds<T, M>, role: Role) -> [T; M] {
    let two = T::one() + T::one();
    let mut v = [T::zero(); M];
    for (((vj, cj), lo), hi) in v.iter_mut().zip(c).zip(&bounds.lo).zip(&bounds.hi) {
        let mid = (*lo + *hi) / two;
        // Written as selects (no data-dependent jumps): gradients' signs are unpredictable.
        let (pos, neg) = match role {
            Role::Maximize => (*hi, *lo),
            Role::Minimize => (*lo, *hi),
            Role::Absent => (mid, mid),
        };
        let w = if *cj > T::zero() { pos } else { mid };
        *vj = if *cj < T::zero() { neg } else { w };
    }
    v
}

/// `opt over the box of c · v`, as `role` says (`Absent`: the value at the midpoint).
fn optimal_term<T: Float, const M: usize>(c: &[T; M], bounds: &Bounds<T, M>, role: Role) -> T {
    let two = T::one() + T::one();
    let mut sum = T::zero();
    for ((cj, lo), hi) in c.iter().zip(&bounds.lo).zip(&bounds.hi) {
        let (a, b) = (*cj * *lo, *cj * *hi);
        sum = sum
            + match role {
                Role::Maximize => a.max(b),
                Role::Minimize => a.min(b),
                Role::Absent => (a + b) / two,
            };
    }
    sum
}

/// The control that optimizes `p · f(x, u, d)` as `role` says: bang-bang from the sign of
/// `p^T G(x)`. With `p = ∇V` and `role = Maximize` this is the safest control of an avoid game.
pub fn optimal_control<T, S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    x: &[T; N],
    p: &[T; N],
    role: Role,
) -> [T; M]
where
    T: Float,
    S: ControlAffine<T, N, M, K>,
{
    bang_bang(
        &coefficients(&model.control_matrix(x), p),
        &model.control_bounds(),
        role,
    )
}

/// The disturbance that optimizes `p · f(x, u, d)` as `role` says.
pub fn optimal_disturbance<T, S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    x: &[T; N],
    p: &[T; N],
    role: Role,
) -> [T; K]
where
    T: Float,
    S: ControlAffine<T, N, M, K>,
{
    bang_bang(
        &coefficients(&model.disturbance_matrix(x), p),
        &model.disturbance_bounds(),
        role,
    )
}

/// `H(x, p) = p · f0(x) + opt_u p^T G u + opt_d p^T E d`, in closed form.
pub fn hamiltonian<T, S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    x: &[T; N],
    p: &[T; N],
    control: Role,
    disturbance: Role,
) -> T
where
    T: Float,
    S: ControlAffine<T, N, M, K>,
{
    let drift = model.drift(x).iter().zip(p).fold(T::zero(), |s, (f, pi)| s + *f * *pi);
    drift
        + optimal_term(
            &coefficients(&model.control_matrix(x), p),
            &model.control_bounds(),
            control,
        )
        + optimal_term(
            &coefficients(&model.disturbance_matrix(x), p),
            &model.disturbance_bounds(),
            disturbance,
        )
}

/// `f(x, u, d) = f0(x) + G(x) u + E(x) d`, for simulation.
pub fn dynamics<T, S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    x: &[T; N],
    u: &[T; M],
    d: &[T; K],
) -> [T; N]
where
    T: Float,
    S: ControlAffine<T, N, M, K>,
{
    let mut f = model.drift(x);
    let g = model.control_matrix(x);
    let e = model.disturbance_matrix(x);
    for ((fi, gi), ei) in f.iter_mut().zip(&g).zip(&e) {
        *fi = *fi
            + gi.iter().zip(u).fold(T::zero(), |s, (a, b)| s + *a * *b)
            + ei.iter().zip(d).fold(T::zero(), |s, (a, b)| s + *a * *b);
    }
    f
}

/// Upper bound of `|∂H/∂p_i|` at `x` over all inputs: `|f0_i| + Σ_j |G_ij| max|u_j| +
/// Σ_k |E_ik| max|d_k|`. These are the Lax–Friedrichs dissipation coefficients.
pub fn max_abs_partials<T, S, const N: usize, const M: usize, const K: usize>(model: &S, x: &[T; N]) -> [T; N]
where
    T: Float,
    S: ControlAffine<T, N, M, K>,
{
    let ub = model.control_bounds();
    let db = model.disturbance_bounds();
    let umax: [T; M] = core::array::from_fn(|j| {
        let lo = ub.lo.get(j).copied().unwrap_or(T::zero());
        let hi = ub.hi.get(j).copied().unwrap_or(T::zero());
        lo.abs().max(hi.abs())
    });
    let dmax: [T; K] = core::array::from_fn(|k| {
        let lo = db.lo.get(k).copied().unwrap_or(T::zero());
        let hi = db.hi.get(k).copied().unwrap_or(T::zero());
        lo.abs().max(hi.abs())
    });
    let mut a = model.drift(x);
    let g = model.control_matrix(x);
    let e = model.disturbance_matrix(x);
    for ((ai, gi), ei) in a.iter_mut().zip(&g).zip(&e) {
        *ai = ai.abs()
            + gi.iter().zip(&umax).fold(T::zero(), |s, (g, m)| s + g.abs() * *m)
            + ei.iter().zip(&dmax).fold(T::zero(), |s, (e, m)| s + e.abs() * *m);
    }
    a
}

#[cfg(test)]
mod tests;
