//! Closed intervals of `f64` with outward rounding: every operation's result contains the exact
//! result for every choice of operands in the operand intervals. Rounding is enclosed by
//! stepping each computed bound one unit in the last place outward (a correctly rounded
//! operation is off by at most half a unit); `sin` and `cos`, whose library implementations are
//! not correctly rounded, step four units and clip to `[-1, 1]`.

use core::f64::consts::{FRAC_PI_2, PI, TAU};
use core::ops::{Add, Mul, Neg, Sub};

/// `[lo, hi]` with `lo <= hi`, both finite, or an unbounded enclosure with infinite bounds
/// (a NaN bound never appears: an operation that would make one gives `[-inf, inf]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// One unit in the last place down (up), so that a rounded bound becomes an enclosing one.
fn down(x: f64) -> f64 {
    x.next_down()
}
fn up(x: f64) -> f64 {
    x.next_up()
}

impl Interval {
    /// Everything.
    pub const ENTIRE: Self = Self { lo: f64::NEG_INFINITY, hi: f64::INFINITY };

    /// `[lo, hi]`; `None` unless `lo <= hi` (so neither is NaN).
    pub fn new(lo: f64, hi: f64) -> Option<Self> {
        (lo <= hi).then_some(Self { lo, hi })
    }

    /// `[x, x]`.
    pub fn point(x: f64) -> Self {
        Self::checked(x, x)
    }

    /// `[-r, r]` for `r >= 0`.
    pub fn symmetric(r: f64) -> Self {
        Self::checked(-r.abs(), r.abs())
    }

    /// `[lo, hi]`, or [`Self::ENTIRE`] where a bound is NaN or they are out of order.
    fn checked(lo: f64, hi: f64) -> Self {
        if lo <= hi { Self { lo, hi } } else { Self::ENTIRE }
    }

    /// The midpoint (finite for finite bounds).
    pub fn mid(&self) -> f64 {
        self.lo / 2.0 + self.hi / 2.0
    }

    /// An upper bound of the radius `(hi - lo) / 2`.
    pub fn rad(&self) -> f64 {
        up(up(self.hi / 2.0 - self.lo / 2.0))
    }

    /// `hi - lo`, rounded up.
    pub fn width(&self) -> f64 {
        up(self.hi - self.lo)
    }

    /// `max |x|` over the interval.
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// Whether both bounds are finite.
    pub fn is_finite(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    /// Whether `x` lies in the interval.
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// The point 0.
    pub fn is_zero(&self) -> bool {
        self.lo == 0.0 && self.hi == 0.0
    }

    /// Whether `other` lies in this interval.
    pub fn encloses(&self, other: &Self) -> bool {
        self.lo <= other.lo && other.hi <= self.hi
    }

    /// The smallest interval holding both.
    pub fn hull(&self, other: &Self) -> Self {
        Self::checked(self.lo.min(other.lo), self.hi.max(other.hi))
    }

    /// `x²` over the interval (not `x * x`, which forgets that both factors are the same).
    pub fn sqr(&self) -> Self {
        let (a, b) = (self.lo * self.lo, self.hi * self.hi);
        if self.contains(0.0) { Self::checked(0.0, up(a.max(b))) } else { Self::checked(down(a.min(b)), up(a.max(b))) }
    }

    /// `1 / x`; [`Self::ENTIRE`] if the interval holds 0.
    pub fn recip(&self) -> Self {
        if self.contains(0.0) {
            return Self::ENTIRE;
        }
        Self::checked(down(1.0 / self.hi), up(1.0 / self.lo))
    }

    /// `x / y`; [`Self::ENTIRE`] if `y` holds 0.
    pub fn div(&self, y: &Self) -> Self {
        if y.contains(0.0) {
            return Self::ENTIRE;
        }
        let q = [self.lo / y.lo, self.lo / y.hi, self.hi / y.lo, self.hi / y.hi];
        Self::checked(down(min4(q)), up(max4(q)))
    }

    /// `sin x` over the interval.
    pub fn sin(&self) -> Self {
        // sin x = cos(x - π/2); the shift is rounded, so widen by the rounding of the shift.
        let shifted = Self::checked(down(self.lo - FRAC_PI_2), up(self.hi - FRAC_PI_2));
        shifted.cos()
    }

    /// `cos x` over the interval.
    pub fn cos(&self) -> Self {
        if !self.is_finite() || self.width() >= TAU {
            return Self::checked(-1.0, 1.0);
        }
        // Extremes inside: cos has maxima at 2kπ and minima at (2k + 1)π. The multiples are
        // located with a little slack either way (an extreme counted that is not there only
        // widens the answer).
        let k_lo = (self.lo / PI - 1e-9).floor();
        let k_hi = (self.hi / PI + 1e-9).floor();
        let (mut lo, mut hi) = {
            let (a, b) = (self.lo.cos(), self.hi.cos());
            (a.min(b), a.max(b))
        };
        lo = down(down(down(down(lo))));
        hi = up(up(up(up(hi))));
        let mut k = k_lo;
        while k <= k_hi + 1.0 {
            // k π within [lo - slack, hi + slack]?
            let x = k * PI;
            if x >= self.lo - 1e-9 * (1.0 + x.abs()) && x <= self.hi + 1e-9 * (1.0 + x.abs()) {
                if (k as i64).rem_euclid(2) == 0 {
                    hi = 1.0;
                } else {
                    lo = -1.0;
                }
            }
            k += 1.0;
        }
        Self::checked(lo.max(-1.0), hi.min(1.0))
    }
}

fn min4(v: [f64; 4]) -> f64 {
    v[0].min(v[1]).min(v[2]).min(v[3])
}
fn max4(v: [f64; 4]) -> f64 {
    v[0].max(v[1]).max(v[2]).max(v[3])
}

impl Add for Interval {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        // Adding the point 0 is exact (and keeps a zero derivative exactly zero).
        if o.is_zero() {
            return self;
        }
        if self.is_zero() {
            return o;
        }
        Self::checked(down(self.lo + o.lo), up(self.hi + o.hi))
    }
}

impl Sub for Interval {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        if o.is_zero() {
            return self;
        }
        if self.is_zero() {
            return -o;
        }
        Self::checked(down(self.lo - o.hi), up(self.hi - o.lo))
    }
}

impl Neg for Interval {
    type Output = Self;
    fn neg(self) -> Self {
        Self { lo: -self.hi, hi: -self.lo }
    }
}

impl Mul for Interval {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        // The point 0 times a bounded interval is exactly 0.
        if (self.is_zero() && o.is_finite()) || (o.is_zero() && self.is_finite()) {
            return Self::point(0.0);
        }
        let p = [self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi];
        // 0 * inf is NaN: an unbounded factor times an interval holding 0 is unbounded.
        if p.iter().any(|x| x.is_nan()) {
            return Self::ENTIRE;
        }
        Self::checked(down(min4(p)), up(max4(p)))
    }
}

impl Add<f64> for Interval {
    type Output = Self;
    fn add(self, o: f64) -> Self {
        self + Self::point(o)
    }
}

impl Mul<f64> for Interval {
    type Output = Self;
    fn mul(self, o: f64) -> Self {
        self * Self::point(o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn random_interval(r: &mut SplitMix64, scale: f64) -> Interval {
        let a = (r.next_f64() - 0.5) * 2.0 * scale;
        let b = (r.next_f64() - 0.5) * 2.0 * scale;
        Interval::new(a.min(b), a.max(b)).unwrap()
    }

    fn sample(r: &mut SplitMix64, x: &Interval) -> f64 {
        x.lo + (x.hi - x.lo) * r.next_f64()
    }

    /// Every operation's result holds the operation applied to sampled operands (and the
    /// endpoints), and a wrong operation is caught.
    #[test]
    fn operations_enclose_their_samples() {
        let mut r = SplitMix64::new(7);
        for k in 0..20_000 {
            let scale = [1.0, 10.0, 1e-3, 1e4][k % 4];
            let (x, y) = (random_interval(&mut r, scale), random_interval(&mut r, scale));
            let y_pos = Interval::new(y.lo.abs().min(y.hi.abs()) + 0.1, y.lo.abs().max(y.hi.abs()) + 0.2).unwrap();
            let wide = Interval::new(x.lo * 7.0, x.hi * 7.0).unwrap();
            for s in 0..8 {
                let (a, b) = if s < 4 {
                    ([x.lo, x.hi][s % 2], [y.lo, y.hi][s / 2])
                } else {
                    (sample(&mut r, &x), sample(&mut r, &y))
                };
                let bp = sample(&mut r, &y_pos);
                let w = sample(&mut r, &wide);
                assert!((x + y).contains(a + b), "{x:?} + {y:?}");
                assert!((x - y).contains(a - b), "{x:?} - {y:?}");
                assert!((x * y).contains(a * b), "{x:?} * {y:?}");
                assert!(x.sqr().contains(a * a), "{x:?}²");
                assert!(x.div(&y_pos).contains(a / bp), "{x:?} / {y_pos:?}");
                assert!(y_pos.recip().contains(1.0 / bp), "1 / {y_pos:?}");
                assert!(wide.sin().contains(w.sin()), "sin {wide:?} at {w}");
                assert!(wide.cos().contains(w.cos()), "cos {wide:?} at {w}");
            }
        }
        // Tight where it can be: cos over [0, π] is [-1, 1]; over [0.1, 0.2] it is the
        // endpoints' values within a few units.
        assert_eq!(Interval::new(0.0, PI).unwrap().cos(), Interval { lo: -1.0, hi: 1.0 });
        let c = Interval::new(0.1, 0.2).unwrap().cos();
        assert!((c.lo - 0.2f64.cos()).abs() < 1e-15 && (c.hi - 0.1f64.cos()).abs() < 1e-15);
        // Holding zero: x² starts at 0, 1 / x is unbounded.
        assert_eq!(Interval::new(-1.0, 2.0).unwrap().sqr().lo, 0.0);
        assert_eq!(Interval::new(-1.0, 2.0).unwrap().recip(), Interval::ENTIRE);
    }

    #[test]
    fn bad_bounds_are_refused_or_unbounded() {
        assert_eq!(Interval::new(1.0, 0.0), None);
        assert_eq!(Interval::new(f64::NAN, 0.0), None);
        assert_eq!(Interval::ENTIRE * Interval::point(0.0), Interval::ENTIRE);
        assert!(!(Interval::point(f64::MAX) + Interval::point(f64::MAX)).is_finite());
    }
}
