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

/// The input candidates for one box: `levels` values per axis (one, the midpoint, where the
/// role is absent, the box is a point or the input does not enter: `enters[k]` false), all
/// combinations.
fn candidates<const D: usize>(
    lo: &[f32; D],
    hi: &[f32; D],
    role: Role,
    levels: usize,
    enters: &[bool; D],
) -> Vec<[f32; D]> {
    let per_axis: Vec<Vec<f32>> = (0..D)
        .map(|k| {
            if role == Role::Absent || lo[k] == hi[k] || !enters[k] {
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

/// Bit masks of the state rows each input's column of G (controls) and E (disturbances) has
/// non-zero at some node of `grid` (every node is checked). An input whose role is `Absent`
/// has no rows.
pub(crate) fn input_rows<S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    grid: &Grid,
    roles: (Role, Role),
) -> ([u64; M], [u64; K])
where
    S: ControlAffine<f32, N, M, K> + Sync,
{
    let masks = (0..grid.len())
        .into_par_iter()
        .fold(
            || ([0u64; M], [0u64; K], [0.0f64; N]),
            |(mut cm, mut dm, mut x), node| {
                grid.coords(node, &mut x);
                let xs: [f32; N] = std::array::from_fn(|k| x[k] as f32);
                let (g, e) = (model.control_matrix(&xs), model.disturbance_matrix(&xs));
                for i in 0..N {
                    for j in 0..M {
                        if g[i][j] != 0.0 {
                            cm[j] |= 1 << i;
                        }
                    }
                    for q in 0..K {
                        if e[i][q] != 0.0 {
                            dm[q] |= 1 << i;
                        }
                    }
                }
                (cm, dm, x)
            },
        )
        .map(|(c, d, _)| (c, d))
        .reduce(
            || ([0; M], [0; K]),
            |(c1, d1), (c2, d2)| (std::array::from_fn(|j| c1[j] | c2[j]), std::array::from_fn(|q| d1[q] | d2[q])),
        );
    let keep = |role: Role, m: u64| if role == Role::Absent { 0 } else { m };
    (masks.0.map(|m| keep(roles.0, m)), masks.1.map(|m| keep(roles.1, m)))
}

/// Why `groups` cannot split the steps of a model whose inputs move the rows `masks` says
/// ([`input_rows`]), or `None`: the groups must partition the `N` axes (each at most 4), and
/// every input with a role must enter the rows of one group only (else H is not the sum of the
/// groups' Hamiltonians).
pub(crate) fn split_refusal<const N: usize, const M: usize, const K: usize>(
    masks: &([u64; M], [u64; K]),
    groups: &[Vec<usize>],
) -> Option<String> {
    let mut seen = [false; 64];
    for g in groups {
        if g.is_empty() || g.len() > 4 {
            return Some(format!("each group holds 1 to 4 axes (the cubic reads 4^G nodes), not {}", g.len()));
        }
        for &k in g {
            if k >= N {
                return Some(format!("axis {k} is not an axis of this {N}-dimensional grid"));
            }
            if seen[k] {
                return Some(format!("axis {k} is in two groups"));
            }
            seen[k] = true;
        }
    }
    if let Some(k) = (0..N).find(|&k| !seen[k]) {
        return Some(format!("axis {k} is in no group"));
    }
    let group_of = |row: usize| groups.iter().position(|g| g.contains(&row));
    let spans = |mask: u64| {
        let gs: Vec<usize> = (0..N).filter(|&i| mask >> i & 1 == 1).filter_map(group_of).collect();
        gs.windows(2).any(|w| w[0] != w[1])
    };
    let (cm, dm) = masks;
    let rows = |m: u64| (0..N).filter(|&i| m >> i & 1 == 1).collect::<Vec<_>>();
    if let Some(j) = (0..M).find(|&j| spans(cm[j])) {
        return Some(format!("control {j} moves axes {:?}, which lie in different groups", rows(cm[j])));
    }
    if let Some(q) = (0..K).find(|&q| spans(dm[q])) {
        return Some(format!("disturbance {q} moves axes {:?}, which lie in different groups", rows(dm[q])));
    }
    None
}

/// The groups of a step: `split`, or all axes in one group when it is empty.
pub(crate) fn groups_of(split: &[Vec<usize>], n: usize) -> Vec<Vec<usize>> {
    if split.is_empty() { vec![(0..n).collect()] } else { split.to_vec() }
}

/// The control and disturbance candidates of one group (`rows`: its axes as a bit mask).
fn group_candidates<S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    roles: (Role, Role),
    masks: &([u64; M], [u64; K]),
    rows: u64,
) -> (Vec<[f32; M]>, Vec<[f32; K]>)
where
    S: ControlAffine<f32, N, M, K>,
{
    let (cb, db) = (model.control_bounds(), model.disturbance_bounds());
    let cu: [bool; M] = std::array::from_fn(|j| masks.0[j] & rows != 0);
    let du: [bool; K] = std::array::from_fn(|q| masks.1[q] & rows != 0);
    (candidates(&cb.lo, &cb.hi, roles.0, CONTROL_LEVELS, &cu), candidates(&db.lo, &db.hi, roles.1, 2, &du))
}

/// Bytes of the feet of every group of `split` for `grid` and `model` (`masks` from
/// [`input_rows`]), to report and to refuse a spec before they are allocated (`problem.rs`).
pub(crate) fn feet_bytes<S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    grid: &Grid,
    roles: (Role, Role),
    masks: &([u64; M], [u64; K]),
    split: &[Vec<usize>],
) -> u128
where
    S: ControlAffine<f32, N, M, K>,
{
    groups_of(split, N)
        .iter()
        .map(|g| {
            let rows = g.iter().fold(0u64, |m, &k| m | 1 << k);
            let (us, ds) = group_candidates(model, roles, masks, rows);
            grid.len() as u128 * (us.len() * ds.len() * g.len()) as u128 * 4
        })
        .sum()
}

/// A semi-Lagrangian sub-step on the `G` axes of one group, for one grid, model and step length.
pub(crate) struct SemiLagrangian<const G: usize> {
    shape: [usize; G],
    strides: [usize; G],
    periodic: [bool; G],
    roles: (Role, Role),
    controls: usize,
    disturbances: usize,
    /// Feet in index coordinates along the group's axes (periodic axes wrapped into [0, n)):
    /// node, then control candidate, then disturbance candidate, then group axis.
    feet: Vec<f32>,
}

impl<const G: usize> SemiLagrangian<G> {
    /// Computes every node's feet for steps of `dt` (in `substeps` RK4 sub-steps), moving the
    /// group's `axes` by their rows of f and holding the others.
    pub(crate) fn new<S, const N: usize, const M: usize, const K: usize>(
        model: &S,
        grid: &Grid,
        roles: (Role, Role),
        masks: &([u64; M], [u64; K]),
        axes: [usize; G],
        dt: f64,
        substeps: usize,
    ) -> Self
    where
        S: ControlAffine<f32, N, M, K> + Sync,
    {
        let ax = grid.axes();
        let shape: [usize; G] = std::array::from_fn(|k| ax[axes[k]].n as usize);
        let strides: [usize; G] = std::array::from_fn(|k| grid.strides()[axes[k]]);
        let periodic: [bool; G] = std::array::from_fn(|k| ax[axes[k]].periodic);
        let lo: [f64; G] = std::array::from_fn(|k| ax[axes[k]].lo);
        let inv_dx: [f64; G] = std::array::from_fn(|k| 1.0 / ax[axes[k]].spacing());
        let rows = axes.iter().fold(0u64, |m, &k| m | 1 << k);
        let moves: [bool; N] = std::array::from_fn(|i| rows >> i & 1 == 1);
        let (us, ds) = group_candidates(model, roles, masks, rows);
        let per = us.len() * ds.len();
        let h = dt / substeps as f64;
        let mut feet = vec![0.0f32; grid.len() * per * G];
        feet.par_chunks_mut(per * G).enumerate().for_each(|(node, out)| {
            let mut xc = [0.0f64; N];
            grid.coords(node, &mut xc);
            for (c, (u, d)) in us.iter().flat_map(|u| ds.iter().map(move |d| (u, d))).enumerate() {
                // The runtime's f(x, u, d) (evaluated in f32, as the tables' models are),
                // integrated in f64 by the studies' RK4 step; rows outside the group held.
                let f = |x: &[f64; N]| -> [f64; N] {
                    let xs: [f32; N] = std::array::from_fn(|k| x[k] as f32);
                    let fx = dynamics(model, &xs, u, d);
                    std::array::from_fn(|i| if moves[i] { f64::from(fx[i]) } else { 0.0 })
                };
                let mut x = xc;
                for _ in 0..substeps {
                    x = rk4_step(&x, h, f);
                }
                for k in 0..G {
                    let mut c_k = (x[axes[k]] - lo[k]) * inv_dx[k];
                    if periodic[k] {
                        c_k = c_k.rem_euclid(shape[k] as f64);
                    }
                    out[c * G + k] = c_k as f32;
                }
            }
        });
        Self { shape, strides, periodic, roles, controls: us.len(), disturbances: ds.len(), feet }
    }

    /// The offset of `node` with its coordinates along the group's axes set to 0.
    #[inline(always)]
    fn base(&self, node: usize) -> usize {
        let mut b = node;
        for k in 0..G {
            b -= (node / self.strides[k]) % self.shape[k] * self.strides[k];
        }
        b
    }

    /// V at index coordinates `c` along the group's axes, from the node offset `base`: clamped
    /// Catmull–Rom inside the grid, linear extrapolation from the two end nodes along an axis
    /// the foot has left (as the finite-difference schemes extrapolate at the boundary; no
    /// clamp then).
    #[inline]
    fn read(&self, v: &[f32], base: usize, c: &[f32]) -> f32 {
        let mut offs = [[0usize; 4]; G];
        let mut w = [[0.0f32; 4]; G];
        let mut corners = [[0usize; 2]; G];
        let mut inside = true;
        for k in 0..G {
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
        let v = &v[base..];
        let value = gather(v, &offs, &w);
        if !inside {
            return value;
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for mask in 0..1usize << G {
            let at: usize = (0..G).map(|k| corners[k][(mask >> k) & 1]).sum();
            lo = lo.min(v[at]);
            hi = hi.max(v[at]);
        }
        if value.is_nan() { value } else { value.clamp(lo, hi) }
    }

    /// One sub-step: `out` = the value read at the feet in `src`. When `close` is given (the
    /// last sub-step: `l` the target's value, `start` the value at the step's start) `out` =
    /// max(l, that), and the return is max |out - start| (NaN if any value is NaN); else 0.
    pub(crate) fn step(&self, src: &[f32], out: &mut [f32], close: Option<(&[f32], &[f32])>) -> f32 {
        let per = self.controls * self.disturbances;
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, o)| {
                let mut change = 0.0f32;
                for (j, out) in o.iter_mut().enumerate() {
                    let node = c * CHUNK + j;
                    let base = self.base(node);
                    let feet = &self.feet[node * per * G..(node + 1) * per * G];
                    let mut best = f32::NAN;
                    for iu in 0..self.controls {
                        let mut worst = f32::NAN;
                        for id in 0..self.disturbances {
                            let f = &feet[(iu * self.disturbances + id) * G..][..G];
                            let r = self.read(src, base, f);
                            worst = if id == 0 { r } else { ext(self.roles.1, worst, r) };
                        }
                        best = if iu == 0 { worst } else { ext(self.roles.0, best, worst) };
                    }
                    if let Some((l, start)) = close {
                        if !best.is_nan() {
                            best = best.max(l[node]);
                        }
                        change = nan_max(change, (best - start[node]).abs());
                    }
                    *out = best;
                }
                change
            })
            .reduce(|| 0.0, nan_max)
    }
}

/// One group's sub-step, for the group sizes the reads are built for.
enum Group {
    One(SemiLagrangian<1>),
    Two(SemiLagrangian<2>),
    Three(SemiLagrangian<3>),
    Four(SemiLagrangian<4>),
}

impl Group {
    fn step(&self, src: &[f32], out: &mut [f32], close: Option<(&[f32], &[f32])>) -> f32 {
        match self {
            Group::One(s) => s.step(src, out, close),
            Group::Two(s) => s.step(src, out, close),
            Group::Three(s) => s.step(src, out, close),
            Group::Four(s) => s.step(src, out, close),
        }
    }
}

/// A whole step: the groups' sub-steps in order, then max(l, ·).
pub(crate) struct Steps {
    groups: Vec<Group>,
    scratch: [Vec<f32>; 2],
}

impl Steps {
    /// The feet of every group of `split` (all axes in one group when it is empty; validated by
    /// [`split_refusal`] first; `masks` from [`input_rows`]) for steps of `dt`.
    pub(crate) fn new<S, const N: usize, const M: usize, const K: usize>(
        model: &S,
        grid: &Grid,
        roles: (Role, Role),
        masks: &([u64; M], [u64; K]),
        split: &[Vec<usize>],
        dt: f64,
        substeps: usize,
    ) -> Self
    where
        S: ControlAffine<f32, N, M, K> + Sync,
    {
        let groups: Vec<Group> = groups_of(split, N)
            .iter()
            .map(|g| match g.len() {
                1 => Group::One(SemiLagrangian::new(model, grid, roles, masks, [g[0]], dt, substeps)),
                2 => Group::Two(SemiLagrangian::new(model, grid, roles, masks, [g[0], g[1]], dt, substeps)),
                3 => Group::Three(SemiLagrangian::new(model, grid, roles, masks, [g[0], g[1], g[2]], dt, substeps)),
                4 => {
                    Group::Four(SemiLagrangian::new(model, grid, roles, masks, [g[0], g[1], g[2], g[3]], dt, substeps))
                }
                n => unreachable!("groups of 1 to 4 axes are checked when the problem is made, not {n}"),
            })
            .collect();
        let scratch = std::array::from_fn(|i| if i + 1 < groups.len() { vec![0.0; grid.len()] } else { Vec::new() });
        Self { groups, scratch }
    }

    /// One step from `src` into `out`, `l` the target's value: returns max |out - src|.
    pub(crate) fn step(&mut self, src: &[f32], out: &mut [f32], l: &[f32]) -> f32 {
        let last = self.groups.len() - 1;
        let mut change = 0.0;
        for (i, g) in self.groups.iter().enumerate() {
            // Sub-step i < last writes scratch[i % 2]; sub-step i reads what i - 1 wrote.
            let (s0, s1) = self.scratch.split_at_mut(1);
            let (s0, s1) = (&mut s0[0], &mut s1[0]);
            if i == last {
                let from: &[f32] = match i {
                    0 => src,
                    _ if i % 2 == 1 => s0,
                    _ => s1,
                };
                change = g.step(from, out, Some((l, src)));
            } else {
                let (from, to): (&[f32], &mut [f32]) = match i {
                    0 => (src, s0),
                    _ if i % 2 == 1 => (s0, s1),
                    _ => (s1, s0),
                };
                g.step(from, to, None);
            }
        }
        change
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
                let got = sl.read(&v, 0, &[i, j, k as f32]);
                let want = f(i, j, k);
                assert!((got - want).abs() < 1e-4, "({i}, {j}, {k}): {got} vs {want}");
            }
        }
        // Between heading nodes the clamp keeps the cubic within its two neighbours' range.
        let mid = sl.read(&v, 0, &[2.0, 2.0, 6.5]);
        let (a, b) = (f(2.0, 2.0, 6), f(2.0, 2.0, 7));
        assert!(mid >= a.min(b) - 1e-5 && mid <= a.max(b) + 1e-5, "{mid} not in [{a}, {b}]");
    }

    #[test]
    fn a_group_reads_along_its_own_axes_from_the_node_it_steps() {
        // A 6 x 5 x 8 grid and a group of axis 1 alone: the read moves along axis 1 only, the
        // other coordinates those of the node (base), V linear along axis 1 plus anything in
        // the others.
        let sl = SemiLagrangian::<1> {
            shape: [5],
            strides: [8],
            periodic: [false],
            roles: (Role::Minimize, Role::Maximize),
            controls: 1,
            disturbances: 1,
            feet: Vec::new(),
        };
        let g = |i: usize, k: usize| (i * i) as f32 - 0.5 * k as f32;
        let v: Vec<f32> = (0..240).map(|n| g(n / 40, n % 8) + 0.9 * ((n / 8) % 5) as f32).collect();
        for node in [0usize, 47, 123, 239] {
            let (i, k) = (node / 40, node % 8);
            assert_eq!(sl.base(node), i * 40 + k);
            for j in [0.0f32, 1.5, 3.99, 4.0, -0.7, 5.2] {
                let got = sl.read(&v, sl.base(node), &[j]);
                let want = g(i, k) + 0.9 * j;
                assert!((got - want).abs() < 1e-4, "node {node}, j {j}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn candidates_span_the_box_and_collapse_points() {
        let both = [true, true];
        let c = candidates(&[-1.0f32, 0.0], &[1.0, 0.0], Role::Minimize, 5, &both);
        assert_eq!(c.len(), 5);
        assert_eq!(c[0], [-1.0, 0.0]);
        assert_eq!(c[4], [1.0, 0.0]);
        assert_eq!(candidates(&[-1.0f32, -2.0], &[1.0, 2.0], Role::Maximize, 2, &both).len(), 4);
        assert_eq!(candidates(&[-1.0f32], &[1.0], Role::Absent, 5, &[true]), vec![[0.0]]);
        // An input that does not enter the group's rows collapses to its midpoint.
        assert_eq!(
            candidates(&[-1.0f32, -2.0], &[1.0, 4.0], Role::Maximize, 2, &[true, false]),
            vec![[-1.0, 1.0], [1.0, 1.0]]
        );
    }
}
