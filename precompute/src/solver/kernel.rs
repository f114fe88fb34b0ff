//! The row kernel: for a group of rows of the grid (a row: all nodes along the last axis; a
//! group: consecutive rows along axis N-2, about 512 nodes), the one-sided derivatives along
//! every axis, the numerical Hamiltonian (Lax–Friedrichs or Godunov) from the runtime's model
//! formulas, and the Runge–Kutta stage update with the mode's post-processing, fused in one
//! pass. Nodes are independent, so groups in parallel give bit-identical results on any
//! number of threads and any group size.

use super::coefficients::Coefficients;
use super::lanes::{Lanes, MAX_W};
use super::schemes::{Eno2, Eno3, HALO, Stencil, Upwind1, Weno5};
use super::settings::Scheme;
use reachtab_runtime::Role;
use reachtab_runtime::models::{
    Bounds, ControlAffine, Parts, Real, hamiltonian_from_parts, max_abs_partials_from_parts, partial_bounds_over_box,
};

/// What the Hamiltonian is restricted to (a tube keeps V from growing).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Clamp {
    None,
    /// `min(H, 0)`: backward reachable tube.
    NonPositive,
}

/// Dissipation coefficients of Lax–Friedrichs, or Godunov's flux (no coefficients).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Alpha<const N: usize> {
    Global([f32; N]),
    Local,
    LocalLocal,
    /// For Hamiltonians separable by axis (checked when the kernel is made).
    Godunov,
}

/// Instruction sets the row loop is compiled for; the best the CPU has is used. Every build
/// gives bit-identical tables (a test checks the ones the CPU runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// Whatever the target's baseline is (SSE2 on x86-64; fused multiply-adds in software).
    Baseline,
    /// AVX2 + FMA: 16-node blocks in two registers, an 8-node tail per row group.
    Avx2,
    /// AVX-512 (F + VL): 16-node blocks in one register, an 8-node tail per row group
    /// (before row groups, specs/air3d.toml: 0.71 s against 0.96 s with AVX2 on 2 threads).
    Avx512,
}

impl Simd {
    /// Lower-case name (`baseline`, `avx2`, `avx512`), as `REACHTAB_SIMD` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Baseline => "baseline",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }
}

/// Post-processing after a full step, per node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum TargetOp {
    None,
    /// `V = min(V, l)` (tube by value).
    Min,
    /// `V = max(V, l)` (max over time).
    Max,
}

/// One Runge–Kutta stage over a block of rows: `out = a u + b (src + dt L(src))`, where `u`
/// is `old` or, if `None`, `out`'s own values before the stage (in place).
#[derive(Clone, Copy)]
pub(crate) struct Stage<'a> {
    /// The stage's input grid (whole).
    pub src: &'a [f32],
    /// The step's starting value if it is not `out` itself (whole grid).
    pub old: Option<&'a [f32]>,
    /// Row index of `out`'s first row.
    pub first_row: usize,
    pub a: f32,
    pub b: f32,
    pub dt: f32,
    /// For the last stage of a step: the mode's post-processing and the time-to-reach record.
    pub finish: Option<&'a Finish<'a>>,
}

/// Shared, read-only inputs of the last stage of a step.
pub(crate) struct Finish<'a> {
    pub target: Option<(&'a [f32], TargetOp)>,
    /// `g = -sdf(obstacle)`: V is kept at or above it.
    pub obstacle: Option<&'a [f32]>,
    /// Time after the step, for the time-to-reach record.
    pub tau: f32,
}

pub(crate) struct Kernel<'a, 'm, S, const N: usize, const M: usize, const K: usize> {
    pub coef: &'a Coefficients<'m, S, N, M, K>,
    pub shape: [usize; N],
    pub periodic: [bool; N],
    pub inv_dx: [f32; N],
    pub scheme: Scheme,
    pub alpha: Alpha<N>,
    pub roles: (Role, Role),
    pub clamp: Clamp,
    /// Which build of the row loop to run (detected at run time).
    pub simd: Simd,
    /// Nodes a row group aims at ([`GROUP_NODES`]; tests vary it: results do not depend on it).
    pub group_nodes: usize,
}

/// Per-task working memory: O(group length), reused across row groups. Arrays of one kind are
/// stored back to back with stride `lp`, the largest group's length rounded up to whole
/// blocks of `W` (`pl[k * lp + i]`), so every block load is a full one; lanes past the group
/// are ignored.
pub(crate) struct Scratch {
    /// Row length.
    len: usize,
    /// Nodes in the current group (`g * len`).
    glen: usize,
    lp: usize,
    pl: Vec<f32>,
    pr: Vec<f32>,
    coef: Vec<Vec<f32>>,
    konst: Vec<Option<f32>>,
    /// The group's rows, each padded with `HALO` ghost nodes a side (row-axis stencils).
    padded: Vec<f32>,
    /// Row-axis derivatives at every position of `padded` (before they are gathered).
    wide_l: Vec<f32>,
    wide_r: Vec<f32>,
    /// The group's rows with `HALO` rows either side along axis N-2 (its stencils), for
    /// groups within `HALO` rows of that axis' ends (elsewhere they are read from the source).
    around: Vec<f32>,
    ghosts: Vec<Vec<f32>>,
    rate: Vec<f32>,
    lead: Vec<usize>,
}

impl Scratch {
    /// For rows of `row` nodes in groups of up to `group` rows.
    pub(crate) fn new(n: usize, entries: usize, row: usize, group: usize) -> Self {
        let cap = row * group;
        let lp = cap.div_ceil(MAX_W) * MAX_W;
        let wide = group * (row + 2 * HALO);
        Self {
            len: row,
            glen: row,
            lp,
            pl: vec![0.0; n * lp],
            pr: vec![0.0; n * lp],
            coef: vec![vec![0.0; lp]; entries],
            konst: vec![None; entries],
            padded: vec![0.0; wide],
            wide_l: vec![0.0; wide],
            wide_r: vec![0.0; wide],
            around: vec![0.0; (group + 2 * HALO) * row],
            ghosts: vec![vec![0.0; cap]; 2 * HALO + 1],
            rate: vec![0.0; lp],
            lead: vec![0; n],
        }
    }
}

/// Nodes a row group aims at: rows of a short last axis (the 5D car's 17 nodes, air3D's 50)
/// are swept together, so the 16-node blocks run full (17 nodes took two blocks) and the
/// per-row work is shared. 512 is not tuned: it keeps a group's scratch near 100 KB (the 5D
/// car's 40 model entries included).
pub(crate) const GROUP_NODES: usize = 512;

/// Ghost value `d` nodes beyond boundary value `b0` whose inner neighbour is `b1`:
/// linear extrapolation away from zero, so no spurious zero level enters from the boundary.
#[inline(always)]
fn ghost(b0: f32, b1: f32, d: f32) -> f32 {
    let s = if b0 > 0.0 {
        1.0
    } else if b0 < 0.0 {
        -1.0
    } else {
        0.0
    };
    b0 + d * (b0 - b1).abs() * s
}

/// `opt over u in [lo, hi]` of `c u`, as the role says (the runtime's `optimal_term`, one input).
#[inline(always)]
fn optimal_one<const W: usize>(c: Lanes<W>, lo: Lanes<W>, hi: Lanes<W>, role: Role) -> Lanes<W> {
    let (a, b) = (c * lo, c * hi);
    match role {
        Role::Maximize => a.maximum(b),
        Role::Minimize => a.minimum(b),
        Role::Absent => (a + b) * Lanes::HALF,
    }
}

/// Godunov's numerical Hamiltonian for `V_τ = G(∇V)` with `G(p) = Σ_k G_k(p_k)` separable by
/// axis: per axis the maximum of `G_k` over `[p⁻, p⁺]` where `p⁻ <= p⁺`, else the minimum
/// over `[p⁺, p⁻]` (Osher's formula for `V_t + H = 0`, `H = -G`). Each `G_k` is linear in
/// `p_k` on either side of 0 (drift plus bang-bang inputs), so its extremum over an interval
/// lies at an end or at 0, where `G_k(0) = 0`. A NaN derivative or term gives NaN, never a
/// silent 0 or the other side.
#[inline(always)]
fn godunov<const W: usize, const N: usize, const M: usize, const K: usize>(
    parts: &Parts<Lanes<W>, N, M, K>,
    pl: &[Lanes<W>; N],
    pr: &[Lanes<W>; N],
    bounds: (&Bounds<Lanes<W>, M>, &Bounds<Lanes<W>, K>),
    roles: (Role, Role),
) -> Lanes<W> {
    let term = |k: usize, q: Lanes<W>| {
        let mut g = parts.drift[k] * q;
        for j in 0..M {
            g = g + optimal_one(parts.control[k][j] * q, bounds.0.lo[j], bounds.0.hi[j], roles.0);
        }
        for d in 0..K {
            g = g + optimal_one(parts.disturbance[k][d] * q, bounds.1.lo[d], bounds.1.hi[d], roles.1);
        }
        g
    };
    let mut sum = Lanes::<W>::ZERO;
    for k in 0..N {
        let (gl, gr) = (term(k, pl[k]), term(k, pr[k]));
        let mut e = [0.0f32; W];
        for (b, e) in e.iter_mut().enumerate() {
            let (a, c) = (pl[k].0[b], pr[k].0[b]);
            let straddles = (a < 0.0 && c > 0.0) || (c < 0.0 && a > 0.0);
            let (x, y) = (gl.0[b], gr.0[b]);
            *e = if a.is_nan() || c.is_nan() || x.is_nan() || y.is_nan() {
                f32::NAN
            } else if a <= c {
                let m = if x > y { x } else { y };
                if straddles && m < 0.0 { 0.0 } else { m }
            } else {
                let m = if x < y { x } else { y };
                if straddles && m > 0.0 { 0.0 } else { m }
            };
        }
        sum = sum + Lanes(e);
    }
    sum
}

/// Block starts for `n` nodes in blocks of `W`: `0, W, 2W, ...` and, if `W` does not divide
/// `n`, one more block that ends at `n` and overlaps the previous one (its nodes are computed
/// twice, to the same bits). A plain loop over `0..n` left up to `W - 1` nodes to narrow and
/// scalar epilogues, each as costly as a full vector pass of the WENO5 arithmetic.
#[inline(always)]
fn block_starts<const W: usize>(n: usize) -> impl Iterator<Item = usize> {
    let whole = n / W * W;
    (0..whole).step_by(W).chain((whole < n).then(|| n - W))
}

/// Derivatives along a non-row axis: node `i` reads `rows[m][i]`, m = 0..7 (the seven rows
/// i-3..=i+3 along the axis), in fixed blocks of `W` nodes (one vector pass each).
#[inline(always)]
fn sweep<D: Stencil, const W: usize>(rows: [&[f32]; 7], pl: &mut [f32], pr: &mut [f32], inv_dx: f32) {
    let n = pl.len();
    let pr = &mut pr[..n];
    let (r0, r1, r2, r3, r4, r5, r6) =
        (&rows[0][..n], &rows[1][..n], &rows[2][..n], &rows[3][..n], &rows[4][..n], &rows[5][..n], &rows[6][..n]);
    if n < W || !D::BLOCKED {
        for i in 0..n {
            let (l, r) = D::derivatives(&[r0[i], r1[i], r2[i], r3[i], r4[i], r5[i], r6[i]], inv_dx);
            pl[i] = l;
            pr[i] = r;
        }
        return;
    }
    for b in block_starts::<W>(n) {
        let r: [&[f32; W]; 7] = std::array::from_fn(|m| rows[m][b..b + W].try_into().expect("block"));
        let l: &mut [f32; W] = (&mut pl[b..b + W]).try_into().expect("block");
        let q: &mut [f32; W] = (&mut pr[b..b + W]).try_into().expect("block");
        for j in 0..W {
            let (a, c) = D::derivatives(&[r[0][j], r[1][j], r[2][j], r[3][j], r[4][j], r[5][j], r[6][j]], inv_dx);
            l[j] = a;
            q[j] = c;
        }
    }
}

/// Derivatives along the row axis from the row padded with `HALO` ghost nodes each side: the
/// seven shifted views of the padded row are the seven "rows" of [`sweep`].
#[inline(always)]
fn sweep_padded<D: Stencil, const W: usize>(padded: &[f32], pl: &mut [f32], pr: &mut [f32], inv_dx: f32) {
    let n = pl.len();
    let shifted: [&[f32]; 7] = std::array::from_fn(|m| &padded[m..m + n]);
    sweep::<D, W>(shifted, pl, pr, inv_dx);
}

impl<S, const N: usize, const M: usize, const K: usize> Kernel<'_, '_, S, N, M, K>
where
    S: ControlAffine<f32, N, M, K> + Sync,
{
    pub(crate) fn row_len(&self) -> usize {
        self.shape[N - 1]
    }

    /// Row stride (in rows) of axis `k < N - 1`.
    fn row_stride(&self, k: usize) -> usize {
        self.shape[k + 1..N - 1].iter().product()
    }

    fn decompose(&self, mut row: usize, lead: &mut [usize]) {
        for k in (0..N - 1).rev() {
            lead[k] = row % self.shape[k];
            row /= self.shape[k];
        }
    }

    /// Rows per group: as many as make about [`GROUP_NODES`] nodes, at most a line of axis
    /// N-2 (a group's rows are consecutive along it).
    pub(crate) fn group_rows(&self) -> usize {
        if N < 2 { 1 } else { (self.group_nodes / self.row_len()).clamp(1, self.shape[N - 2]) }
    }

    /// One-sided derivatives of `src` along every axis, for the `g` rows from `row` on (one
    /// line of axis N-2: the same leading indices but for that axis, whose index runs on).
    #[inline(always)]
    fn derivatives<D: Stencil, const W: usize>(&self, src: &[f32], row: usize, g: usize, s: &mut Scratch) {
        let len = self.row_len();
        let glen = g * len;
        let lp = s.lp;
        let Scratch { pl, pr, padded, wide_l, wide_r, around, ghosts, lead, .. } = s;
        let at = |r: usize| &src[r * len..r * len + glen];
        let one = |r: usize| &src[r * len..(r + 1) * len];
        // Axes before N-2: every row of the group has the same index on them, so the group
        // shifts as one block (stride `rs` rows).
        for k in 0..N.saturating_sub(2) {
            let (idx, n, rs) = (lead[k] as isize, self.shape[k] as isize, self.row_stride(k) as isize);
            // Fill ghost rows where the stencil leaves a non-periodic axis.
            for (slot, m) in (-(HALO as isize)..=HALO as isize).enumerate() {
                let t = idx + m;
                if (0..n).contains(&t) || self.periodic[k] {
                    continue;
                }
                let (b0, b1, d) = if t < 0 { (0, 1, -t) } else { (n - 1, n - 2, t - (n - 1)) };
                let r0 = at((row as isize + (b0 - idx) * rs) as usize);
                let r1 = at((row as isize + (b1 - idx) * rs) as usize);
                for ((g, &a), &b) in ghosts[slot][..glen].iter_mut().zip(r0).zip(r1) {
                    *g = ghost(a, b, d as f32);
                }
            }
            let mut rows: [&[f32]; 7] = [&[]; 7];
            for (slot, r) in rows.iter_mut().enumerate() {
                let t = idx + slot as isize - HALO as isize;
                *r = if (0..n).contains(&t) {
                    at((row as isize + (t - idx) * rs) as usize)
                } else if self.periodic[k] {
                    at((row as isize + (t.rem_euclid(n) - idx) * rs) as usize)
                } else {
                    &ghosts[slot][..glen]
                };
            }
            sweep::<D, W>(rows, &mut pl[k * lp..k * lp + glen], &mut pr[k * lp..k * lp + glen], self.inv_dx[k]);
        }
        // Axis N-2 (stride one row): the group's rows with HALO rows either side, real,
        // wrapped or ghost, back to back; stencil m of node i is then `base[m * len + i]`.
        // Away from the axis' ends these rows lie in `src` as they are: no copy.
        if N >= 2 {
            let k = N - 2;
            let (j0, n) = (lead[k] as isize, self.shape[k] as isize);
            let first = row as isize - j0; // the line's row 0
            let span = (g + 2 * HALO) * len;
            let inside = j0 >= HALO as isize && j0 + (g + HALO) as isize <= n;
            for (t, dst) in around[..span].chunks_mut(len).enumerate().filter(|_| !inside) {
                let j = j0 + t as isize - HALO as isize;
                if (0..n).contains(&j) {
                    dst.copy_from_slice(one((first + j) as usize));
                } else if self.periodic[k] {
                    dst.copy_from_slice(one((first + j.rem_euclid(n)) as usize));
                } else {
                    let (b0, b1, d) = if j < 0 { (0, 1, -j) } else { (n - 1, n - 2, j - (n - 1)) };
                    let (r0, r1) = (one((first + b0) as usize), one((first + b1) as usize));
                    for ((o, &a), &b) in dst.iter_mut().zip(r0).zip(r1) {
                        *o = ghost(a, b, d as f32);
                    }
                }
            }
            let base: &[f32] =
                if inside { &src[(row - HALO) * len..(row - HALO) * len + span] } else { &around[..span] };
            let rows: [&[f32]; 7] = std::array::from_fn(|m| &base[m * len..m * len + glen]);
            sweep::<D, W>(rows, &mut pl[k * lp..k * lp + glen], &mut pr[k * lp..k * lp + glen], self.inv_dx[k]);
        }
        // The row axis: pad each row with ghost nodes, sweep the padded rows back to back
        // (positions straddling two rows are computed and dropped), gather.
        let stride = len + 2 * HALO;
        for sub in 0..g {
            let r = one(row + sub);
            let p = &mut padded[sub * stride..(sub + 1) * stride];
            p[HALO..HALO + len].copy_from_slice(r);
            for d in 1..=HALO {
                let (lo, hi) = if self.periodic[N - 1] {
                    (r[(len as isize - d as isize).rem_euclid(len as isize) as usize], r[(d - 1) % len])
                } else {
                    (ghost(r[0], r[1], d as f32), ghost(r[len - 1], r[len - 2], d as f32))
                };
                p[HALO - d] = lo;
                p[HALO + len - 1 + d] = hi;
            }
        }
        let span = g * stride - 2 * HALO;
        sweep_padded::<D, W>(&padded[..g * stride], &mut wide_l[..span], &mut wide_r[..span], self.inv_dx[N - 1]);
        let last = (N - 1) * lp;
        for sub in 0..g {
            let (from, to) = (sub * stride, last + sub * len);
            pl[to..to + len].copy_from_slice(&wide_l[from..from + len]);
            pr[to..to + len].copy_from_slice(&wide_r[from..from + len]);
        }
    }

    /// dV/dτ at every node of the `g` rows from `row` on, into `s.rate`. The runtime's
    /// formulas run on blocks of `W` nodes (`Lanes`), which the compiler vectorizes.
    #[inline(always)]
    fn rates<D: Stencil, const W: usize>(&self, src: &[f32], row: usize, g: usize, s: &mut Scratch) {
        let mut lead = std::mem::take(&mut s.lead);
        self.decompose(row, &mut lead);
        s.lead = lead;
        s.glen = g * s.len;
        self.derivatives::<D, W>(src, row, g, s);
        self.coef.fill_rows(&s.lead[..N - 1], g, s.len, &mut s.coef, &mut s.konst);
        // Whole blocks of `W` nodes, then the rest in blocks of 8: a 16-lane build would
        // otherwise waste up to 15 lanes per group.
        let glen = s.glen;
        let wide = if W > 8 { glen / W * W } else { 0 };
        self.rate_blocks::<W>(s, 0, wide);
        self.rate_blocks::<8>(s, wide, glen);
    }

    /// The rates of the nodes `from..to` of the current group in blocks of `W` (the last
    /// block may run past `to` into the padding).
    #[inline(always)]
    fn rate_blocks<const W: usize>(&self, s: &mut Scratch, from: usize, to: usize) {
        let (glen, lp) = (s.glen, s.lp);
        let (cb, dbb) = (&self.coef.control_bounds, &self.coef.disturbance_bounds);
        let mut ub = Bounds { lo: [Lanes::<W>::ZERO; M], hi: [Lanes::ZERO; M] };
        for j in 0..M {
            ub.lo[j] = Lanes::splat(cb.lo[j]);
            ub.hi[j] = Lanes::splat(cb.hi[j]);
        }
        let mut db = Bounds { lo: [Lanes::<W>::ZERO; K], hi: [Lanes::ZERO; K] };
        for q in 0..K {
            db.lo[q] = Lanes::splat(dbb.lo[q]);
            db.hi[q] = Lanes::splat(dbb.hi[q]);
        }
        let scalar_bounds = (&self.coef.control_bounds, &self.coef.disturbance_bounds);
        let (pls, prs) = (&s.pl, &s.pr);
        let (coef, konst) = (&s.coef, &s.konst);
        let mut i0 = from;
        while i0 < to {
            // Entry order as in `Coefficients`: drift, control row by row, disturbance.
            // Loops, not `array::from_fn`, which does not always inline here.
            let at = |e: usize| match konst[e] {
                Some(c) => Lanes::<W>::splat(c),
                None => Lanes::load(&coef[e], i0),
            };
            let mut parts =
                Parts { drift: [Lanes::ZERO; N], control: [[Lanes::ZERO; M]; N], disturbance: [[Lanes::ZERO; K]; N] };
            let (mut pl, mut pr, mut p) = ([Lanes::ZERO; N], [Lanes::ZERO; N], [Lanes::ZERO; N]);
            for k in 0..N {
                parts.drift[k] = at(k);
                for j in 0..M {
                    parts.control[k][j] = at(N + k * M + j);
                }
                for q in 0..K {
                    parts.disturbance[k][q] = at(N + N * M + k * K + q);
                }
                pl[k] = Lanes::load(pls, k * lp + i0);
                pr[k] = Lanes::load(prs, k * lp + i0);
                p[k] = (pl[k] + pr[k]) * Lanes::HALF;
            }
            if let Alpha::Godunov = self.alpha {
                let mut r = godunov(&parts, &pl, &pr, (&ub, &db), self.roles);
                if self.clamp == Clamp::NonPositive {
                    r = Lanes(r.0.map(|v| if v > 0.0 { 0.0 } else { v }));
                }
                s.rate[i0..i0 + W].copy_from_slice(&r.0);
                i0 += W;
                continue;
            }
            let h = hamiltonian_from_parts(&parts, &p, (&ub, &db), self.roles);
            let alpha: [Lanes<W>; N] = match self.alpha {
                Alpha::Godunov => unreachable!("handled above"),
                Alpha::Global(a) => a.map(Lanes::<W>::splat),
                Alpha::Local => max_abs_partials_from_parts(&parts, (&ub, &db)),
                Alpha::LocalLocal => {
                    // Sign tests per input: per node, with the scalar formula.
                    let mut out = [Lanes::ZERO; N];
                    for b in 0..W.min(glen - i0) {
                        let node = Coefficients::<S, N, M, K>::parts_at(coef, konst, i0 + b);
                        let lo = std::array::from_fn(|k| pl[k].0[b].min(pr[k].0[b]));
                        let hi = std::array::from_fn(|k| pl[k].0[b].max(pr[k].0[b]));
                        let a = partial_bounds_over_box(&node, scalar_bounds, self.roles, &lo, &hi);
                        for k in 0..N {
                            out[k].0[b] = a[k];
                        }
                    }
                    out
                }
            };
            let mut r = h;
            for k in 0..N {
                r = r + alpha[k] * Lanes::HALF * (pr[k] - pl[k]);
            }
            if self.clamp == Clamp::NonPositive {
                // Not `f32::min`, which would turn a NaN into 0 and hide a divergence.
                r = Lanes(r.0.map(|v| if v > 0.0 { 0.0 } else { v }));
            }
            s.rate[i0..i0 + W].copy_from_slice(&r.0);
            i0 += W;
        }
    }

    /// One Runge–Kutta stage on the rows of `out` (see [`Stage`]). Returns the largest
    /// |change| of V over the step in these rows when `stage.finish` is set, else 0.
    pub(crate) fn stage_rows(
        &self,
        stage: &Stage<'_>,
        out: &mut [f32],
        ttr: Option<&mut [f32]>,
        s: &mut Scratch,
    ) -> f32 {
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx2 {
            // SAFETY: `simd` is `Avx2` only when the running CPU reported AVX2 and FMA
            // (`is_x86_feature_detected!`, checked when the kernel was made).
            #[allow(unsafe_code)]
            return unsafe { self.stage_rows_avx2(stage, out, ttr, s) };
        }
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx512 {
            // SAFETY: `simd` is `Avx512` only when the running CPU reported AVX-512 F and VL,
            // AVX2 and FMA (see `solver::simd_levels`).
            #[allow(unsafe_code)]
            return unsafe { self.stage_rows_avx512(stage, out, ttr, s) };
        }
        self.stage_rows_any::<16>(stage, out, ttr, s)
    }

    /// The same code compiled for AVX2 + FMA, in blocks of 16 nodes (two registers; 8-node
    /// `Lanes`, padded to 64 bytes, compiled to far slower code here). Results are
    /// bit-identical to the baseline build: Rust never fuses `a * b + c` on its own, the
    /// WENO5 code's explicit fused multiply-adds are correctly rounded everywhere, and lanes
    /// do not reorder arithmetic.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn stage_rows_avx2(&self, stage: &Stage<'_>, out: &mut [f32], ttr: Option<&mut [f32]>, s: &mut Scratch) -> f32 {
        self.stage_rows_any::<16>(stage, out, ttr, s)
    }

    /// The same code for AVX-512, 16 nodes per block.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
    fn stage_rows_avx512(&self, stage: &Stage<'_>, out: &mut [f32], ttr: Option<&mut [f32]>, s: &mut Scratch) -> f32 {
        self.stage_rows_any::<16>(stage, out, ttr, s)
    }

    #[inline(always)]
    fn stage_rows_any<const W: usize>(
        &self,
        stage: &Stage<'_>,
        out: &mut [f32],
        ttr: Option<&mut [f32]>,
        s: &mut Scratch,
    ) -> f32 {
        match self.scheme {
            Scheme::Upwind1 => self.stage_rows_with::<Upwind1, W>(stage, out, ttr, s),
            Scheme::Eno2 => self.stage_rows_with::<Eno2, W>(stage, out, ttr, s),
            Scheme::Eno3 => self.stage_rows_with::<Eno3, W>(stage, out, ttr, s),
            Scheme::Weno5 => self.stage_rows_with::<Weno5, W>(stage, out, ttr, s),
            Scheme::SemiLagrangian => unreachable!("semi-Lagrangian solves do not run the row kernel"),
        }
    }

    #[inline(always)]
    fn stage_rows_with<D: Stencil, const W: usize>(
        &self,
        stage: &Stage<'_>,
        out: &mut [f32],
        mut ttr: Option<&mut [f32]>,
        s: &mut Scratch,
    ) -> f32 {
        let Stage { src, old, first_row, a, b, dt, finish } = *stage;
        let len = self.row_len();
        let (rows, group) = (out.len() / len, self.group_rows());
        let line = if N >= 2 { self.shape[N - 2] } else { 1 };
        let mut max_change = 0.0f32;
        let mut nan_seen = false;
        let mut j = 0;
        while j < rows {
            // A group: up to `group` rows, within this task's rows and one line of axis N-2.
            let row = first_row + j;
            let g = group.min(rows - j).min(line - row % line);
            let (base, glen) = (row * len, g * len);
            let out_row = &mut out[j * len..j * len + glen];
            let ttr_rows = ttr.as_deref_mut().map(|t| &mut t[j * len..j * len + glen]);
            j += g;
            self.rates::<D, W>(src, row, g, s);
            let src_row = &src[base..base + glen];
            let rate = &s.rate[..glen];
            // The step's starting value, kept for the change measure when updating in place.
            let keep = finish.is_some();
            let old_row: &[f32] = match old {
                Some(o) => &o[base..base + glen],
                None if keep => {
                    s.padded[..glen].copy_from_slice(out_row);
                    &s.padded[..glen]
                }
                None => &[],
            };
            // Plain element-wise loops (each vectorizes); the branches are hoisted out.
            if a == 0.0 {
                for ((o, &x), &r) in out_row.iter_mut().zip(src_row).zip(rate) {
                    *o = b * (x + dt * r);
                }
            } else if old.is_some() || keep {
                for (((o, &u), &x), &r) in out_row.iter_mut().zip(old_row).zip(src_row).zip(rate) {
                    *o = a * u + b * (x + dt * r);
                }
            } else {
                for ((o, &x), &r) in out_row.iter_mut().zip(src_row).zip(rate) {
                    *o = a * *o + b * (x + dt * r);
                }
            }
            let Some(f) = finish else { continue };
            if let Some((l, op)) = f.target {
                let l = &l[base..base + glen];
                match op {
                    TargetOp::None => {}
                    TargetOp::Min => out_row.iter_mut().zip(l).for_each(|(v, &t)| *v = v.min(t)),
                    TargetOp::Max => out_row.iter_mut().zip(l).for_each(|(v, &t)| *v = v.max(t)),
                }
            }
            if let Some(g) = f.obstacle {
                out_row.iter_mut().zip(&g[base..base + glen]).for_each(|(v, &g)| *v = v.max(g));
            }
            // Largest change, in eight independent lanes so it vectorizes; a NaN anywhere must
            // reach the divergence check, so it is tracked on the side.
            let mut acc = [0.0f32; 8];
            let mut nan = false;
            for (v, u) in out_row.chunks(8).zip(old_row.chunks(8)) {
                for ((a, &v), &u) in acc.iter_mut().zip(v).zip(u) {
                    let c = (v - u).abs();
                    *a = if c > *a { c } else { *a };
                    nan |= c.is_nan();
                }
            }
            let row_max = acc.iter().fold(0.0f32, |m, &a| if a > m { a } else { m });
            max_change = if nan {
                f32::NAN
            } else if row_max > max_change {
                row_max
            } else {
                max_change
            };
            if max_change.is_nan() {
                nan_seen = true;
            }
            if let Some(t) = ttr_rows {
                for (t, &v) in t.iter_mut().zip(out_row.iter()) {
                    if v <= 0.0 && *t == f32::INFINITY {
                        *t = f.tau;
                    }
                }
            }
        }
        if nan_seen { f32::NAN } else { max_change }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use reachtab_runtime::models::{Air3d, DoubleIntegrator, DubinsCar, PlanarPointMass};
    use reachtab_tables::Axis;

    /// One RK1 stage over the whole grid, in tasks of 7 rows, with rows grouped to about
    /// `group_nodes` nodes: the new value and the time-to-reach record.
    fn one_stage<S, const N: usize, const M: usize, const K: usize>(
        model: &S,
        axes: Vec<Axis>,
        alpha: Alpha<N>,
        group_nodes: usize,
        per_node: bool,
    ) -> (Vec<f32>, Vec<f32>)
    where
        S: ControlAffine<f32, N, M, K> + Sync,
    {
        let grid = Grid::new(axes);
        let coef = Coefficients::new(model, &grid);
        assert!(coef.tabulated());
        let coef = if per_node { coef.untabulated() } else { coef };
        let ax = grid.axes();
        let kernel = Kernel {
            coef: &coef,
            shape: std::array::from_fn(|k| ax[k].n as usize),
            periodic: std::array::from_fn(|k| ax[k].periodic),
            inv_dx: std::array::from_fn(|k| (1.0 / ax[k].spacing()) as f32),
            scheme: Scheme::Weno5,
            alpha,
            roles: (Role::Minimize, Role::Maximize),
            clamp: Clamp::None,
            simd: crate::solver::simd_level(),
            group_nodes,
        };
        // A value with kinks and both signs.
        let src: Vec<f32> =
            (0..grid.len()).map(|i| ((i as f32 * 0.37).sin() * 1.3 + (i % 11) as f32 * 0.05) - 0.4).collect();
        let len = kernel.row_len();
        let mut out = vec![0.0f32; grid.len()];
        let mut ttr = vec![f32::INFINITY; grid.len()];
        let finish = Finish { target: Some((&src, TargetOp::Max)), obstacle: None, tau: 0.01 };
        let mut scratch = Scratch::new(N, Coefficients::<S, N, M, K>::ENTRIES, len, kernel.group_rows());
        let task = 7 * len;
        for (t, (o, r)) in out.chunks_mut(task).zip(ttr.chunks_mut(task)).enumerate() {
            let stage =
                Stage { src: &src, old: Some(&src), first_row: 7 * t, a: 0.0, b: 1.0, dt: 0.01, finish: Some(&finish) };
            kernel.stage_rows(&stage, o, Some(r), &mut scratch);
        }
        (out, ttr)
    }

    /// Row groups of any size give the row-by-row kernel's values bit for bit: periodic and
    /// bounded axes N-2, groups cut by task boundaries and line ends, N = 2, 3 and 4, per-node
    /// and tabulated pieces, local-local dissipation (its per-node path) and Godunov's.
    #[test]
    fn row_groups_of_any_size_give_the_same_bits() {
        fn same<const N: usize>(f: impl Fn(usize) -> (Vec<f32>, Vec<f32>)) {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let (v1, t1) = f(1);
            assert!(t1.iter().any(|t| t.is_finite()) && t1.iter().any(|t| t.is_infinite()));
            for g in [37, 100, GROUP_NODES, 1 << 20] {
                let (v, t) = f(g);
                assert_eq!(bits(&v), bits(&v1), "{N}D, group of {g} nodes");
                assert_eq!(bits(&t), bits(&t1), "{N}D, group of {g} nodes (time to reach)");
            }
        }
        let air = Air3d { evader_speed: 5.0f32, pursuer_speed: 4.0, evader_turn_rate: 1.0, pursuer_turn_rate: 0.5 };
        let air_axes = || {
            vec![
                Axis::bounded(-6.0, 20.0, 9),
                Axis::periodic(-10.0, 10.0, 13),
                Axis::periodic(0.0, std::f64::consts::TAU, 20),
            ]
        };
        same::<3>(|g| one_stage(&air, air_axes(), Alpha::Local, g, false));
        same::<3>(|g| one_stage(&air, air_axes(), Alpha::LocalLocal, g, false));
        let pm = PlanarPointMass { max_accel: 1.0f32, max_disturbance: 0.2 };
        let pm_axes = || {
            vec![
                Axis::bounded(-1.0, 1.0, 6),
                Axis::bounded(-1.0, 1.0, 7),
                Axis::periodic(-1.0, 1.0, 5),
                Axis::bounded(-2.0, 2.0, 9),
            ]
        };
        same::<4>(|g| one_stage(&pm, pm_axes(), Alpha::Godunov, g, false));
        same::<4>(|g| one_stage(&pm, pm_axes(), Alpha::Global([1.0, 1.5, 1.0, 1.5]), g, true));
        let di = DoubleIntegrator { max_accel: 1.0f32, max_disturbance: 0.1 };
        let di_axes = || vec![Axis::bounded(-2.0, 2.0, 11), Axis::bounded(-2.0, 2.0, 13)];
        same::<2>(|g| one_stage(&di, di_axes(), Alpha::Local, g, false));
        let car = DubinsCar { speed: 1.0f32, max_turn_rate: 1.5, max_disturbance: 0.1 };
        let car_axes = || vec![Axis::bounded(-1.0, 1.0, 8), Axis::bounded(-1.0, 1.0, 12), Axis::periodic(0.0, 6.3, 19)];
        same::<3>(|g| one_stage(&car, car_axes(), Alpha::Godunov, g, true));
    }

    const W: usize = 8;

    fn lanes(f: impl Fn(usize) -> f32) -> Lanes<W> {
        Lanes(std::array::from_fn(f))
    }

    /// A separable model's pieces at `W` headings, on lanes.
    fn dubins_parts() -> (Parts<Lanes<W>, 3, 1, 2>, Bounds<Lanes<W>, 1>, Bounds<Lanes<W>, 2>) {
        let m = DubinsCar { speed: 1.0f32, max_turn_rate: 1.5, max_disturbance: 0.3 };
        let parts: Vec<Parts<f32, 3, 1, 2>> = (0..W).map(|b| Parts::of(&m, &[0.2, -0.1, 0.8 * b as f32])).collect();
        let p = Parts {
            drift: std::array::from_fn(|k| lanes(|b| parts[b].drift[k])),
            control: std::array::from_fn(|k| [lanes(|b| parts[b].control[k][0])]),
            disturbance: std::array::from_fn(|k| std::array::from_fn(|q| lanes(|b| parts[b].disturbance[k][q]))),
        };
        let (ub, db) = (m.control_bounds(), m.disturbance_bounds());
        let ub = Bounds { lo: [Lanes::splat(ub.lo[0])], hi: [Lanes::splat(ub.hi[0])] };
        let db = Bounds { lo: db.lo.map(Lanes::splat), hi: db.hi.map(Lanes::splat) };
        (p, ub, db)
    }

    /// Consistency: with p⁻ = p⁺ = p, Godunov's flux is the Hamiltonian itself.
    #[test]
    fn godunov_is_the_hamiltonian_where_both_sides_agree() {
        let (parts, ub, db) = dubins_parts();
        let roles = (Role::Minimize, Role::Maximize);
        for s in [-1.3f32, -0.2, 0.0, 0.7] {
            let p: [Lanes<W>; 3] =
                [lanes(|b| s + 0.1 * b as f32), lanes(|b| 0.4 - 0.2 * b as f32), lanes(|b| s * b as f32)];
            let g = godunov(&parts, &p, &p, (&ub, &db), roles);
            let h = hamiltonian_from_parts(&parts, &p, (&ub, &db), roles);
            for b in 0..W {
                assert!((g.0[b] - h.0[b]).abs() <= 1e-6 * (1.0 + h.0[b].abs()), "{} vs {}", g.0[b], h.0[b]);
            }
        }
    }

    /// Each axis term's extremum over [p⁻, p⁺], against a dense scan of the interval, and the
    /// valley case: where only the minimizing turn rate acts on the heading, a minimum of V in
    /// the heading (p⁻ < 0 < p⁺) gets rate 0 (Lax–Friedrichs would raise it).
    #[test]
    fn godunov_takes_each_terms_extremum_over_the_derivative_interval() {
        let (parts, ub, db) = dubins_parts();
        let roles = (Role::Minimize, Role::Maximize);
        let zero = [Lanes::<W>::ZERO; 3];
        let term = |k: usize, q: f32, b: usize| {
            let mut p = [0.0f32; 3];
            p[k] = q;
            let pick = |a: &Lanes<W>| a.0[b];
            let one = Parts {
                drift: parts.drift.each_ref().map(pick),
                control: parts.control.each_ref().map(|r| r.each_ref().map(pick)),
                disturbance: parts.disturbance.each_ref().map(|r| r.each_ref().map(pick)),
            };
            let ub1 = Bounds { lo: [ub.lo[0].0[b]], hi: [ub.hi[0].0[b]] };
            let db1 = Bounds { lo: db.lo.map(|l| l.0[b]), hi: db.hi.map(|h| h.0[b]) };
            hamiltonian_from_parts(&one, &p, (&ub1, &db1), roles)
        };
        for (lo, hi) in [(-0.8f32, 0.5f32), (0.5, -0.8), (0.2, 0.9), (0.9, 0.2), (-0.9, -0.1), (-0.1, -0.9)] {
            for k in 0..3 {
                let (mut pl, mut pr) = (zero, zero);
                pl[k] = Lanes::splat(lo);
                pr[k] = Lanes::splat(hi);
                let g = godunov(&parts, &pl, &pr, (&ub, &db), roles);
                for b in 0..W {
                    let (a, c) = (lo.min(hi), lo.max(hi));
                    let zero_inside = (a < 0.0 && c > 0.0).then_some(0.0);
                    let qs = (0..=1000).map(|i| a + (c - a) * i as f32 / 1000.0).chain(zero_inside);
                    let scan = qs.map(|q| term(k, q, b));
                    let want = if lo <= hi { scan.fold(f32::MIN, f32::max) } else { scan.fold(f32::MAX, f32::min) };
                    assert!((g.0[b] - want).abs() < 1e-5, "axis {k} [{lo}, {hi}] lane {b}: {} vs {want}", g.0[b]);
                }
            }
        }
        let (mut pl, mut pr) = (zero, zero);
        pl[2] = Lanes::splat(-0.6);
        pr[2] = Lanes::splat(0.4);
        assert_eq!(godunov(&parts, &pl, &pr, (&ub, &db), roles).0, [0.0; W]);
        let (mut pl, mut pr) = (zero, zero);
        pl[0] = Lanes::splat(f32::NAN);
        pr[0] = Lanes::splat(0.4);
        assert!(godunov(&parts, &pl, &pr, (&ub, &db), roles).0.iter().all(|v| v.is_nan()));
    }
}
