//! Target and obstacle sets as signed distance functions (negative inside). Balls, boxes and
//! half-spaces are exact signed distances; union, intersection and complement combine them by
//! min, max and negation (exact outside a union and inside an intersection, a bound elsewhere).

/// A validated shape over a grid's state space.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// `|x_A - center| <= radius` on the listed axes.
    Ball {
        /// Axes of the ball.
        axes: Vec<usize>,
        /// Centre per listed axis.
        center: Vec<f64>,
        /// Radius, positive.
        radius: f64,
    },
    /// `lo <= x_A <= hi` on the listed axes.
    Box {
        /// Axes constrained.
        axes: Vec<usize>,
        /// Lower corner.
        lo: Vec<f64>,
        /// Upper corner.
        hi: Vec<f64>,
    },
    /// `normal · x <= offset`. With a unit normal the signed distance is exact; a longer
    /// normal scales it (tracking envelopes use that for a steep penalty).
    HalfSpace {
        /// Unit outward normal.
        normal: Vec<f64>,
        /// Offset (scaled with the normal).
        offset: f64,
    },
    /// Any of the members.
    Union(Vec<Shape>),
    /// All of the members.
    Intersection(Vec<Shape>),
    /// Not the member.
    Complement(Box<Shape>),
}

/// `x - c` wrapped into `[-P/2, P/2)` on a periodic axis.
fn delta(x: f64, c: f64, period: Option<f64>) -> f64 {
    let d = x - c;
    match period {
        Some(p) => (d + 0.5 * p).rem_euclid(p) - 0.5 * p,
        None => d,
    }
}

impl Shape {
    /// Signed distance at `x` (`periods[k]` is the period of axis k, if periodic).
    pub fn signed_distance(&self, x: &[f64], periods: &[Option<f64>]) -> f64 {
        match self {
            Shape::Ball { axes, center, radius } => {
                let r2: f64 = axes.iter().zip(center).map(|(&k, &c)| delta(x[k], c, periods[k]).powi(2)).sum();
                r2.sqrt() - radius
            }
            Shape::Box { axes, lo, hi } => {
                let mut outside = 0.0f64;
                let mut inside = f64::NEG_INFINITY;
                for ((&k, &l), &h) in axes.iter().zip(lo).zip(hi) {
                    let c = 0.5 * (l + h);
                    let q = delta(x[k], c, periods[k]).abs() - 0.5 * (h - l);
                    outside += q.max(0.0).powi(2);
                    inside = inside.max(q);
                }
                if inside > 0.0 { outside.sqrt() } else { inside }
            }
            Shape::HalfSpace { normal, offset } => normal.iter().zip(x).map(|(n, v)| n * v).sum::<f64>() - offset,
            Shape::Union(of) => of.iter().map(|s| s.signed_distance(x, periods)).fold(f64::INFINITY, f64::min),
            Shape::Intersection(of) => {
                of.iter().map(|s| s.signed_distance(x, periods)).fold(f64::NEG_INFINITY, f64::max)
            }
            Shape::Complement(s) => -s.signed_distance(x, periods),
        }
    }
}
