//! A cache of the model's pieces `f0(x)`, `G(x)`, `E(x)` on the grid, so the solver does not
//! re-evaluate trigonometry at every node of every stage. Each entry of the pieces is probed
//! for the axes it depends on (evaluating the runtime model itself), and tabulated over just
//! those axes: air3D's `f0_1 = -ve + vp cos x3` becomes a table over x3 alone. Where the
//! tables would exceed one grid of memory, entries are evaluated by the model per node instead.

use crate::grid::Grid;
use reachtab_runtime::models::{Bounds, ControlAffine, Parts};

/// How one entry of the pieces varies over the grid.
#[derive(Debug, Clone)]
struct Entry {
    /// Table index step per axis (0 where the entry does not depend on the axis).
    strides: Vec<usize>,
    /// Whether it depends on the last (row) axis.
    along_row: bool,
    /// Values over the axes it depends on, row-major in grid axis order.
    table: Vec<f32>,
}

/// Tabulated or directly evaluated model pieces.
pub(crate) struct Coefficients<'m, S, const N: usize, const M: usize, const K: usize> {
    model: &'m S,
    /// `None`: evaluate the model per node.
    entries: Option<Vec<Entry>>,
    nodes: Vec<Vec<f32>>,
    pub control_bounds: Bounds<f32, M>,
    pub disturbance_bounds: Bounds<f32, K>,
}

/// Number of scalar entries in `Parts<_, N, M, K>`.
pub(crate) const fn entry_count(n: usize, m: usize, k: usize) -> usize {
    n + n * m + n * k
}

fn flatten<const N: usize, const M: usize, const K: usize>(p: &Parts<f32, N, M, K>, out: &mut [f32]) {
    let mut it = out.iter_mut();
    for v in p.drift.iter().chain(p.control.iter().flatten()).chain(p.disturbance.iter().flatten()) {
        if let Some(o) = it.next() {
            *o = *v;
        }
    }
}

impl<'m, S, const N: usize, const M: usize, const K: usize> Coefficients<'m, S, N, M, K>
where
    S: ControlAffine<f32, N, M, K> + Sync,
{
    pub(crate) const ENTRIES: usize = entry_count(N, M, K);

    /// Probes and tabulates the model's pieces on `grid`, then checks the tables against the
    /// model at every node: an entry whose dependence the probe missed (a saturation that
    /// acts at one node of an axis, say) is tabulated over the whole grid instead, so the
    /// cache always equals the model node by node, bit for bit.
    pub(crate) fn new(model: &'m S, grid: &Grid) -> Self {
        let nodes: Vec<Vec<f32>> = grid.axes().iter().map(|a| (0..a.n).map(|i| a.node(i) as f32).collect()).collect();
        let mut masks = probe(model, &nodes);
        let shape: Vec<usize> = grid.axes().iter().map(|a| a.n as usize).collect();
        let build = |masks: &[[bool; N]]| {
            let total: usize = masks
                .iter()
                .map(|m| m.iter().zip(&shape).filter(|(d, _)| **d).map(|(_, n)| n).product::<usize>())
                .sum();
            (total <= grid.len()).then(|| {
                masks.iter().enumerate().map(|(e, mask)| tabulate_entry(model, &nodes, &shape, mask, e)).collect()
            })
        };
        let entries = build(&masks);
        let mut c = Self {
            model,
            entries,
            nodes: nodes.clone(),
            control_bounds: model.control_bounds(),
            disturbance_bounds: model.disturbance_bounds(),
        };
        let missed = c.mismatched(grid);
        if missed.iter().any(|m| *m) {
            for (mask, _) in masks.iter_mut().zip(&missed).filter(|(_, m)| **m) {
                *mask = [true; N];
            }
            c.entries = build(&masks);
        }
        c
    }

    /// The entries whose cached value differs from the model's (bit for bit) at some node.
    fn mismatched(&self, grid: &Grid) -> Vec<bool> {
        use rayon::prelude::*;
        if self.entries.is_none() {
            return vec![false; Self::ENTRIES];
        }
        let shape: Vec<usize> = grid.axes().iter().map(|a| a.n as usize).collect();
        let row_len = shape[N - 1];
        (0..grid.len() / row_len)
            .into_par_iter()
            .fold(
                || (vec![false; Self::ENTRIES], vec![vec![0.0f32; row_len]; Self::ENTRIES], vec![None; Self::ENTRIES]),
                |(mut bad, mut rows, mut konst), row| {
                    let mut lead = [0usize; N];
                    let mut r = row;
                    for k in (0..N - 1).rev() {
                        lead[k] = r % shape[k];
                        r /= shape[k];
                    }
                    self.fill_row(&lead[..N - 1], row_len, &mut rows, &mut konst);
                    let mut want = vec![0.0f32; Self::ENTRIES];
                    for i in 0..row_len {
                        lead[N - 1] = i;
                        let x: [f32; N] = std::array::from_fn(|k| self.nodes[k][lead[k]]);
                        flatten(&Parts::of(self.model, &x), &mut want);
                        for (e, (b, w)) in bad.iter_mut().zip(&want).enumerate() {
                            *b |= Self::entry_at(&rows, &konst, e, i).to_bits() != w.to_bits();
                        }
                    }
                    (bad, rows, konst)
                },
            )
            .map(|(bad, _, _)| bad)
            .reduce(|| vec![false; Self::ENTRIES], |a, b| a.iter().zip(&b).map(|(x, y)| *x || *y).collect())
    }

    /// The same pieces evaluated per node (as for grids whose tables would be too large).
    #[cfg(test)]
    pub(crate) fn untabulated(self) -> Self {
        Self { entries: None, ..self }
    }

    /// Whether the pieces are tabulated (rather than evaluated per node).
    pub(crate) fn tabulated(&self) -> bool {
        self.entries.is_some()
    }

    /// Fills, for the row whose leading indices are `lead` (the first N-1 axes), each entry
    /// `e`: `konst[e] = Some(v)` where it is constant along the row, else `out[e][i]` with
    /// its value at node `i`. `out` holds `ENTRIES` slices of the row's length.
    /// Only the first `len` values of each row are written (rows may be longer).
    pub(crate) fn fill_row(&self, lead: &[usize], len: usize, out: &mut [Vec<f32>], konst: &mut [Option<f32>]) {
        self.fill_rows(lead, 1, len, out, konst);
    }

    /// [`fill_row`](Self::fill_row) for `g` consecutive rows along axis N-2, starting at the
    /// row whose leading indices are `lead` (the kernel's row groups): `konst[e] = Some(v)`
    /// where the entry is constant over all of them, else `out[e][s * len + i]` for node `i`
    /// of the group's row `s`. `fill_row` is the case `g = 1`.
    pub(crate) fn fill_rows(
        &self,
        lead: &[usize],
        g: usize,
        len: usize,
        out: &mut [Vec<f32>],
        konst: &mut [Option<f32>],
    ) {
        // The axis the group's rows run along (g > 1 needs N >= 2).
        let a = N.saturating_sub(2);
        match &self.entries {
            Some(entries) => {
                for ((entry, row), k) in entries.iter().zip(out.iter_mut()).zip(konst.iter_mut()) {
                    let base: usize = lead.iter().zip(&entry.strides).map(|(i, s)| i * s).sum();
                    let step = if g > 1 { entry.strides[a] } else { 0 };
                    if !entry.along_row && step == 0 {
                        *k = Some(entry.table[base]);
                        continue;
                    }
                    *k = None;
                    for (sub, dst) in row[..g * len].chunks_mut(len).enumerate() {
                        let at = base + sub * step;
                        if entry.along_row {
                            dst.copy_from_slice(&entry.table[at..at + len]);
                        } else {
                            dst.fill(entry.table[at]);
                        }
                    }
                }
            }
            None => {
                konst.fill(None);
                let mut x = [0.0f32; N];
                for (k, &i) in lead.iter().enumerate() {
                    x[k] = self.nodes[k][i];
                }
                for sub in 0..g {
                    if g > 1 {
                        x[a] = self.nodes[a][lead[a] + sub];
                    }
                    for i in 0..len {
                        x[N - 1] = self.nodes[N - 1][i];
                        let p = Parts::of(self.model, &x);
                        let values =
                            p.drift.iter().chain(p.control.iter().flatten()).chain(p.disturbance.iter().flatten());
                        for (row, v) in out.iter_mut().zip(values) {
                            row[sub * len + i] = *v;
                        }
                    }
                }
            }
        }
    }

    /// Entry `e` at node `i` of a row filled by `fill_row`.
    #[inline(always)]
    pub(crate) fn entry_at(rows: &[Vec<f32>], konst: &[Option<f32>], e: usize, i: usize) -> f32 {
        match konst[e] {
            Some(c) => c,
            None => rows[e][i],
        }
    }

    /// The pieces at one node, from row arrays filled by `fill_row`.
    #[inline(always)]
    pub(crate) fn parts_at(rows: &[Vec<f32>], konst: &[Option<f32>], i: usize) -> Parts<f32, N, M, K> {
        let at = |e| Self::entry_at(rows, konst, e, i);
        Parts {
            drift: std::array::from_fn(at),
            control: std::array::from_fn(|k| std::array::from_fn(|j| at(N + k * M + j))),
            disturbance: std::array::from_fn(|k| std::array::from_fn(|q| at(N + N * M + k * K + q))),
        }
    }
}

/// Which axes each entry depends on. An entry is taken to be independent of axis k when
/// sweeping x_k over all its nodes never changes its value (bit for bit) at a spread of
/// states; [`Coefficients::new`] then checks the guess at every node.
fn probe<S, const N: usize, const M: usize, const K: usize>(model: &S, nodes: &[Vec<f32>]) -> Vec<[bool; N]>
where
    S: ControlAffine<f32, N, M, K>,
{
    let count = entry_count(N, M, K);
    let mut masks = vec![[false; N]; count];
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut pick = |len: usize| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % len as u64) as usize
    };
    let mut a = vec![0.0f32; count];
    let mut b = vec![0.0f32; count];
    for _ in 0..32 {
        let x: [f32; N] = std::array::from_fn(|k| nodes[k][pick(nodes[k].len())]);
        flatten(&Parts::of(model, &x), &mut a);
        for (k, axis) in nodes.iter().enumerate() {
            let mut y = x;
            for node in axis {
                y[k] = *node;
                flatten(&Parts::of(model, &y), &mut b);
                for (m, (va, vb)) in masks.iter_mut().zip(a.iter().zip(&b)) {
                    if va.to_bits() != vb.to_bits() {
                        m[k] = true;
                    }
                }
            }
        }
    }
    masks
}

fn tabulate_entry<S, const N: usize, const M: usize, const K: usize>(
    model: &S,
    nodes: &[Vec<f32>],
    shape: &[usize],
    mask: &[bool; N],
    e: usize,
) -> Entry
where
    S: ControlAffine<f32, N, M, K>,
{
    // Strides over the masked axes, row-major.
    let mut strides = vec![0usize; N];
    let mut size = 1usize;
    for k in (0..N).rev() {
        if mask[k] {
            strides[k] = size;
            size *= shape[k];
        }
    }
    let mut table = vec![0.0f32; size];
    let mut flat = vec![0.0f32; entry_count(N, M, K)];
    let mut idx = [0usize; N];
    for v in table.iter_mut() {
        let x: [f32; N] = std::array::from_fn(|k| nodes[k][idx[k]]);
        flatten(&Parts::of(model, &x), &mut flat);
        *v = flat[e];
        // Advance the masked multi-index, last axis fastest.
        for k in (0..N).rev() {
            if !mask[k] {
                continue;
            }
            idx[k] += 1;
            if idx[k] < shape[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    Entry { strides, along_row: mask[N - 1], table }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reachtab_runtime::models::{Air3d, DubinsCar, PlanarPointMass};
    use reachtab_tables::Axis;

    fn grid3() -> Grid {
        Grid::new(vec![
            Axis::bounded(-6.0, 20.0, 9),
            Axis::bounded(-10.0, 10.0, 7),
            Axis::periodic(0.0, std::f64::consts::TAU, 8),
        ])
    }

    /// The leading indices (axes 0..N-1) of row `row`.
    fn lead_of(grid: &Grid, row: usize) -> Vec<usize> {
        let n = grid.ndim();
        let mut lead = vec![0usize; n - 1];
        let mut r = row;
        for k in (0..n - 1).rev() {
            let len = grid.axes()[k].n as usize;
            lead[k] = r % len;
            r /= len;
        }
        lead
    }

    /// Every node's cached pieces equal the model evaluated there, bit for bit.
    fn check_against_model<S, const N: usize, const M: usize, const K: usize>(model: &S, grid: &Grid)
    where
        S: ControlAffine<f32, N, M, K> + Sync,
    {
        let c = Coefficients::new(model, grid);
        let row_len = grid.axes()[N - 1].n as usize;
        let mut rows = vec![vec![0.0f32; row_len]; Coefficients::<S, N, M, K>::ENTRIES];
        let mut konst = vec![None; Coefficients::<S, N, M, K>::ENTRIES];
        let mut x64 = vec![0.0; N];
        for row in 0..grid.len() / row_len {
            let lead = lead_of(grid, row);
            c.fill_row(&lead, row_len, &mut rows, &mut konst);
            for i in 0..row_len {
                grid.coords(row * row_len + i, &mut x64);
                let x: [f32; N] = std::array::from_fn(|k| {
                    grid.axes()[k].node(if k == N - 1 { i as u64 } else { lead[k] as u64 }) as f32
                });
                let want = Parts::of(model, &x);
                let got = Coefficients::<S, N, M, K>::parts_at(&rows, &konst, i);
                assert_eq!(got, want, "row {row} node {i}");
            }
        }
        // Row groups of up to 3 rows along axis N-2 (clipped at each line's end), from the
        // tables and evaluated per node, equal the rows one at a time.
        if N < 2 {
            return;
        }
        let direct = Coefficients::new(model, grid).untabulated();
        let line = grid.axes()[N - 2].n as usize;
        let mut group = vec![vec![0.0f32; 3 * row_len]; Coefficients::<S, N, M, K>::ENTRIES];
        let mut gk = vec![None; Coefficients::<S, N, M, K>::ENTRIES];
        for cc in [&c, &direct] {
            let mut row = 0;
            while row < grid.len() / row_len {
                let g = 3.min(line - row % line);
                let mut lead = lead_of(grid, row);
                cc.fill_rows(&lead, g, row_len, &mut group, &mut gk);
                for sub in 0..g {
                    lead[N - 2] = (row + sub) % line;
                    c.fill_row(&lead, row_len, &mut rows, &mut konst);
                    for i in 0..row_len {
                        let want = Coefficients::<S, N, M, K>::parts_at(&rows, &konst, i);
                        let got = Coefficients::<S, N, M, K>::parts_at(&group, &gk, sub * row_len + i);
                        assert_eq!(got, want, "group at row {row}, sub-row {sub}, node {i}");
                    }
                }
                row += g;
            }
        }
    }

    #[test]
    fn air3d_pieces_are_tabulated_over_their_own_axes() {
        let m = Air3d { evader_speed: 5.0f32, pursuer_speed: 4.0, evader_turn_rate: 1.0, pursuer_turn_rate: 0.5 };
        let nodes: Vec<Vec<f32>> =
            grid3().axes().iter().map(|a| (0..a.n).map(|i| a.node(i) as f32).collect()).collect();
        let masks = probe(&m, &nodes);
        // f0 = (-ve + vp cos x3, vp sin x3, 0); G = (x2, -x1, -1); E = (0, 0, 1).
        let want = [
            [false, false, true],
            [false, false, true],
            [false, false, false],
            [false, true, false],
            [true, false, false],
            [false, false, false],
            [false, false, false],
            [false, false, false],
            [false, false, false],
        ];
        assert_eq!(masks, want);
        let c = Coefficients::new(&m, &grid3());
        assert!(c.tabulated());
        check_against_model(&m, &grid3());
    }

    #[test]
    fn other_models_match_the_model_at_every_node() {
        let d = DubinsCar { speed: 1.0f32, max_turn_rate: 1.5, max_disturbance: 0.1 };
        check_against_model(&d, &grid3());
        let p = PlanarPointMass { max_accel: 1.0f32, max_disturbance: 0.2 };
        let g4 = Grid::new(vec![Axis::bounded(-1.0, 1.0, 4); 4]);
        check_against_model(&p, &g4);
    }

    /// A brake that acts only at one corner node of the grid: sweeping one axis from a
    /// random state almost never sees it, so the check at every node must.
    struct Corner;

    impl ControlAffine<f32, 3, 1, 1> for Corner {
        fn drift(&self, x: &[f32; 3]) -> [f32; 3] {
            [x[1], 0.0, 0.0]
        }
        fn control_matrix(&self, x: &[f32; 3]) -> [[f32; 1]; 3] {
            let corner = x[0] <= -6.0 && x[1] <= -10.0 && x[2] <= 0.0;
            [[0.0], [if corner { 0.0 } else { 1.0 }], [0.0]]
        }
        fn disturbance_matrix(&self, _x: &[f32; 3]) -> [[f32; 1]; 3] {
            [[0.0], [0.0], [1.0]]
        }
        fn control_bounds(&self) -> Bounds<f32, 1> {
            Bounds { lo: [-1.0], hi: [1.0] }
        }
        fn disturbance_bounds(&self) -> Bounds<f32, 1> {
            Bounds { lo: [-1.0], hi: [1.0] }
        }
    }

    #[test]
    fn a_dependence_the_probe_misses_is_caught_at_every_node() {
        let grid =
            Grid::new(vec![Axis::bounded(-6.0, 20.0, 41), Axis::bounded(-10.0, 10.0, 41), Axis::bounded(0.0, 1.0, 41)]);
        let nodes: Vec<Vec<f32>> = grid.axes().iter().map(|a| (0..a.n).map(|i| a.node(i) as f32).collect()).collect();
        // The probe alone takes the corner's entry for a constant ...
        assert_eq!(probe(&Corner, &nodes)[3 + 1], [false; 3]);
        // ... and the cache is still the model at every node.
        check_against_model(&Corner, &grid);
    }
}
