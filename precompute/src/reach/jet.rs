//! Second-order jets: a value with its gradient and Hessian in `N` variables, propagated
//! through arithmetic by the chain rule. Over `f64` they give a function's derivatives at a
//! point; over [`Interval`] they give enclosures of the value, gradient and Hessian over a
//! whole box (each operation is an interval extension of its derivative formula), which is
//! what the Lagrange remainder of a linearization needs.

use super::interval::Interval;
use core::ops::{Add, Mul, Neg, Sub};

/// The scalar arithmetic a jet needs.
pub trait Scalar: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self> {
    /// The constant `x`.
    fn cst(x: f64) -> Self;
    /// `sin`.
    fn sin(self) -> Self;
    /// `cos`.
    fn cos(self) -> Self;
    /// `1 / x` (an interval holding 0 gives the unbounded interval).
    fn recip(self) -> Self;
    /// Exactly zero.
    fn is_zero(&self) -> bool;
}

impl Scalar for f64 {
    fn cst(x: f64) -> Self {
        x
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn recip(self) -> Self {
        1.0 / self
    }
    fn is_zero(&self) -> bool {
        *self == 0.0
    }
}

impl Scalar for Interval {
    fn cst(x: f64) -> Self {
        Interval::point(x)
    }
    fn sin(self) -> Self {
        Interval::sin(&self)
    }
    fn cos(self) -> Self {
        Interval::cos(&self)
    }
    fn recip(self) -> Self {
        Interval::recip(&self)
    }
    fn is_zero(&self) -> bool {
        Interval::is_zero(self)
    }
}

/// `f`, `∇f` and `∇²f` (symmetric; the full square is kept for simple loops).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<S, const N: usize> {
    /// The value.
    pub v: S,
    /// The gradient.
    pub g: [S; N],
    /// The Hessian.
    pub h: [[S; N]; N],
}

impl<S: Scalar, const N: usize> Jet<S, N> {
    /// No gradient and no Hessian.
    fn is_constant(&self) -> bool {
        self.g.iter().all(S::is_zero) && self.h.iter().flatten().all(S::is_zero)
    }

    /// Every part multiplied by `c` (the product rule with a constant, in the same operation
    /// order: `a * c` for each part).
    fn times(mut self, c: S) -> Self {
        self.v = self.v * c;
        for (g, row) in self.g.iter_mut().zip(self.h.iter_mut()) {
            *g = *g * c;
            for h in row.iter_mut() {
                *h = *h * c;
            }
        }
        self
    }

    /// A constant.
    pub fn cst(x: f64) -> Self {
        Self { v: S::cst(x), g: [S::cst(0.0); N], h: [[S::cst(0.0); N]; N] }
    }

    /// Variable `i` with value `x`.
    pub fn var(x: S, i: usize) -> Self {
        let mut j = Self { v: x, g: [S::cst(0.0); N], h: [[S::cst(0.0); N]; N] };
        if let Some(gi) = j.g.get_mut(i) {
            *gi = S::cst(1.0);
        }
        j
    }

    /// `φ(self)` for a scalar function with `φ(v)`, `φ'(v)`, `φ''(v)` given.
    fn compose(&self, f0: S, f1: S, f2: S) -> Self {
        let mut out = Self { v: f0, g: [S::cst(0.0); N], h: [[S::cst(0.0); N]; N] };
        for i in 0..N {
            out.g[i] = f1 * self.g[i];
            for k in 0..N {
                out.h[i][k] = f1 * self.h[i][k] + f2 * self.g[i] * self.g[k];
            }
        }
        out
    }

    /// `sin`.
    pub fn sin(&self) -> Self {
        let (s, c) = (self.v.sin(), self.v.cos());
        self.compose(s, c, -s)
    }

    /// `cos`.
    pub fn cos(&self) -> Self {
        let (s, c) = (self.v.sin(), self.v.cos());
        self.compose(c, -s, -c)
    }

    /// `1 / x`.
    pub fn recip(&self) -> Self {
        let r = self.v.recip();
        let r2 = r * r;
        self.compose(r, -r2, S::cst(2.0) * r2 * r)
    }

    /// `c x` for a constant `c`.
    pub fn scale(&self, c: f64) -> Self {
        let c = S::cst(c);
        let mut out = *self;
        out.v = c * out.v;
        for i in 0..N {
            out.g[i] = c * out.g[i];
            for k in 0..N {
                out.h[i][k] = c * out.h[i][k];
            }
        }
        out
    }
}

impl<S: Scalar, const N: usize> Scalar for Jet<S, N> {
    fn cst(x: f64) -> Self {
        Jet::cst(x)
    }
    fn sin(self) -> Self {
        Jet::sin(&self)
    }
    fn cos(self) -> Self {
        Jet::cos(&self)
    }
    fn recip(self) -> Self {
        Jet::recip(&self)
    }
    fn is_zero(&self) -> bool {
        self.v.is_zero() && self.is_constant()
    }
}

impl<S: Scalar, const N: usize> Add for Jet<S, N> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self.v = self.v + o.v;
        for i in 0..N {
            self.g[i] = self.g[i] + o.g[i];
            for k in 0..N {
                self.h[i][k] = self.h[i][k] + o.h[i][k];
            }
        }
        self
    }
}

impl<S: Scalar, const N: usize> Sub for Jet<S, N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        self + (-o)
    }
}

impl<S: Scalar, const N: usize> Neg for Jet<S, N> {
    type Output = Self;
    fn neg(mut self) -> Self {
        self.v = -self.v;
        for i in 0..N {
            self.g[i] = -self.g[i];
            for k in 0..N {
                self.h[i][k] = -self.h[i][k];
            }
        }
        self
    }
}

impl<S: Scalar, const N: usize> Mul for Jet<S, N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        // A constant factor (the model's parameters) scales: the same numbers, fewer products.
        if o.is_constant() {
            return self.times(o.v);
        }
        if self.is_constant() {
            return o.times(self.v);
        }
        let mut out = Self { v: self.v * o.v, g: [S::cst(0.0); N], h: [[S::cst(0.0); N]; N] };
        for i in 0..N {
            out.g[i] = self.g[i] * o.v + self.v * o.g[i];
            for k in i..N {
                let x = self.h[i][k] * o.v + self.v * o.h[i][k] + self.g[i] * o.g[k] + o.g[i] * self.g[k];
                out.h[i][k] = x;
                out.h[k][i] = x;
            }
        }
        out
    }
}

impl<S: Scalar, const N: usize> Add<f64> for Jet<S, N> {
    type Output = Self;
    fn add(mut self, o: f64) -> Self {
        self.v = self.v + S::cst(o);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// A function with every operation: `sin(x0) x1 / (2 + cos(x0 x1)) - 3 x1 + x0`.
    fn f<S: Scalar>(x: [Jet<S, 2>; 2]) -> Jet<S, 2> {
        let den = (x[0] * x[1]).cos() + 2.0;
        x[0].sin() * x[1] * den.recip() - x[1].scale(3.0) + x[0]
    }

    fn plain(x: [f64; 2]) -> f64 {
        x[0].sin() * x[1] / (2.0 + (x[0] * x[1]).cos()) - 3.0 * x[1] + x[0]
    }

    #[test]
    fn derivatives_match_finite_differences_and_intervals_enclose_them() {
        let mut r = SplitMix64::new(21);
        for _ in 0..200 {
            let p = [4.0 * r.next_f64() - 2.0, 4.0 * r.next_f64() - 2.0];
            let j = f([Jet::<f64, 2>::var(p[0], 0), Jet::var(p[1], 1)]);
            assert!((j.v - plain(p)).abs() < 1e-12);
            let h = 1e-5;
            for a in 0..2 {
                let mut q = p;
                q[a] += h;
                let mut m = p;
                m[a] -= h;
                let d = (plain(q) - plain(m)) / (2.0 * h);
                assert!((j.g[a] - d).abs() < 1e-7, "gradient {a}: {} vs {d}", j.g[a]);
                for b in 0..2 {
                    let g = |x: [f64; 2]| f([Jet::<f64, 2>::var(x[0], 0), Jet::var(x[1], 1)]).g[b];
                    let d2 = (g(q) - g(m)) / (2.0 * h);
                    assert!((j.h[a][b] - d2).abs() < 1e-6, "hessian {a}{b}: {} vs {d2}", j.h[a][b]);
                }
            }
            // Over a box around p: the interval jet holds the point jets of sampled points.
            let w = 0.3 * r.next_f64();
            let bx = [Interval { lo: p[0] - w, hi: p[0] + w }, Interval { lo: p[1] - w, hi: p[1] + w }];
            let ji = f([Jet::<Interval, 2>::var(bx[0], 0), Jet::var(bx[1], 1)]);
            for _ in 0..20 {
                let s = [p[0] + w * (2.0 * r.next_f64() - 1.0), p[1] + w * (2.0 * r.next_f64() - 1.0)];
                let js = f([Jet::<f64, 2>::var(s[0], 0), Jet::var(s[1], 1)]);
                assert!(ji.v.contains(js.v));
                for a in 0..2 {
                    assert!(ji.g[a].contains(js.g[a]));
                    for b in 0..2 {
                        assert!(ji.h[a][b].contains(js.h[a][b]), "{:?} vs {}", ji.h[a][b], js.h[a][b]);
                    }
                }
            }
        }
    }
}
