//! The state grid: node-centred axes, row-major storage (last axis fastest).

use reachtab_tables::Axis;

/// A grid of 1 to `MAX_DIMS` axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    axes: Vec<Axis>,
    strides: Vec<usize>,
    len: usize,
}

impl Grid {
    /// A grid over validated axes (each with `n >= 2`, `lo < hi`, finite; the product fits).
    pub fn new(axes: Vec<Axis>) -> Self {
        let mut strides = vec![0; axes.len()];
        let mut s = 1usize;
        for (st, a) in strides.iter_mut().zip(&axes).rev() {
            *st = s;
            s *= a.n as usize;
        }
        Self { axes, strides, len: s }
    }
    /// The axes.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }
    /// Number of axes.
    pub fn ndim(&self) -> usize {
        self.axes.len()
    }
    /// Total nodes.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether the grid has no nodes (never true for a valid grid).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Nodes per axis.
    pub fn shape(&self) -> Vec<u64> {
        self.axes.iter().map(|a| a.n).collect()
    }
    /// Index step of each axis in the flat array.
    pub fn strides(&self) -> &[usize] {
        &self.strides
    }
    /// Spacing of each axis.
    pub fn spacing(&self) -> Vec<f64> {
        self.axes.iter().map(Axis::spacing).collect()
    }
    /// Period of each periodic axis.
    pub fn periods(&self) -> Vec<Option<f64>> {
        self.axes.iter().map(|a| a.periodic.then_some(a.hi - a.lo)).collect()
    }
    /// Writes the coordinates of flat node `index` into `x`.
    pub fn coords(&self, mut index: usize, x: &mut [f64]) {
        for ((xk, a), &st) in x.iter_mut().zip(&self.axes).zip(&self.strides) {
            let i = index / st;
            index -= i * st;
            *xk = a.node(i as u64);
        }
    }
    /// Evaluates `f` at every node (in parallel; each node independently, so the result does
    /// not depend on the thread count).
    pub fn tabulate(&self, f: impl Fn(&[f64]) -> f64 + Sync) -> Vec<f32> {
        use rayon::prelude::*;
        let last = self.axes.last().map_or(1, |a| a.n as usize);
        let mut out = vec![0.0f32; self.len];
        out.par_chunks_mut(last).enumerate().for_each(|(row, chunk)| {
            let mut x = vec![0.0; self.ndim()];
            for (j, v) in chunk.iter_mut().enumerate() {
                self.coords(row * last + j, &mut x);
                *v = f(&x) as f32;
            }
        });
        out
    }
}
