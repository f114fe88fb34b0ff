//! Zonotopes `{c + G β | β ∈ [-1, 1]^m}` and interval matrices, with every operation an
//! enclosure of its exact result: floating-point rounding is bounded (a dot product of length
//! `k` is within `γ_k Σ |a_i b_i|` of its exact value, `γ_k = k u / (1 - k u)`, `u = 2^-53`)
//! and added as an axis-aligned box.

use super::interval::Interval;
use nalgebra::{DMatrix, DVector};

/// Why a set could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SetError {
    /// Shapes that do not fit together.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// A NaN or infinite entry.
    #[error("{0} is not finite")]
    NonFinite(&'static str),
}

/// `γ_k`: the relative error bound of a `k`-term dot product, with room for the bound's own
/// rounding (doubled).
pub(crate) fn gamma(k: usize) -> f64 {
    let ku = (k as f64 + 1.0) * f64::EPSILON / 2.0;
    2.0 * ku / (1.0 - ku)
}

/// `Σ_j |g_j|`, the row sums of `|G|` (each sum rounded: callers bound it).
fn abs_row_sums(g: &DMatrix<f64>) -> DVector<f64> {
    let n = g.nrows();
    let mut s = vec![0.0f64; n];
    for col in g.as_slice().chunks_exact(n.max(1)) {
        for (a, x) in s.iter_mut().zip(col) {
            *a += x.abs();
        }
    }
    DVector::from_vec(s)
}

/// Girard's choice among the columns of `y`: the `keep` columns with the largest
/// `‖g‖₁ - ‖g‖∞`, measured in coordinates scaled by the set's own extent (so that it does not
/// depend on the units, metres against radians), are kept; the rest boxed. Both lists in
/// column order.
fn girard_split(y: &DMatrix<f64>, keep: usize) -> (Vec<usize>, Vec<usize>) {
    let n = y.nrows();
    let scale = abs_row_sums(y).map(|x| if x > 0.0 { 1.0 / x } else { 0.0 });
    let mut idx: Vec<(f64, usize)> = y
        .as_slice()
        .chunks_exact(n.max(1))
        .enumerate()
        .map(|(j, c)| {
            let (mut sum, mut max) = (0.0f64, 0.0f64);
            for (x, s) in c.iter().zip(scale.iter()) {
                let v = x.abs() * s;
                sum += v;
                max = max.max(v);
            }
            (sum - max, j)
        })
        .collect();
    let split = idx.len().saturating_sub(keep);
    // Ties broken by column, so that the choice does not depend on the selection algorithm.
    let mut is_kept = vec![true; idx.len()];
    if split > 0 {
        idx.select_nth_unstable_by(split - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for p in &idx[..split] {
            is_kept[p.1] = false;
        }
    }
    let (kept, boxed): (Vec<usize>, Vec<usize>) = (0..idx.len()).partition(|&j| is_kept[j]);
    (boxed, kept)
}

/// A zonotope: centre `c` (n) and generators `G` (n x m).
#[derive(Clone, Debug, PartialEq)]
pub struct Zonotope {
    c: DVector<f64>,
    g: DMatrix<f64>,
}

/// An interval matrix in midpoint-radius form: every matrix `M` with `|M - mid| <= rad`
/// entrywise.
#[derive(Clone, Debug, PartialEq)]
pub struct IntervalMatrix {
    /// Midpoints.
    pub mid: DMatrix<f64>,
    /// Radii (non-negative).
    pub rad: DMatrix<f64>,
}

/// The frame of [`Zonotope::reduce_girard_in`]: an invertible n x n matrix `t` (columns its
/// axes), its computed inverse and the bound of how far a generator `g` is from `t y`,
/// `y = fl(t⁻¹ g)`, computed once for every reduction in it.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    axes: DMatrix<f64>,
    inverse: DMatrix<f64>,
    abs: DMatrix<f64>,
    /// `D` with `|g - t fl(T g)| <= D |g|` entrywise, `T` the stored inverse: `g - t fl(T g)
    /// = (I - t T) g - t δ` with `|δ| <= γ_n |T| |g|`, and `|I - t T|` bounded by its
    /// computed value plus `γ_{n+1} (I + |t| |T|)`.
    deviation: DMatrix<f64>,
}

impl Frame {
    /// The frame with axes `t` (square, finite and invertible).
    pub fn new(t: DMatrix<f64>) -> Result<Self, SetError> {
        let n = t.nrows();
        if t.ncols() != n {
            return Err(SetError::Dimension(format!("a {} x {} frame", n, t.ncols())));
        }
        if !t.iter().all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("a frame axis"));
        }
        let inverse = t.clone().try_inverse().ok_or_else(|| SetError::Dimension("a singular frame".into()))?;
        if !inverse.iter().all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("a frame's inverse"));
        }
        let abs = t.abs();
        let eye = DMatrix::<f64>::identity(n, n);
        let product = &abs * inverse.abs();
        let residual = (&eye - &t * &inverse).abs();
        let deviation = (residual + (&eye + &product) * gamma(n + 1) + &product * gamma(n))
            .map(|x: f64| (x * (1.0 + gamma(2 * n + 2))).next_up());
        Ok(Self { axes: t, inverse, abs, deviation })
    }

    /// The axes, as columns.
    pub fn axes(&self) -> &DMatrix<f64> {
        &self.axes
    }
}

impl IntervalMatrix {
    /// The point matrix `m`.
    pub fn point(m: DMatrix<f64>) -> Self {
        let rad = DMatrix::zeros(m.nrows(), m.ncols());
        Self { mid: m, rad }
    }

    /// Every matrix with entries in `[-r, r]`.
    pub fn symmetric(rows: usize, cols: usize, r: f64) -> Self {
        Self { mid: DMatrix::zeros(rows, cols), rad: DMatrix::from_element(rows, cols, r.abs()) }
    }

    /// Entry `(i, j)` as an interval.
    pub fn entry(&self, i: usize, j: usize) -> Interval {
        let (m, r) = (self.mid[(i, j)], self.rad[(i, j)]);
        Interval::new((m - r).next_down(), (m + r).next_up()).unwrap_or(Interval::ENTIRE)
    }

    /// Every sum `A + B` of members.
    pub fn add(&self, o: &Self) -> Self {
        let mid = &self.mid + &o.mid;
        // The midpoint sum's rounding (half a unit of |mid|) goes into the radius.
        let rad = (&self.rad + &o.rad + mid.abs() * f64::EPSILON).map(|x| x.next_up());
        Self { mid, rad }
    }

    /// Every product `A B` of members.
    pub fn mul(&self, o: &Self) -> Self {
        let k = self.mid.ncols();
        let mid = &self.mid * &o.mid;
        let (am, bm) = (self.mid.abs(), o.mid.abs());
        let spread = &am * &o.rad + &self.rad * &bm + &self.rad * &o.rad;
        let rounding = (&am * &bm) * gamma(k);
        let rad = (spread + rounding).map(|x| x * (1.0 + gamma(3 * k)));
        Self { mid, rad }
    }

    /// Every product `s A` with `s` in the interval.
    pub fn scale(&self, s: Interval) -> Self {
        let (sm, sr) = (s.mid(), s.rad());
        let mid = &self.mid * sm;
        let rad = (&self.rad * sm.abs() + self.mid.abs() * sr + &self.rad * sr + mid.abs() * f64::EPSILON)
            .map(|x| x * (1.0 + gamma(4)));
        Self { mid, rad }
    }
}

impl Zonotope {
    /// From a centre and generators (columns).
    pub fn new(c: DVector<f64>, g: DMatrix<f64>) -> Result<Self, SetError> {
        if g.nrows() != c.len() {
            return Err(SetError::Dimension(format!("centre of {} and generators of {} rows", c.len(), g.nrows())));
        }
        if !c.iter().chain(g.iter()).all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("a zonotope's entry"));
        }
        Ok(Self { c, g })
    }

    /// The box with these sides (a generator per side of non-zero width).
    pub fn from_intervals(sides: &[Interval]) -> Result<Self, SetError> {
        if !sides.iter().all(Interval::is_finite) {
            return Err(SetError::NonFinite("a box side"));
        }
        let n = sides.len();
        let c = DVector::from_iterator(n, sides.iter().map(Interval::mid));
        let mut g = DMatrix::zeros(n, 0);
        for (i, s) in sides.iter().enumerate() {
            let r = (s.hi - c[i]).max(c[i] - s.lo);
            if r > 0.0 {
                let last = g.ncols();
                g = g.insert_column(last, 0.0);
                g[(i, last)] = r.next_up();
            }
        }
        Ok(Self { c, g })
    }

    /// The point `c`.
    pub fn point(c: DVector<f64>) -> Self {
        let n = c.len();
        Self { c, g: DMatrix::zeros(n, 0) }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.c.len()
    }

    /// Centre.
    pub fn center(&self) -> &DVector<f64> {
        &self.c
    }

    /// Generators, one per column.
    pub fn generators(&self) -> &DMatrix<f64> {
        &self.g
    }

    /// Number of generators over the dimension.
    pub fn order(&self) -> f64 {
        self.g.ncols() as f64 / self.dim().max(1) as f64
    }

    /// `Σ_j |g_j|`: the box radius of the generators.
    fn abs_sum(&self) -> DVector<f64> {
        abs_row_sums(&self.g)
    }

    /// Appends the box `[-r, r]` (a generator per non-zero side).
    fn with_box(mut self, r: &DVector<f64>) -> Self {
        let n = self.dim();
        let nz: Vec<usize> = (0..n).filter(|&i| r[i] > 0.0).collect();
        if nz.is_empty() {
            return self;
        }
        let m = self.g.ncols();
        self.g = self.g.resize_horizontally(m + nz.len(), 0.0);
        for (k, &i) in nz.iter().enumerate() {
            self.g[(i, m + k)] = r[i];
        }
        self
    }

    /// `{M x | x ∈ Z}` for a point matrix `M` (k x n).
    pub fn linear_map(&self, m: &DMatrix<f64>) -> Result<Self, SetError> {
        self.interval_map(&IntervalMatrix::point(m.clone()))
    }

    /// `{M x | M ∈ 𝐌, x ∈ Z}` enclosed: `mid(𝐌) Z ⊕ [-r, r]`, `r = rad(𝐌) (|c| + Σ |g_j|)`,
    /// plus the rounding of `mid(𝐌) Z`.
    pub fn interval_map(&self, m: &IntervalMatrix) -> Result<Self, SetError> {
        if m.mid.ncols() != self.dim() {
            return Err(SetError::Dimension(format!("a {}-column matrix on a {}-set", m.mid.ncols(), self.dim())));
        }
        let c = &m.mid * &self.c;
        let g = &m.mid * &self.g;
        let size = self.c.abs() + self.abs_sum();
        let k = self.dim();
        let r = (&m.rad * &size + (m.mid.abs() * &size) * gamma(k)).map(|x| x * (1.0 + gamma(2 * k + 2)));
        let z = Self { c, g }.with_box(&r);
        if !z.c.iter().chain(z.g.iter()).all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("a mapped zonotope"));
        }
        Ok(z)
    }

    /// `Z ⊕ W = {x + y}`: centres added (rounding enclosed), generators side by side.
    pub fn minkowski_sum(&self, o: &Self) -> Result<Self, SetError> {
        if o.dim() != self.dim() {
            return Err(SetError::Dimension(format!("sum of a {}-set and a {}-set", self.dim(), o.dim())));
        }
        let c = &self.c + &o.c;
        let r = c.abs() * (f64::EPSILON / 2.0);
        let m = self.g.ncols();
        let mut g = self.g.clone().resize_horizontally(m + o.g.ncols(), 0.0);
        g.columns_mut(m, o.g.ncols()).copy_from(&o.g);
        Ok(Self { c, g }.with_box(&r.map(|x| x.next_up())))
    }

    /// `Z ⊕ {v}`.
    pub fn translate(&self, v: &DVector<f64>) -> Result<Self, SetError> {
        self.minkowski_sum(&Self::point(v.clone()))
    }

    /// The smallest box holding the set, one interval per coordinate.
    pub fn interval_hull(&self) -> Vec<Interval> {
        let s = self.abs_sum();
        let k = self.g.ncols();
        (0..self.dim())
            .map(|i| {
                let r = (s[i] * (1.0 + gamma(k))).next_up();
                Interval::new((self.c[i] - r).next_down(), (self.c[i] + r).next_up()).unwrap_or(Interval::ENTIRE)
            })
            .collect()
    }

    /// An upper bound of `max d · x` over the set.
    pub fn support(&self, d: &DVector<f64>) -> f64 {
        let n = self.dim();
        let g = gamma(n);
        let mut s = self.c.dot(d).abs() * g + self.c.dot(d);
        for col in self.g.as_slice().chunks_exact(n.max(1)) {
            let (mut p, mut a) = (0.0, 0.0);
            for (x, y) in col.iter().zip(d.iter()) {
                p += x * y;
                a += (x * y).abs();
            }
            s += p.abs() + a * g;
        }
        s * (1.0 + gamma(self.g.ncols() + 1)) + f64::MIN_POSITIVE
    }

    /// [`Self::support`] of a planar set in each of the unit directions `(cos θ_k, sin θ_k)`,
    /// the same bound computed for all directions in one pass over the generators.
    pub fn supports_planar(&self, directions: &[[f64; 2]]) -> Result<Vec<f64>, SetError> {
        if self.dim() != 2 {
            return Err(SetError::Dimension(format!("planar supports of a {}-set", self.dim())));
        }
        let g2 = gamma(2);
        let (cx, cy) = (self.c[0], self.c[1]);
        let mut s: Vec<f64> = directions
            .iter()
            .map(|d| {
                let cd = cx * d[0] + cy * d[1];
                cd.abs() * g2 + cd
            })
            .collect();
        for col in self.g.as_slice().chunks_exact(2) {
            let (gx, gy) = (col[0], col[1]);
            for (sk, d) in s.iter_mut().zip(directions) {
                let (px, py) = (gx * d[0], gy * d[1]);
                *sk += (px + py).abs() + (px.abs() + py.abs()) * g2;
            }
        }
        let f = 1.0 + gamma(self.g.ncols() + 1);
        Ok(s.into_iter().map(|x| x * f + f64::MIN_POSITIVE).collect())
    }

    /// An enclosure of the convex hull of `Z` and `W`, both with their generators paired in
    /// order: `(c_Z + c_W)/2 + [(G_Z + G_W)/2, (c_Z - c_W)/2, (G_Z - G_W)/2]` (the shorter list
    /// padded with zeros).
    pub fn hull_enclosure(&self, o: &Self) -> Result<Self, SetError> {
        if o.dim() != self.dim() {
            return Err(SetError::Dimension(format!("hull of a {}-set and a {}-set", self.dim(), o.dim())));
        }
        let m = self.g.ncols().max(o.g.ncols());
        let a = self.g.clone().resize_horizontally(m, 0.0);
        let b = o.g.clone().resize_horizontally(m, 0.0);
        let c = (&self.c + &o.c) * 0.5;
        let mut g = DMatrix::zeros(self.dim(), 2 * m + 1);
        g.columns_mut(0, m).copy_from(&((&a + &b) * 0.5));
        g.set_column(m, &((&self.c - &o.c) * 0.5));
        g.columns_mut(m + 1, m).copy_from(&((&a - &b) * 0.5));
        // Every entry above is one rounded addition and an exact halving.
        let size = self.c.abs() + o.c.abs() + self.abs_sum() + o.abs_sum();
        Ok(Self { c, g }.with_box(&(size * (2.0 * f64::EPSILON)).map(|x| x.next_up())))
    }

    /// Generators with exactly one non-zero entry merged per coordinate (one box), and zero
    /// generators dropped: the same set.
    pub fn compact(&self) -> Self {
        let n = self.dim();
        let mut boxed = DVector::zeros(n);
        let mut keep = Vec::new();
        for (j, col) in self.g.column_iter().enumerate() {
            let mut nz = col.iter().enumerate().filter(|(_, x)| **x != 0.0);
            match (nz.next(), nz.next()) {
                (None, _) => {}
                (Some((i, x)), None) => boxed[i] += x.abs(),
                _ => keep.push(j),
            }
        }
        // The merged radii are sums of up to m terms: rounded up by their bound.
        let boxed = boxed.map(|x: f64| (x * (1.0 + gamma(self.g.ncols()))).next_up());
        let g = self.g.select_columns(&keep);
        Self { c: self.c.clone(), g }.with_box(&boxed)
    }

    /// Girard's reduction to at most `order * n` generators (`order >= 1`): the generators with
    /// the smallest `‖g‖₁ - ‖g‖∞` are replaced by their box, the rest kept. Encloses the set.
    pub fn reduce_girard(&self, order: usize) -> Self {
        let n = self.dim();
        let z = self.compact();
        let max = order.max(1) * n;
        if z.g.ncols() <= max {
            return z;
        }
        let (boxed, kept) = girard_split(&z.g, max - n);
        let part = z.g.select_columns(&boxed);
        let r = abs_row_sums(&part).map(|x| (x * (1.0 + gamma(boxed.len()))).next_up());
        Self { c: z.c.clone(), g: z.g.select_columns(&kept) }.with_box(&r)
    }

    /// Girard's reduction with the box taken in the frame `f` (columns `t` its axes): the
    /// selected generators `g_j = t y_j` are replaced by the parallelotope `t [-r, r]`,
    /// `r = Σ |y_j|`, and the criterion is measured on the `y_j`. In the eigenbasis of a stable
    /// linear flow the parallelotope's sides are the flow's modes, which the flow contracts one
    /// by one: boxing there does not compound as an axis-aligned box does under strong
    /// coupling. The rounding of `y_j = t⁻¹ g_j` and of `t [-r, r]` is enclosed by an
    /// axis-aligned box.
    pub fn reduce_girard_in(&self, order: usize, f: &Frame) -> Result<Self, SetError> {
        let n = self.dim();
        let t = &f.axes;
        if t.nrows() != n {
            return Err(SetError::Dimension(format!("a {} x {} frame for a {n}-set", t.nrows(), t.ncols())));
        }
        let z = self.compact();
        let max = order.max(1) * n;
        if z.g.ncols() <= max {
            return Ok(z);
        }
        let y = &f.inverse * &z.g;
        if !y.iter().all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("a generator in the frame"));
        }
        let (boxed, kept) = girard_split(&y, max - n);
        // r = Σ |y_j| and Σ |g_j| over the boxed generators.
        let (mut r, mut sum_g) = (vec![0.0f64; n], vec![0.0f64; n]);
        let (ys, gs) = (y.as_slice(), z.g.as_slice());
        for &j in &boxed {
            let (yj, gj) = (&ys[j * n..(j + 1) * n], &gs[j * n..(j + 1) * n]);
            for ((r, s), (y, g)) in r.iter_mut().zip(sum_g.iter_mut()).zip(yj.iter().zip(gj)) {
                *r += y.abs();
                *s += g.abs();
            }
        }
        let up = 1.0 + gamma(boxed.len());
        let r = DVector::from_iterator(n, r.iter().map(|x| (x * up).next_up()));
        let sum_g = DVector::from_iterator(n, sum_g.iter().map(|x| (x * up).next_up()));
        // Σ |g_j - t y_j| <= D Σ |g_j| (see `Frame::deviation`), and the rounding of t_i r_i.
        let e = (&f.deviation * &sum_g) * (1.0 + gamma(n + 1)) + (&f.abs * &r) * f64::EPSILON;
        let e = e.map(|x: f64| (x * (1.0 + gamma(2 * n + 2))).next_up());
        let m = kept.len();
        let mut g = DMatrix::zeros(n, m + n);
        for (k, &j) in kept.iter().enumerate() {
            g.column_mut(k).copy_from_slice(&gs[j * n..(j + 1) * n]);
        }
        for i in 0..n {
            g.column_mut(m + i).copy_from(&(t.column(i) * r[i]));
        }
        let out = Self { c: z.c.clone(), g }.with_box(&e);
        if !out.g.iter().all(|x| x.is_finite()) {
            return Err(SetError::NonFinite("a reduced zonotope"));
        }
        Ok(out)
    }

    /// The projection onto coordinates `dims` (exact: rows selected).
    pub fn project(&self, dims: &[usize]) -> Result<Self, SetError> {
        if let Some(&d) = dims.iter().find(|&&d| d >= self.dim()) {
            return Err(SetError::Dimension(format!("coordinate {d} of a {}-set", self.dim())));
        }
        Ok(Self { c: self.c.select_rows(dims), g: self.g.select_rows(dims) })
    }

    /// The vertices of a 2D zonotope, counter-clockwise: each generator (pointing into the
    /// upper half-plane) is walked once in order of angle from the lowest vertex. Parallel
    /// generators are merged. Not rounded outward: for drawing and tests; the occupancy
    /// polygons enlarge it.
    pub fn polygon(&self) -> Result<Vec<[f64; 2]>, SetError> {
        if self.dim() != 2 {
            return Err(SetError::Dimension(format!("polygon of a {}-set", self.dim())));
        }
        let mut gens: Vec<[f64; 2]> = self
            .g
            .column_iter()
            .map(|c| if c[1] < 0.0 || (c[1] == 0.0 && c[0] < 0.0) { [-c[0], -c[1]] } else { [c[0], c[1]] })
            .filter(|g| g[0] != 0.0 || g[1] != 0.0)
            .collect();
        gens.sort_by(|a, b| a[1].atan2(a[0]).total_cmp(&b[1].atan2(b[0])));
        // Lowest point: centre minus every generator.
        let mut p = [self.c[0], self.c[1]];
        for g in &gens {
            p[0] -= g[0];
            p[1] -= g[1];
        }
        let mut out = Vec::with_capacity(2 * gens.len());
        for g in gens.iter().chain(gens.iter()) {
            out.push(p);
            let sign = if out.len() <= gens.len() { 2.0 } else { -2.0 };
            p = [p[0] + sign * g[0], p[1] + sign * g[1]];
        }
        if out.is_empty() {
            out.push(p);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn gauss(r: &mut SplitMix64) -> f64 {
        // Sum of uniforms: enough spread for directions and generators.
        (0..4).map(|_| r.next_f64() - 0.5).sum::<f64>()
    }

    fn random_zonotope(r: &mut SplitMix64, n: usize, m: usize) -> Zonotope {
        let c = DVector::from_fn(n, |_, _| 10.0 * gauss(r));
        let g = DMatrix::from_fn(n, m, |_, _| gauss(r));
        Zonotope::new(c, g).unwrap()
    }

    fn direction(r: &mut SplitMix64, n: usize) -> DVector<f64> {
        DVector::from_fn(n, |_, _| gauss(r))
    }

    /// The support function from the definition, in plain arithmetic: `c · d + Σ |g_j · d|`.
    fn exact_support(z: &Zonotope, d: &DVector<f64>) -> f64 {
        z.c.dot(d) + z.g.column_iter().map(|g| g.dot(d).abs()).sum::<f64>()
    }

    /// `a` encloses `b` in `dirs` random directions (support functions, with `tol` relative
    /// slack for the plain arithmetic of `exact_support`); for convex sets this is containment
    /// as the directions grow dense.
    fn encloses(a: &Zonotope, b: &Zonotope, r: &mut SplitMix64, dirs: usize) -> bool {
        (0..dirs).all(|_| {
            let d = direction(r, a.dim());
            a.support(&d) >= exact_support(b, &d) - 1e-12 * (1.0 + exact_support(b, &d).abs())
        })
    }

    /// How far (relative) the support of `a` exceeds `want` in the worst of `dirs` directions.
    fn excess(a: &Zonotope, want: impl Fn(&DVector<f64>) -> f64, r: &mut SplitMix64, dirs: usize) -> f64 {
        (0..dirs)
            .map(|_| {
                let d = direction(r, a.dim());
                let w = want(&d);
                (a.support(&d) - w) / (1.0 + w.abs())
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    #[test]
    fn linear_maps_and_sums_match_their_definitions() {
        let mut r = SplitMix64::new(3);
        for k in 0..200 {
            let (n, m) = (2 + k % 5, 1 + k % 9);
            let z = random_zonotope(&mut r, n, m);
            let w = random_zonotope(&mut r, n, 3);
            let a = DMatrix::from_fn(n + 1, n, |_, _| gauss(&mut r));
            // h_{AZ}(d) = h_Z(A^T d); h_{Z ⊕ W} = h_Z + h_W: enclosing, and tight to 1e-12.
            let az = z.linear_map(&a).unwrap();
            let e = excess(&az, |d| exact_support(&z, &(a.transpose() * d)), &mut r, 50);
            assert!((-1e-12..1e-12).contains(&e), "linear map: {e}");
            let s = z.minkowski_sum(&w).unwrap();
            let e = excess(&s, |d| exact_support(&z, d) + exact_support(&w, d), &mut r, 50);
            assert!((-1e-12..1e-12).contains(&e), "sum: {e}");
            // Interval hull: the support in ±e_i, and every sampled point inside.
            let hull = z.interval_hull();
            for (i, h) in hull.iter().enumerate() {
                let e_i = DVector::from_fn(n, |j, _| if j == i { 1.0 } else { 0.0 });
                assert!((h.hi - exact_support(&z, &e_i)).abs() < 1e-12 * (1.0 + h.hi.abs()));
                assert!((h.lo + exact_support(&z, &(-e_i))).abs() < 1e-12 * (1.0 + h.lo.abs()));
            }
            for _ in 0..20 {
                let beta = DVector::from_fn(m, |_, _| 2.0 * r.next_f64() - 1.0);
                let x = &z.c + &z.g * beta;
                assert!(hull.iter().zip(x.iter()).all(|(h, v)| h.contains(*v)));
            }
        }
    }

    #[test]
    fn an_interval_matrix_map_holds_every_member_matrix() {
        let mut r = SplitMix64::new(5);
        for _ in 0..100 {
            let z = random_zonotope(&mut r, 3, 5);
            let mid = DMatrix::from_fn(3, 3, |_, _| gauss(&mut r));
            let rad = DMatrix::from_fn(3, 3, |_, _| 0.1 * r.next_f64());
            let im = IntervalMatrix { mid: mid.clone(), rad: rad.clone() };
            let mapped = z.interval_map(&im).unwrap();
            for _ in 0..10 {
                // A member matrix at a vertex of the box, and another inside.
                let pick = DMatrix::from_fn(3, 3, |i, j| {
                    mid[(i, j)] + rad[(i, j)] * if r.next_f64() < 0.5 { -1.0 } else { 2.0 * r.next_f64() - 1.0 }
                });
                assert!(encloses(&mapped, &z.linear_map(&pick).unwrap(), &mut r, 30));
            }
        }
        // Products: every product of members lies in the product.
        let a = IntervalMatrix { mid: DMatrix::from_element(2, 2, 1.0), rad: DMatrix::from_element(2, 2, 0.5) };
        let p = a.mul(&a);
        for _ in 0..100 {
            let m = DMatrix::from_fn(2, 2, |_, _| 1.0 + (r.next_f64() - 0.5));
            let q = &m * &m;
            for i in 0..2 {
                for j in 0..2 {
                    assert!(p.entry(i, j).contains(q[(i, j)]));
                }
            }
        }
    }

    /// Girard's reduction in a frame: encloses the set, keeps the order, and stays inside the
    /// frame's box of the set (the parallelotope `t [-r, r]` with `r` the frame coordinates'
    /// extents). In the frame of the set's own dominant directions it is tighter than the
    /// axis-aligned box for a set elongated off the axes.
    #[test]
    fn girard_reduction_in_a_frame_encloses_and_keeps_the_order() {
        let mut r = SplitMix64::new(12);
        let mut worst = 0.0f64;
        for k in 0..200 {
            let n = 2 + k % 5;
            let z = random_zonotope(&mut r, n, 4 * n + k % 7);
            let t = DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } + 0.8 * gauss(&mut r));
            let Some(inv) = t.clone().try_inverse() else { continue };
            for order in [1, 2, 3] {
                let red = z.reduce_girard_in(order, &Frame::new(t.clone()).unwrap()).unwrap();
                assert!(red.g.ncols() <= order * n + n, "{} generators", red.g.ncols());
                assert!(encloses(&red, &z, &mut r, 100), "order {order}");
                // The frame's box of z: t [-ρ, ρ] about c, ρ = Σ |t⁻¹ g_j|.
                let y = &inv * &z.g;
                let rho = DVector::from_fn(n, |i, _| y.row(i).iter().map(|x| x.abs()).sum::<f64>());
                let mut pg = t.clone();
                for (i, mut col) in pg.column_iter_mut().enumerate() {
                    col *= rho[i];
                }
                let fb = Zonotope { c: z.c.clone(), g: pg };
                worst = worst.max(excess(&red, |d| exact_support(&fb, d), &mut r, 50));
            }
        }
        assert!(worst < 1e-9, "{worst}");
        // A thin set along (1, 1): boxed in its own frame its width across is exact (15.6),
        // on the axes the box is a square five times as wide.
        let g = DMatrix::from_fn(2, 40, |i, j| if i == 0 { 1.0 + 0.01 * j as f64 } else { 1.0 - 0.01 * j as f64 });
        let z = Zonotope::new(DVector::zeros(2), g).unwrap();
        let frame = DMatrix::from_row_slice(2, 2, &[1.0, -1.0, 1.0, 1.0]);
        let d = DVector::from_vec(vec![1.0, -1.0]);
        let (own, axes) =
            (z.reduce_girard_in(1, &Frame::new(frame).unwrap()).unwrap().support(&d), z.reduce_girard(1).support(&d));
        let exact = exact_support(&z, &d);
        assert!(own >= exact && own <= exact * (1.0 + 1e-9) && own < 0.25 * axes, "{own} {exact} {axes}");
    }

    #[test]
    fn girard_reduction_encloses_and_keeps_the_order() {
        let mut r = SplitMix64::new(11);
        let mut worst = 0.0f64;
        for k in 0..200 {
            let n = 2 + k % 5;
            let z = random_zonotope(&mut r, n, 4 * n + k % 7);
            for order in [1, 2, 3] {
                let red = z.reduce_girard(order);
                assert!(red.g.ncols() <= order * n, "{} generators", red.g.ncols());
                assert!(encloses(&red, &z, &mut r, 100), "order {order}");
                // Never beyond the set's own box (the reduction's kept generators are each
                // inside their box, the rest is boxed).
                let bx = Zonotope::from_intervals(&z.interval_hull()).unwrap();
                worst = worst.max(excess(&red, |d| exact_support(&bx, d), &mut r, 50));
            }
        }
        assert!(worst < 1e-9, "{worst}");
        // Compacting changes nothing but the generators' grouping.
        let z = Zonotope::new(
            DVector::from_vec(vec![1.0, 2.0]),
            DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.5, 0.0, 0.0, 2.0, 0.0, 0.0]),
        )
        .unwrap();
        let c = z.compact();
        assert_eq!(c.g.ncols(), 2);
        assert!(encloses(&c, &z, &mut r, 50) && encloses(&z, &c, &mut r, 50));
    }

    /// The frame's deviation bound `D |g|` holds `|g - t fl(t⁻¹ g)|` for ill-conditioned
    /// frames, where the residual is far above rounding (the check evaluates `t y` with fused
    /// multiply-adds, its own error below 1e-20 of the entries here).
    #[test]
    fn the_frame_deviation_bounds_the_round_trip_error() {
        let mut r = SplitMix64::new(8);
        let mut tightest = f64::INFINITY;
        for k in 0..300 {
            let n = 2 + k % 5;
            let mut t = DMatrix::from_fn(n, n, |_, _| gauss(&mut r));
            // Columns 0 and 1 nearly parallel: condition numbers up to about 1e9.
            let eps = 10f64.powi(-((k % 10) as i32));
            let c1 = t.column(0) + t.column(1) * eps;
            t.column_mut(1).copy_from(&c1);
            let Ok(f) = Frame::new(t.clone()) else { continue };
            let g = DMatrix::from_fn(n, 40, |_, _| gauss(&mut r));
            let y = &f.inverse * &g;
            let bound = &f.deviation * g.abs();
            for j in 0..g.ncols() {
                for i in 0..n {
                    let ty = (0..n).fold(0.0f64, |a, l| t[(i, l)].mul_add(y[(l, j)], a));
                    let dev = (g[(i, j)] - ty).abs();
                    assert!(dev <= bound[(i, j)], "cond ~1/{eps}: {dev} > {}", bound[(i, j)]);
                    if dev > 1e-12 {
                        tightest = tightest.min(bound[(i, j)] / dev);
                    }
                }
            }
        }
        // The bound is not vacuous: it comes within a factor of 1e4 of an observed deviation.
        assert!(tightest < 1e4, "{tightest}");
    }

    #[test]
    fn planar_supports_are_the_support_in_each_direction() {
        let mut r = SplitMix64::new(5);
        for m in [0, 1, 7, 130] {
            let z = random_zonotope(&mut r, 2, m);
            let dirs: Vec<[f64; 2]> = (0..32).map(|k| [(k as f64 * 0.2).cos(), (k as f64 * 0.2).sin()]).collect();
            let all = z.supports_planar(&dirs).unwrap();
            for (d, s) in dirs.iter().zip(&all) {
                let one = z.support(&DVector::from_row_slice(d));
                assert_eq!(s.to_bits(), one.to_bits(), "{m} generators, direction {d:?}");
            }
        }
        assert!(random_zonotope(&mut r, 3, 4).supports_planar(&[[1.0, 0.0]]).is_err());
    }

    #[test]
    fn the_hull_enclosure_holds_both_sets_and_the_segments_between() {
        let mut r = SplitMix64::new(13);
        for _ in 0..200 {
            let z = random_zonotope(&mut r, 3, 4);
            let m = DMatrix::from_fn(3, 3, |i, j| if i == j { 1.0 } else { 0.0 } + 0.3 * gauss(&mut r));
            let w = z.linear_map(&m).unwrap().translate(&DVector::from_fn(3, |_, _| gauss(&mut r))).unwrap();
            let h = z.hull_enclosure(&w).unwrap();
            assert!(encloses(&h, &z, &mut r, 30) && encloses(&h, &w, &mut r, 30));
            for _ in 0..20 {
                let bz = DVector::from_fn(4, |_, _| 2.0 * r.next_f64() - 1.0);
                let x = &z.c + &z.g * &bz;
                let y = m.clone() * &x + (&w.c - &m * &z.c);
                let lam = r.next_f64();
                let p = &x * lam + &y * (1.0 - lam);
                let d = direction(&mut r, 3);
                assert!(h.support(&d) >= p.dot(&d) - 1e-9);
            }
        }
    }

    #[test]
    fn a_planar_zonotope_polygon_has_its_support() {
        let mut r = SplitMix64::new(17);
        for m in [1, 2, 3, 7] {
            let z = random_zonotope(&mut r, 2, m);
            let v = z.polygon().unwrap();
            assert_eq!(v.len(), 2 * m);
            for _ in 0..200 {
                let d = direction(&mut r, 2);
                let best = v.iter().map(|p| p[0] * d[0] + p[1] * d[1]).fold(f64::NEG_INFINITY, f64::max);
                assert!((best - exact_support(&z, &d)).abs() < 1e-9, "{best} vs {}", exact_support(&z, &d));
            }
            // Counter-clockwise: positive signed area.
            let area: f64 = (0..v.len())
                .map(|i| {
                    let (a, b) = (v[i], v[(i + 1) % v.len()]);
                    a[0] * b[1] - a[1] * b[0]
                })
                .sum();
            assert!(area > 0.0 || m == 1);
        }
    }

    #[test]
    fn bad_shapes_are_errors() {
        let c = DVector::from_vec(vec![0.0, 0.0]);
        assert!(Zonotope::new(c.clone(), DMatrix::zeros(3, 1)).is_err());
        assert!(Zonotope::new(DVector::from_vec(vec![f64::NAN, 0.0]), DMatrix::zeros(2, 1)).is_err());
        let z = Zonotope::point(c);
        assert!(z.linear_map(&DMatrix::zeros(2, 3)).is_err());
        assert!(z.project(&[2]).is_err());
        assert!(Zonotope::point(DVector::zeros(3)).polygon().is_err());
    }
}
