//! Semi-Lagrangian steps for max-over-time solves (`solve.scheme = "semi_lagrangian"`):
//!
//! V(x, τ + Δτ) = max(l(x), ext_u ext_d V(Φ_Δτ(x, u, d), τ)),
//!
//! with Φ the flow of the model under inputs held for the step (fourth-order Runge–Kutta in
//! sub-steps), u over a few levels of each control's box (`CONTROL_LEVELS` per axis, both ends
//! included), d over the corners of the disturbance box, and V read at the foot by a
//! Catmull–Rom (cubic) interpolation clamped to the range of the 2^N nodes around the foot.
//!
//! Why: a max-over-time value has a kink along trajectories that circle the origin of the error
//! (the Dubins car orbiting a stationary planner); the dynamics neither carry it away nor
//! sharpen it, so the viscosity of the finite-difference schemes (all those tried) raises the
//! bottom of that valley a little per step, without end (docs/fastrack.md, the exact case). A
//! cubic foot read smooths a kink far less, and the clamp keeps it from inventing new extrema
//! (no over- or undershoot beyond the nodes it reads).
//!
//! The control picks its input first and the disturbance answers it (the disturbance sees the
//! control's choice for the whole step): the discrete game can only favour the disturbance,
//! so the value errs on the side of a larger bound. Fewer control levels make it larger still.
//!
//! Each node's new value reads only the old grid, so a step is the same for any thread count.
//! The feet depend on the node alone and are computed once: `nodes x candidates x N` floats.

use super::nan_max;
use crate::grid::Grid;
use crate::ode::rk4_step;
use rayon::prelude::*;
use reachtab_runtime::Role;
use reachtab_runtime::models::{ControlAffine, dynamics};

/// Levels of each control axis tried per step (both ends of its box and evenly between).
pub(crate) const CONTROL_LEVELS: usize = 5;

/// Nodes per parallel task.
const CHUNK: usize = 4096;

/// The input candidates for one box: `levels` values per axis (one where the role is absent
/// or the box is a point), all combinations.
fn candidates<const D: usize>(lo: &[f32; D], hi: &[f32; D], role: Role, levels: usize) -> Vec<[f32; D]> {
    let per_axis: Vec<Vec<f32>> = (0..D)
        .map(|k| {
            if role == Role::Absent || lo[k] == hi[k] {
                vec![0.5 * (lo[k] + hi[k])]
            } else {
                (0..levels).map(|i| lo[k] + (hi[k] - lo[k]) * i as f32 / (levels - 1) as f32).collect()
            }
        })
        .collect();
    let mut out = vec![[0.0f32; D]];
    for (k, vals) in per_axis.iter().enumerate() {
        out = out
            .iter()
            .flat_map(|c| {
                vals.iter().map(move |&v| {
                    let mut c = *c;
                    c[k] = v;
                    c
                })
            })
            .collect();
    }
    out
}

/// Catmull–Rom weights of the nodes at -1, 0, 1, 2 for a point at `t` in [0, 1].
#[inline(always)]
fn catmull_rom(t: f32) -> [f32; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [0.5 * (-t3 + 2.0 * t2 - t), 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0), 0.5 * (-3.0 * t3 + 4.0 * t2 + t), 0.5 * (t3 - t2)]
}

/// The tensor-product sum of `w` over the nodes at `offs`: the first N - 1 axes' 4^(N-1)
/// combinations, each a 4-tap sum along the last axis (contiguous away from a wrap).
#[inline(always)]
fn gather<const N: usize>(v: &[f32], offs: &[[usize; 4]; N], w: &[[f32; 4]; N]) -> f32 {
    let (o, wl) = (&offs[N - 1], &w[N - 1]);
    let mut s = 0.0;
    for t in 0..1usize << (2 * (N - 1)) {
        let (mut base, mut wt, mut r) = (0usize, 1.0f32, t);
        for k in (0..N - 1).rev() {
            base += offs[k][r & 3];
            wt *= w[k][r & 3];
            r >>= 2;
        }
        s += wt * (wl[0] * v[base + o[0]] + wl[1] * v[base + o[1]] + wl[2] * v[base + o[2]] + wl[3] * v[base + o[3]]);
    }
    s
}

/// The extremum a role takes; NaN wins (a divergence must not be hidden).
#[inline(always)]
fn ext(role: Role, a: f32, b: f32) -> f32 {
    if a.is_nan() || b.is_nan() {
        f32::NAN
    } else if role == Role::Maximize {
        a.max(b)
    } else {
        a.min(b)
    }
}

/// A semi-Lagrangian stepper for one grid, model and step length.
pub(crate) struct SemiLagrangian<const N: usize> {
    shape: [usize; N],
    strides: [usize; N],
    periodic: [bool; N],
    roles: (Role, Role),
    controls: usize,
    disturbances: usize,
    /// Feet in index coordinates (periodic axes wrapped into [0, n)): node, then control
    /// candidate, then disturbance candidate, then axis.
    feet: Vec<f32>,
}

impl<const N: usize> SemiLagrangian<N> {
    /// Bytes of the feet for `grid` and `model` (to report, and to refuse a spec before they
    /// are allocated: `problem.rs`).
    pub(crate) fn feet_bytes<S, const M: usize, const K: usize>(model: &S, grid: &Grid, roles: (Role, Role)) -> u128
    where
        S: ControlAffine<f32, N, M, K>,
    {
        let (cb, db) = (model.control_bounds(), model.disturbance_bounds());
        let per =
            candidates(&cb.lo, &cb.hi, roles.0, CONTROL_LEVELS).len() * candidates(&db.lo, &db.hi, roles.1, 2).len();
        grid.len() as u128 * per as u128 * N as u128 * 4
    }

    /// Computes every node's feet for steps of `dt` (in `substeps` RK4 sub-steps).
    pub(crate) fn new<S, const M: usize, const K: usize>(
        model: &S,
        grid: &Grid,
        roles: (Role, Role),
        dt: f64,
        substeps: usize,
    ) -> Self
    where
        S: ControlAffine<f32, N, M, K> + Sync,
    {
        let axes = grid.axes();
        let shape: [usize; N] = std::array::from_fn(|k| axes[k].n as usize);
        let strides: [usize; N] = std::array::from_fn(|k| grid.strides()[k]);
        let periodic: [bool; N] = std::array::from_fn(|k| axes[k].periodic);
        let lo: [f64; N] = std::array::from_fn(|k| axes[k].lo);
        let inv_dx: [f64; N] = std::array::from_fn(|k| 1.0 / axes[k].spacing());
        let (cb, db) = (model.control_bounds(), model.disturbance_bounds());
        let us = candidates(&cb.lo, &cb.hi, roles.0, CONTROL_LEVELS);
        let ds = candidates(&db.lo, &db.hi, roles.1, 2);
        let per = us.len() * ds.len();
        let h = dt / substeps as f64;
        let mut feet = vec![0.0f32; grid.len() * per * N];
        feet.par_chunks_mut(per * N).enumerate().for_each(|(node, out)| {
            let mut xc = [0.0f64; N];
            grid.coords(node, &mut xc);
            for (c, (u, d)) in us.iter().flat_map(|u| ds.iter().map(move |d| (u, d))).enumerate() {
                // The runtime's f(x, u, d) (evaluated in f32, as the tables' models are),
                // integrated in f64 by the studies' RK4 step.
                let f = |x: &[f64; N]| -> [f64; N] {
                    let xs: [f32; N] = std::array::from_fn(|k| x[k] as f32);
                    dynamics(model, &xs, u, d).map(f64::from)
                };
                let mut x = xc;
                for _ in 0..substeps {
                    x = rk4_step(&x, h, f);
                }
                for k in 0..N {
                    let mut c_k = (x[k] - lo[k]) * inv_dx[k];
                    if periodic[k] {
                        c_k = c_k.rem_euclid(shape[k] as f64);
                    }
                    out[c * N + k] = c_k as f32;
                }
            }
        });
        Self { shape, strides, periodic, roles, controls: us.len(), disturbances: ds.len(), feet }
    }

    /// V at index coordinates `c`: clamped Catmull–Rom inside the grid, linear extrapolation
    /// from the two end nodes along an axis the foot has left (as the finite-difference
    /// schemes extrapolate at the boundary; no clamp then).
    #[inline]
    fn read(&self, v: &[f32], c: &[f32]) -> f32 {
        let mut offs = [[0usize; 4]; N];
        let mut w = [[0.0f32; 4]; N];
        let mut corners = [[0usize; 2]; N];
        let mut inside = true;
        for k in 0..N {
            let (n, st, x) = (self.shape[k], self.strides[k], c[k]);
            if self.periodic[k] {
                // x in [0, n] (the feet are wrapped): truncation is the floor.
                let b = x as usize;
                let cw = catmull_rom(x - b as f32);
                let b = b as isize;
                // Taps b - 1 ..= b + 2 lie in [-1, n + 2]: one wrap each way at most, no
                // integer division.
                let ni = n as isize;
                offs[k] = std::array::from_fn(|j| {
                    let t = b - 1 + j as isize;
                    let t = if t < 0 {
                        t + ni
                    } else if t >= ni {
                        t - ni
                    } else {
                        t
                    };
                    t as usize * st
                });
                w[k] = cw;
                corners[k] = [offs[k][1], offs[k][2]];
            } else if x < 0.0 || x > (n - 1) as f32 {
                inside = false;
                let (s, ww) = if x < 0.0 {
                    (0, [1.0 - x, x, 0.0, 0.0])
                } else {
                    let e = x - (n - 1) as f32;
                    (n - 4, [0.0, 0.0, -e, 1.0 + e])
                };
                offs[k] = std::array::from_fn(|j| (s + j) * st);
                w[k] = ww;
            } else {
                // The bracketing cell [b, b + 1]; a tap past an end is the linear
                // extrapolation of the two end nodes, folded into their weights.
                let b = (x as usize).min(n - 2); // x >= 0: truncation is the floor
                let cw = catmull_rom(x - b as f32);
                let s = b.saturating_sub(1).min(n - 4);
                let mut ww = [0.0f32; 4];
                for (j, &cwj) in cw.iter().enumerate() {
                    let tap = b as isize - 1 + j as isize;
                    if tap < 0 {
                        ww[0] += 2.0 * cwj; // v(-1) = 2 v(0) - v(1), and s = 0 here
                        ww[1] -= cwj;
                    } else if tap as usize > n - 1 {
                        ww[n - 1 - s] += 2.0 * cwj; // v(n) = 2 v(n-1) - v(n-2)
                        ww[n - 2 - s] -= cwj;
                    } else {
                        ww[tap as usize - s] += cwj;
                    }
                }
                offs[k] = std::array::from_fn(|j| (s + j) * st);
                w[k] = ww;
                corners[k] = [b * st, (b + 1) * st];
            }
        }
        let value = gather(v, &offs, &w);
        if !inside {
            return value;
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for mask in 0..1usize << N {
            let at: usize = (0..N).map(|k| corners[k][(mask >> k) & 1]).sum();
            lo = lo.min(v[at]);
            hi = hi.max(v[at]);
        }
        if value.is_nan() { value } else { value.clamp(lo, hi) }
    }

    /// One step: `out` = max(l, the value read at the feet in `src`), `l` the target's value.
    /// Returns max |out - src| (NaN if any value is NaN).
    pub(crate) fn step(&self, src: &[f32], out: &mut [f32], l: &[f32]) -> f32 {
        let per = self.controls * self.disturbances;
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, o)| {
                let mut change = 0.0f32;
                for (j, out) in o.iter_mut().enumerate() {
                    let node = c * CHUNK + j;
                    let feet = &self.feet[node * per * N..(node + 1) * per * N];
                    let mut best = f32::NAN;
                    for iu in 0..self.controls {
                        let mut worst = f32::NAN;
                        for id in 0..self.disturbances {
                            let f = &feet[(iu * self.disturbances + id) * N..][..N];
                            let r = self.read(src, f);
                            worst = if id == 0 { r } else { ext(self.roles.1, worst, r) };
                        }
                        best = if iu == 0 { worst } else { ext(self.roles.0, best, worst) };
                    }
                    if !best.is_nan() {
                        best = best.max(l[node]);
                    }
                    *out = best;
                    change = nan_max(change, (best - src[node]).abs());
                }
                change
            })
            .reduce(|| 0.0, nan_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catmull_rom_reproduces_cubics_between_the_middle_nodes() {
        // Catmull–Rom is exact on quadratics (and interpolates the nodes).
        let f = |x: f32| 0.3 * x * x - 1.2 * x + 0.7;
        for t in [0.0f32, 0.25, 0.5, 0.9, 1.0] {
            let w = catmull_rom(t);
            let v: f32 = (0..4).map(|j| w[j] * f(j as f32 - 1.0)).sum();
            assert!((v - f(t)).abs() < 1e-5, "t = {t}: {v} vs {}", f(t));
        }
    }

    #[test]
    fn reads_reproduce_linear_functions_inside_outside_and_across_the_period() {
        // A 6 x 5 x 8 grid, the last axis periodic; V linear in the first two axes and a
        // periodic tabulated profile along the third (read at its nodes only).
        let (shape, periodic) = ([6usize, 5, 8], [false, false, true]);
        let strides = [40usize, 8, 1];
        let sl = SemiLagrangian::<3> {
            shape,
            strides,
            periodic,
            roles: (Role::Minimize, Role::Maximize),
            controls: 1,
            disturbances: 1,
            feet: Vec::new(),
        };
        let prof = [0.0f32, 1.0, 3.0, 2.0, -1.0, 0.5, 4.0, 1.5];
        let f = |i: f32, j: f32, k: usize| 0.7 * i - 1.3 * j + prof[k % 8];
        let v: Vec<f32> = (0..240).map(|n| f((n / 40) as f32, ((n / 8) % 5) as f32, n % 8)).collect();
        for &(i, j) in &[(0.0f32, 0.0f32), (2.3, 1.7), (4.99, 3.2), (5.0, 4.0), (-0.6, 2.0), (6.4, -1.5), (0.2, 0.4)] {
            for k in [0usize, 3, 7] {
                // At k = 7 the cubic's taps 8 and 9 wrap to nodes 0 and 1.
                let got = sl.read(&v, &[i, j, k as f32]);
                let want = f(i, j, k);
                assert!((got - want).abs() < 1e-4, "({i}, {j}, {k}): {got} vs {want}");
            }
        }
        // Between heading nodes the clamp keeps the cubic within its two neighbours' range.
        let mid = sl.read(&v, &[2.0, 2.0, 6.5]);
        let (a, b) = (f(2.0, 2.0, 6), f(2.0, 2.0, 7));
        assert!(mid >= a.min(b) - 1e-5 && mid <= a.max(b) + 1e-5, "{mid} not in [{a}, {b}]");
    }

    #[test]
    fn candidates_span_the_box_and_collapse_points() {
        let c = candidates(&[-1.0f32, 0.0], &[1.0, 0.0], Role::Minimize, 5);
        assert_eq!(c.len(), 5);
        assert_eq!(c[0], [-1.0, 0.0]);
        assert_eq!(c[4], [1.0, 0.0]);
        assert_eq!(candidates(&[-1.0f32, -2.0], &[1.0, 2.0], Role::Maximize, 2).len(), 4);
        assert_eq!(candidates(&[-1.0f32], &[1.0], Role::Absent, 5), vec![[0.0]]);
    }
}
