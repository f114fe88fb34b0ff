//! Set-based occupancy of a controlled vehicle (Althoff & Dolan): the run-time check of a
//! maneuver's precomputed occupancy against the road's edges and against the occupancy of
//! other traffic participants. No allocation, `f64` arithmetic on `f32` polygon data.
//!
//! **Frames.** A maneuver's occupancy is a sequence of convex polygons, one per time interval
//! `[t_k, t_{k+1}]`, in the maneuver's own frame: the maneuver starts at the origin heading
//! along `+x`. The road frame has `x` along the road and `y` lateral. The ego vehicle's
//! [`Pose`] `(x, y, θ)` in the road frame places the maneuver: a maneuver-frame point `p`
//! is at `(x, y) + R(θ) p` in the road frame ([`RigidTransform`]). Times are measured from
//! the same origin on both sides: `t = 0` is the maneuver's start and the instant at which
//! an [`Oncoming`] participant's position and speed intervals hold.
//!
//! **What is checked** ([`first_conflict`]), interval by interval in order, for each
//! interval first the road, then the participants in their order:
//!
//! - *the road* ([`Road`]): the interval's polygon may leave the road unless every vertex's
//!   road-frame `y` lies inside `[y_min, y_max]` by more than [`CONTACT_TOLERANCE_M`];
//! - *each participant*: its occupancy over the interval ([`Oncoming::occupancy`], a
//!   road-frame rectangle that encloses every admissible motion) may collide with the
//!   polygon unless a separating axis shows a gap larger than [`CONTACT_TOLERANCE_M`].
//!
//! The first interval where either may happen is the [`Verdict::Conflict`]; otherwise
//! [`Verdict::Safe`]. [`first_safe`] returns the first maneuver of a library whose verdict is
//! safe.
//!
//! **The separating-axis test is conservative.** "Separated" is answered only when, on one of
//! the candidate axes (the edge normals of both shapes and the maneuver frame's `x` and `y`,
//! the bounding boxes' axes), the computed gap exceeds [`CONTACT_TOLERANCE_M`]. Touching and
//! nearly touching shapes count as "may collide". Within the input limits ([`MAX_COORD_M`],
//! [`MAX_TIME_S`], [`MAX_SPEED_MPS`], [`MAX_ACCEL_MPS2`]) the rounding error of a computed gap
//! is of the order of `10 ε |p|`, with `|p| <= 4e6` m the largest coordinate involved: below
//! `1e-8` m, far below the tolerance, so a computed gap above the tolerance means a positive
//! exact gap.
//!
//! **And complete up to `√2`.** Two convex polygons at distance `d` are reported separated
//! when `d / √2` exceeds the tolerance (plus rounding): with closest points `p` and `q` and
//! `δ = (q - p) / d`, every axis in both normal cones (the first polygon's at `p`, the
//! negated second's at `q`) shows a gap of `d cos ∠(axis, δ)`. In the plane their
//! intersection is an arc containing `δ` whose ends are edge normals (candidates); if both
//! ends are more than 45° from `δ`, the arc contains an `x` or `y` axis within 45° of `δ`. So
//! the best candidate shows at least `d cos 45°`. Edge normals alone would not: two needles
//! tip to tip with half-angle `α` show only `d sin α` on them. The check against a
//! participant's rectangle uses the same candidates (the polygon's edge normals, the
//! rectangle's, which are the road's axes, and the maneuver frame's `x` and `y`), so the same
//! bound holds there.
//!
//! **Fast path.** The check runs in the maneuver frame: a participant's rectangle is carried
//! into it by its centre and half-widths (no polygon is transformed). Each polygon carries its
//! maneuver-frame bounding box ([`ConvexPolygon::bounds`]); the box alone rejects most
//! intervals (projected on the road's axes for the road check and for the participant's
//! rectangle, and compared with the rectangle's maneuver-frame box). Only when the boxes do
//! not decide are the vertices read: one pass for the projections on the road's two axes
//! (shared between the road and the participants of the interval), then the polygon's edge
//! normals against the rectangle (the rectangle's smallest projection on a normal is its
//! centre's minus the half-widths' projections, so each edge costs a few multiplications).
//! Boxes stored with the table ([`ConvexPolygon::from_validated`]) save the pass over the
//! vertices that [`ConvexPolygon::from_validated_vertices`] makes to compute them.
//!
//! **Errors never become "safe".** Every input is checked: a non-finite or out-of-range pose,
//! road, participant or interval time, a polygon that is not a counter-clockwise convex
//! polygon of 3 to [`MAX_VERTICES`] finite vertices, and a maneuver without intervals are
//! errors ([`OccupancyError`]), never a verdict. Every `Ok` holds finite numbers.
//!
//! **Validation happens once.** [`ConvexPolygon::new`] checks a polygon (`O(n²)` in its
//! vertex count, meant for load time); [`ConvexPolygon::from_validated`] and
//! [`ConvexPolygon::from_validated_vertices`] build the view of an already validated polygon
//! without checking it again. At run time [`first_conflict`] still checks each interval's
//! times, vertex count and bounding box, and the vertices it reads (finite and within
//! [`MAX_COORD_M`]); it does not check convexity or orientation again, nor that the
//! vertices lie inside the given box: those are the promise of the validated constructors.
//!
//! **How it is tested** (`runtime/tests/occupancy_geometry.rs`): [`may_collide`] against a
//! brute-force intersection test (vertex inside, or crossing edges) and distance on random
//! and near-touching convex polygons; [`Oncoming::occupancy`] against exact integrations of
//! random admissible acceleration profiles, and its ends against the extreme profiles; the
//! road check and the participant check of [`first_conflict`] against brute force in the
//! road frame; invalid inputs of every kind; zero allocations with a counting allocator.

// f64 math: libm through the trait when no crate links std, the inherent methods otherwise.
#[allow(unused_imports)]
use crate::models::Float;

pub use crate::occupancy_table::{OCCUPANCY_PARAMS, OccupancyTable, OccupancyTableError, TableParams};

/// The most vertices of one occupancy polygon.
pub const MAX_VERTICES: usize = 64;

/// The gap (m) a separating axis must show for "separated" (and the margin a polygon must keep
/// from the road's edges for "on the road"). Touching or closer counts as "may collide".
pub const CONTACT_TOLERANCE_M: f64 = 1e-4;

/// The largest coordinate magnitude (m) accepted: polygon vertices, pose position, road edges,
/// lanes, participants' positions and lengths. Keeps every derived coordinate below `4e6` m,
/// where the rounding error of a gap is below `1e-8` m.
pub const MAX_COORD_M: f64 = 1e6;

/// The latest time (s) an interval or an occupancy query may reach.
pub const MAX_TIME_S: f64 = 1e3;

/// The largest speed (m/s) of a participant.
pub const MAX_SPEED_MPS: f64 = 1e3;

/// The largest acceleration magnitude (m/s²) of a participant.
pub const MAX_ACCEL_MPS2: f64 = 1e3;

/// Relative outward widening of a participant's occupancy rectangle (times the magnitude of
/// the terms that produce a side), so that rounding never leaves it smaller than the exact set.
pub const ENCLOSURE_REL: f64 = 1e-9;

/// Absolute outward widening (m) of a participant's occupancy rectangle, added to the relative
/// part ([`ENCLOSURE_REL`]).
pub const ENCLOSURE_ABS_M: f64 = 1e-9;

const TOL: f64 = CONTACT_TOLERANCE_M;
const TOL2: f64 = CONTACT_TOLERANCE_M * CONTACT_TOLERANCE_M;

/// Why a polygon is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolygonError {
    /// Fewer than 3 vertices (the count).
    TooFewVertices(usize),
    /// More than [`MAX_VERTICES`] vertices (the count).
    TooManyVertices(usize),
    /// A coordinate (or a bounding-box side) is NaN or infinite.
    NonFinite,
    /// A coordinate's magnitude is above [`MAX_COORD_M`], or a bounding box is not ordered.
    OutOfRange,
    /// The vertices enclose no area.
    Degenerate,
    /// The vertices run clockwise (negative signed area).
    Clockwise,
    /// Not strictly convex: some vertex is not strictly to the left of an edge it is not on
    /// (a reflex or straight angle, a repeated vertex, or a self-intersection).
    NotConvex,
}

impl core::fmt::Display for PolygonError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooFewVertices(n) => write!(f, "{n} vertices: a polygon needs at least 3"),
            Self::TooManyVertices(n) => write!(f, "{n} vertices: at most {MAX_VERTICES}"),
            Self::NonFinite => write!(f, "a coordinate is NaN or infinite"),
            Self::OutOfRange => write!(f, "a coordinate is beyond {MAX_COORD_M} m or a bounding box is not ordered"),
            Self::Degenerate => write!(f, "the polygon encloses no area"),
            Self::Clockwise => write!(f, "the vertices run clockwise"),
            Self::NotConvex => write!(f, "the polygon is not strictly convex"),
        }
    }
}

impl core::error::Error for PolygonError {}

/// Why a check is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OccupancyError {
    /// An interval's polygon is refused.
    Polygon {
        /// The interval.
        interval: usize,
        /// Why.
        error: PolygonError,
    },
    /// An interval's times are NaN, infinite, reversed, negative or beyond [`MAX_TIME_S`].
    Time {
        /// The interval.
        interval: usize,
    },
    /// A maneuver's slices do not fit together (lengths, offsets, bounding boxes).
    Layout(&'static str),
    /// The maneuver has no interval.
    Empty,
    /// The maneuver has no data for an interval below its count.
    MissingInterval(usize),
    /// The pose is NaN, infinite, or its position beyond [`MAX_COORD_M`].
    Pose,
    /// A point to transform is NaN or infinite, or its image is not finite.
    Point,
    /// The road's edges are NaN, infinite, beyond [`MAX_COORD_M`] or reversed.
    Road,
    /// A participant's parameter (or an occupancy query's time) is out of range.
    Param {
        /// Its name.
        name: &'static str,
        /// The rule it breaks.
        why: &'static str,
    },
    /// A participant of a check is refused.
    Participant {
        /// Its index in the participants' slice.
        index: usize,
        /// The parameter's name.
        name: &'static str,
        /// The rule it breaks.
        why: &'static str,
    },
}

impl core::fmt::Display for OccupancyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Polygon { interval, error } => write!(f, "interval {interval}: {error}"),
            Self::Time { interval } => {
                write!(f, "interval {interval}: times must be finite with 0 <= t0 <= t1 <= {MAX_TIME_S} s")
            }
            Self::Layout(why) => write!(f, "maneuver layout: {why}"),
            Self::Empty => write!(f, "the maneuver has no interval"),
            Self::MissingInterval(k) => write!(f, "the maneuver has no data for interval {k}"),
            Self::Pose => write!(f, "the pose must be finite, its position within {MAX_COORD_M} m"),
            Self::Point => write!(f, "the point or its image is not finite"),
            Self::Road => write!(f, "the road's edges must be finite, ordered and within {MAX_COORD_M} m"),
            Self::Param { name, why } => write!(f, "{name}: {why}"),
            Self::Participant { index, name, why } => write!(f, "participant {index}: {name}: {why}"),
        }
    }
}

impl core::error::Error for OccupancyError {}

/// An axis-aligned rectangle `[x_lo, x_hi] x [y_lo, y_hi]` (m): a participant's occupancy in
/// the road frame, or a polygon's bounding box in the maneuver frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Smallest `x`.
    pub x_lo: f64,
    /// Largest `x`.
    pub x_hi: f64,
    /// Smallest `y`.
    pub y_lo: f64,
    /// Largest `y`.
    pub y_hi: f64,
}

impl Rect {
    /// Whether all four sides are finite, ordered (`lo <= hi`) and within [`MAX_COORD_M`].
    fn in_range(&self) -> bool {
        let ok = |v: f64| v.abs() <= MAX_COORD_M;
        ok(self.x_lo)
            && ok(self.x_hi)
            && ok(self.y_lo)
            && ok(self.y_hi)
            && self.x_lo <= self.x_hi
            && self.y_lo <= self.y_hi
    }
}

/// The ego vehicle's pose in the road frame: position (m) and heading (rad, from the road's
/// `+x` towards `+y`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position along the road (m).
    pub x: f64,
    /// Lateral position (m).
    pub y: f64,
    /// Heading (rad).
    pub heading: f64,
}

impl Pose {
    /// The rigid transform from the maneuver frame to the road frame. Errors when a field is
    /// not finite or the position's magnitude is beyond [`MAX_COORD_M`].
    pub fn transform(&self) -> Result<RigidTransform, OccupancyError> {
        let ok = |v: f64| v.abs() <= MAX_COORD_M;
        if !(ok(self.x) && ok(self.y) && self.heading.is_finite()) {
            return Err(OccupancyError::Pose);
        }
        let (sin, cos) = self.heading.sin_cos();
        Ok(RigidTransform { x: self.x, y: self.y, cos, sin })
    }
}

/// `p -> (x, y) + R(θ) p`, maneuver frame to road frame, with `cos θ` and `sin θ` computed
/// once ([`Pose::transform`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidTransform {
    x: f64,
    y: f64,
    cos: f64,
    sin: f64,
}

impl RigidTransform {
    /// `cos θ`.
    pub fn cos(&self) -> f64 {
        self.cos
    }

    /// `sin θ`.
    pub fn sin(&self) -> f64 {
        self.sin
    }

    /// The pose's position `(x, y)` (m).
    pub fn origin(&self) -> [f64; 2] {
        [self.x, self.y]
    }

    /// A maneuver-frame point in the road frame: `(x + cos θ px - sin θ py, y + sin θ px +
    /// cos θ py)`. Errors when the point or the image is not finite.
    pub fn to_road(&self, p: [f64; 2]) -> Result<[f64; 2], OccupancyError> {
        let [px, py] = p;
        let q = [self.x + (self.cos * px - self.sin * py), self.y + (self.sin * px + self.cos * py)];
        finite_point(p, q)
    }

    /// A road-frame point in the maneuver frame, the inverse of [`Self::to_road`]:
    /// `R(-θ) (p - (x, y))`. Errors when the point or the image is not finite.
    pub fn to_maneuver(&self, p: [f64; 2]) -> Result<[f64; 2], OccupancyError> {
        let (dx, dy) = (p[0] - self.x, p[1] - self.y);
        let q = [self.cos * dx + self.sin * dy, self.cos * dy - self.sin * dx];
        finite_point(p, q)
    }
}

fn finite_point(p: [f64; 2], q: [f64; 2]) -> Result<[f64; 2], OccupancyError> {
    if p.iter().chain(q.iter()).all(|v| v.is_finite()) { Ok(q) } else { Err(OccupancyError::Point) }
}

/// A validated view of a convex polygon: 3 to [`MAX_VERTICES`] finite vertices within
/// [`MAX_COORD_M`], counter-clockwise, strictly convex, with its bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvexPolygon<'a> {
    vertices: &'a [[f32; 2]],
    bounds: Rect,
}

impl<'a> ConvexPolygon<'a> {
    /// Checks the vertices (`O(n²)`, for load time): count in `3..=MAX_VERTICES`, every
    /// coordinate finite and within [`MAX_COORD_M`], positive signed area (counter-clockwise),
    /// and every vertex strictly to the left of every edge it is not an end of (strictly
    /// convex, simple, no repeated vertex). Computed in `f64`.
    pub fn new(vertices: &'a [[f32; 2]]) -> Result<Self, PolygonError> {
        let n = vertices.len();
        if n < 3 {
            return Err(PolygonError::TooFewVertices(n));
        }
        if n > MAX_VERTICES {
            return Err(PolygonError::TooManyVertices(n));
        }
        for c in vertices.iter().flatten() {
            if !c.is_finite() {
                return Err(PolygonError::NonFinite);
            }
            if f64::from(*c).abs() > MAX_COORD_M {
                return Err(PolygonError::OutOfRange);
            }
        }
        let area2: f64 = edges(vertices).map(|(a, b)| a[0] * b[1] - a[1] * b[0]).sum();
        if area2 < 0.0 {
            return Err(PolygonError::Clockwise);
        }
        if area2 <= 0.0 {
            return Err(PolygonError::Degenerate);
        }
        for (i, (a, b)) in edges(vertices).enumerate() {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let next = if i + 1 == n { 0 } else { i + 1 };
            for (j, c) in vertices.iter().enumerate() {
                if j == i || j == next {
                    continue;
                }
                let cross = dx * (f64::from(c[1]) - a[1]) - dy * (f64::from(c[0]) - a[0]);
                // Finite: every coordinate was checked above.
                if cross <= 0.0 {
                    return Err(PolygonError::NotConvex);
                }
            }
        }
        Ok(Self { vertices, bounds: bounds_of(vertices) })
    }

    /// The view of a polygon validated before by [`Self::new`], with the bounding box it
    /// reported ([`Self::bounds`]), for tables validated once at load. Nothing is checked
    /// here. If the vertices were never validated, or the box is not theirs, no panic follows
    /// but answers are unspecified (the run-time checks listed in the module documentation
    /// still apply).
    #[inline]
    pub fn from_validated(vertices: &'a [[f32; 2]], bounds: Rect) -> Self {
        Self { vertices, bounds }
    }

    /// The view of a polygon validated before by [`Self::new`], its bounding box computed
    /// again (one pass over the vertices; a NaN or infinite coordinate makes the box
    /// non-finite, which [`first_conflict`] refuses). Nothing else is checked; see
    /// [`Self::from_validated`].
    #[inline]
    pub fn from_validated_vertices(vertices: &'a [[f32; 2]]) -> Self {
        Self { vertices, bounds: bounds_of(vertices) }
    }

    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> &'a [[f32; 2]] {
        self.vertices
    }

    /// The bounding box (the smallest and largest vertex coordinates).
    pub fn bounds(&self) -> Rect {
        self.bounds
    }

    /// The Euclidean distance (m) from `p` to the polygon: positive outside, zero on the
    /// boundary, negative inside (minus the distance to the boundary). Computed in `f64` from
    /// the `f32` vertices, `O(n)`: inside, the largest signed distance to the edges' lines
    /// (for a convex polygon the nearest boundary point is on the nearest edge line); outside,
    /// the least distance to the edge segments. NaN when `p` is not finite.
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return f64::NAN;
        }
        // The largest signed distance to an edge's line (positive on its outer side), and the
        // least squared distance to an edge segment.
        let (mut line, mut segment2) = (f64::NEG_INFINITY, f64::INFINITY);
        for (a, b) in edges(self.vertices) {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let (qx, qy) = (p[0] - a[0], p[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            line = line.max((dy * qx - dx * qy) / len2.sqrt());
            let t = ((qx * dx + qy * dy) / len2).clamp(0.0, 1.0);
            let (ex, ey) = (qx - t * dx, qy - t * dy);
            segment2 = segment2.min(ex * ex + ey * ey);
        }
        if line <= 0.0 { line } else { segment2.sqrt() }
    }
}

/// The edges `(v[i], v[i + 1 mod n])` in `f64`.
fn edges(vertices: &[[f32; 2]]) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
    let f = |v: &[f32; 2]| [f64::from(v[0]), f64::from(v[1])];
    vertices.iter().map(f).zip(vertices.iter().cycle().skip(1).map(f))
}

/// The smallest and largest coordinates. A NaN coordinate gives NaN sides and an empty slice
/// `±inf`: no check accepts either. Four vertices at a time in independent lanes (`x` and
/// `y` interleaved), so that the loop vectorizes.
fn bounds_of(vertices: &[[f32; 2]]) -> Rect {
    const LANES: usize = 8;
    let (mut lo, mut hi) = ([f32::INFINITY; LANES], [f32::NEG_INFINITY; LANES]);
    let mut nan = false;
    let flat = vertices.as_flattened();
    let mut chunks = flat.chunks_exact(LANES);
    let mut fold = |chunk: &[f32], nan: &mut bool| {
        for ((l, h), &v) in lo.iter_mut().zip(hi.iter_mut()).zip(chunk) {
            *nan |= v.is_nan();
            *l = if v < *l { v } else { *l };
            *h = if v > *h { v } else { *h };
        }
    };
    for chunk in &mut chunks {
        fold(chunk, &mut nan);
    }
    // The remainder starts at a multiple of LANES: its even lanes are x, its odd ones y.
    fold(chunks.remainder(), &mut nan);
    if nan {
        return Rect { x_lo: f64::NAN, x_hi: f64::NAN, y_lo: f64::NAN, y_hi: f64::NAN };
    }
    let min = |v: &mut dyn Iterator<Item = &f32>| v.fold(f32::INFINITY, |a, &b| a.min(b));
    let max = |v: &mut dyn Iterator<Item = &f32>| v.fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    Rect {
        x_lo: min(&mut lo.iter().step_by(2)).into(),
        x_hi: max(&mut hi.iter().step_by(2)).into(),
        y_lo: min(&mut lo.iter().skip(1).step_by(2)).into(),
        y_hi: max(&mut hi.iter().skip(1).step_by(2)).into(),
    }
}

/// Whether some edge normal of `poly` (convex, counter-clockwise) shows a gap larger than
/// [`CONTACT_TOLERANCE_M`] to all of `points`. For an outward normal `n` of edge `(a, b)` the
/// polygon's largest projection is `n · a`. A NaN anywhere makes the comparison false.
fn edges_separate(poly: &[[f32; 2]], points: &[[f32; 2]]) -> bool {
    edges(poly).any(|(a, b)| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let na = dy * a[0] - dx * a[1];
        let lo = points.iter().fold(f64::INFINITY, |lo, p| lo.min(dy * f64::from(p[0]) - dx * f64::from(p[1])));
        let gap = lo - na;
        gap > 0.0 && gap * gap > TOL2 * (dx * dx + dy * dy)
    })
}

/// Whether two boxes are apart by more than [`CONTACT_TOLERANCE_M`] along `x` or `y`.
fn boxes_separate(a: &Rect, b: &Rect) -> bool {
    b.x_lo - a.x_hi > TOL || a.x_lo - b.x_hi > TOL || b.y_lo - a.y_hi > TOL || a.y_lo - b.y_hi > TOL
}

/// The separating-axis test of two convex polygons, conservative: `false` ("separated") only
/// when the bounding boxes or an edge normal of either polygon show a gap larger than
/// [`CONTACT_TOLERANCE_M`]; touching, overlapping and nearly touching polygons give `true`.
/// Computed in `f64`. See the module documentation for the rounding bound and for the pairs
/// (sharp vertices facing each other) whose distance the edge normals under-report.
pub fn may_collide(a: &ConvexPolygon<'_>, b: &ConvexPolygon<'_>) -> bool {
    !(boxes_separate(&a.bounds, &b.bounds)
        || edges_separate(a.vertices, b.vertices)
        || edges_separate(b.vertices, a.vertices))
}

/// The road: the lateral band `[y_min, y_max]` (m) of the road frame a maneuver must stay in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Road {
    /// The right edge (smallest `y`, m).
    pub y_min: f64,
    /// The left edge (largest `y`, m).
    pub y_max: f64,
}

impl Road {
    /// Errors unless both edges are finite, within [`MAX_COORD_M`] and `y_min <= y_max`.
    pub fn check(&self) -> Result<(), OccupancyError> {
        let ok = |v: f64| v.abs() <= MAX_COORD_M;
        if ok(self.y_min) && ok(self.y_max) && self.y_min <= self.y_max { Ok(()) } else { Err(OccupancyError::Road) }
    }

    /// Whether the polygon, placed by `frame`, may leave the road: `false` only when every
    /// vertex's road-frame `y` is inside `[y_min, y_max]` by more than
    /// [`CONTACT_TOLERANCE_M`]. The same computation as [`first_conflict`]'s road check.
    pub fn may_leave(&self, frame: &RigidTransform, polygon: &ConvexPolygon<'_>) -> Result<bool, OccupancyError> {
        self.check()?;
        let approx = box_spans(polygon, frame.cos, frame.sin, 0)?;
        let band = (self.y_min - frame.y + TOL, self.y_max - frame.y - TOL);
        may_leave(polygon, &approx, &mut None, band, (frame.cos, frame.sin, 0))
    }
}

/// Another traffic participant on a straight lane of the road, its motion known by intervals
/// at `t = 0`: its centre's position along `x`, its speed, and bounds on its acceleration. It
/// drives in `direction` and never reverses; its speed stays in `[0, speed_max]`.
///
/// Its distance travelled `s(t)` lies in `[s_min(t), s_max(t)]`: `s_max` accelerates at
/// `accel.1` from `speed.1` until `speed_max`, then holds it; `s_min` decelerates at `accel.0`
/// from `speed.0` until standstill, then stays. Any speed profile within the bounds lies
/// between the two speeds at every time, so both are tight (attained by those profiles).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oncoming {
    /// The lane's lateral band `(lo, hi)` (m): the participant may use all of it.
    pub lane_y: (f64, f64),
    /// `+1` drives towards `+x`, `-1` towards `-x`.
    pub direction: f64,
    /// Its centre's position along `x` at `t = 0`, `(lo, hi)` (m).
    pub position: (f64, f64),
    /// Its speed at `t = 0`, `(lo, hi)` (m/s), `0 <= lo <= hi <= speed_max`.
    pub speed: (f64, f64),
    /// Its acceleration bounds `(min, max)` (m/s²), `min <= 0 <= max`.
    pub accel: (f64, f64),
    /// Its largest speed (m/s).
    pub speed_max: f64,
    /// Its length (m) along `x`.
    pub length: f64,
}

impl Oncoming {
    /// Checks the parameters: all finite; `lane_y` and `position` ordered, within
    /// [`MAX_COORD_M`]; `direction` exactly `±1`; `0 <= speed.0 <= speed.1 <= speed_max <=`
    /// [`MAX_SPEED_MPS`]; `-MAX_ACCEL_MPS2 <= accel.0 <= 0 <= accel.1 <= MAX_ACCEL_MPS2`;
    /// `0 <= length <=` [`MAX_COORD_M`].
    pub fn check(&self) -> Result<(), OccupancyError> {
        let param = |name, why| Err(OccupancyError::Param { name, why });
        let coord = |v: f64| v.abs() <= MAX_COORD_M;
        let (ylo, yhi) = self.lane_y;
        if !(coord(ylo) && coord(yhi) && ylo <= yhi) {
            return param("lane_y", "must be finite, ordered and within MAX_COORD_M");
        }
        if !(self.direction == 1.0 || self.direction == -1.0) {
            return param("direction", "must be +1 or -1");
        }
        let (plo, phi) = self.position;
        if !(coord(plo) && coord(phi) && plo <= phi) {
            return param("position", "must be finite, ordered and within MAX_COORD_M");
        }
        if !(self.speed_max >= 0.0 && self.speed_max <= MAX_SPEED_MPS) {
            return param("speed_max", "must be in [0, MAX_SPEED_MPS]");
        }
        let (vlo, vhi) = self.speed;
        if !(vlo >= 0.0 && vlo <= vhi && vhi <= self.speed_max) {
            return param("speed", "must satisfy 0 <= lo <= hi <= speed_max");
        }
        let (amin, amax) = self.accel;
        if !((-MAX_ACCEL_MPS2..=0.0).contains(&amin) && (0.0..=MAX_ACCEL_MPS2).contains(&amax)) {
            return param("accel", "must satisfy -MAX_ACCEL_MPS2 <= min <= 0 <= max <= MAX_ACCEL_MPS2");
        }
        if !(self.length >= 0.0 && self.length <= MAX_COORD_M) {
            return param("length", "must be in [0, MAX_COORD_M]");
        }
        Ok(())
    }

    /// The road-frame rectangle that holds the participant at every time of `[t0, t1]`, for
    /// every admissible motion: along `x` the hull of its centre's positions widened by half
    /// its length, laterally its lane; rounded outward by [`ENCLOSURE_REL`] and
    /// [`ENCLOSURE_ABS_M`]. Errors on invalid parameters ([`Self::check`]) or times (finite,
    /// `0 <= t0 <= t1 <=` [`MAX_TIME_S`]).
    pub fn occupancy(&self, t0: f64, t1: f64) -> Result<Rect, OccupancyError> {
        self.check()?;
        if !(t0 >= 0.0 && t0 <= t1 && t1 <= MAX_TIME_S) {
            return Err(OccupancyError::Param {
                name: "t0, t1",
                why: "must be finite with 0 <= t0 <= t1 <= MAX_TIME_S",
            });
        }
        Ok(self.rect(t0, t1))
    }

    /// The most distance (m) travelled by time `t` (checked parameters, `t >= 0`).
    #[inline]
    fn s_max(&self, t: f64) -> f64 {
        let (v0, a, vmax) = (self.speed.1, self.accel.1, self.speed_max);
        // Time to reach speed_max; infinite when it is never reached (a = 0, v0 < vmax).
        let t_sat = if v0 >= vmax {
            0.0
        } else if a > 0.0 {
            (vmax - v0) / a
        } else {
            f64::INFINITY
        };
        if t <= t_sat { v0 * t + 0.5 * a * t * t } else { v0 * t_sat + 0.5 * a * t_sat * t_sat + vmax * (t - t_sat) }
    }

    /// The least distance (m) travelled by time `t` (checked parameters, `t >= 0`).
    #[inline]
    fn s_min(&self, t: f64) -> f64 {
        let (v0, b) = (self.speed.0, 0.0 - self.accel.0);
        // Time to stop; infinite when it never stops (b = 0, v0 > 0). `0.0 - a` keeps b = +0
        // for a = ±0, and b is tested before dividing.
        let t_stop = if v0 <= 0.0 {
            0.0
        } else if b > 0.0 {
            v0 / b
        } else {
            f64::INFINITY
        };
        if t <= t_stop { v0 * t - 0.5 * b * t * t } else { 0.5 * v0 * t_stop }
    }

    /// [`Self::occupancy`] without the checks (checked parameters and times).
    #[inline]
    fn rect(&self, t0: f64, t1: f64) -> Rect {
        let (s_lo, s_hi) = (self.s_min(t0), self.s_max(t1));
        let half = 0.5 * self.length;
        let (plo, phi) = self.position;
        let (x_lo, x_hi) = if self.direction > 0.0 {
            (plo + s_lo - half, phi + s_hi + half)
        } else {
            (plo - s_hi - half, phi - s_lo + half)
        };
        let wx = ENCLOSURE_REL * (plo.abs().max(phi.abs()) + s_hi + half) + ENCLOSURE_ABS_M;
        let (ylo, yhi) = self.lane_y;
        let wy = ENCLOSURE_REL * ylo.abs().max(yhi.abs()) + ENCLOSURE_ABS_M;
        Rect { x_lo: x_lo - wx, x_hi: x_hi + wx, y_lo: ylo - wy, y_hi: yhi + wy }
    }
}

/// A maneuver's occupancy: one convex polygon per time interval, in the maneuver's frame.
/// [`first_conflict`] calls [`Self::interval`] once per interval in its loop: an
/// implementation in another crate should be `#[inline]` so that it can be inlined there.
pub trait Maneuver {
    /// The number of intervals.
    fn intervals(&self) -> usize;
    /// Interval `k`: its start and end times (s) and its polygon; `None` beyond the count.
    fn interval(&self, k: usize) -> Option<(f64, f64, ConvexPolygon<'_>)>;
}

/// A maneuver held in caller slices: `n + 1` times (interval `k` is `[times[k],
/// times[k + 1]]`), the polygons' vertices back to back, and `n + 1` offsets (polygon `k` is
/// `vertices[offsets[k]..offsets[k + 1]]`), optionally with the polygons' bounding boxes.
/// Everything is validated by [`Self::new`] and [`Self::with_bounds`]; [`Maneuver::interval`]
/// then only slices.
#[derive(Clone, Copy, Debug)]
pub struct SliceManeuver<'a> {
    times: &'a [f64],
    vertices: &'a [[f32; 2]],
    offsets: &'a [u32],
    bounds: Option<&'a [Rect]>,
}

impl<'a> SliceManeuver<'a> {
    /// Checks the layout (at least one interval, `offsets.len() == times.len()`, offsets
    /// non-decreasing from 0 to `vertices.len()`), the times (finite, non-decreasing, in
    /// `[0,` [`MAX_TIME_S`]`]`) and every polygon ([`ConvexPolygon::new`]).
    pub fn new(times: &'a [f64], vertices: &'a [[f32; 2]], offsets: &'a [u32]) -> Result<Self, OccupancyError> {
        let layout = |why| Err(OccupancyError::Layout(why));
        if times.len() < 2 {
            return Err(OccupancyError::Empty);
        }
        if offsets.len() != times.len() {
            return layout("offsets.len() must equal times.len()");
        }
        if offsets.first() != Some(&0) || offsets.last().map(|&o| o as usize) != Some(vertices.len()) {
            return layout("offsets must run from 0 to vertices.len()");
        }
        for (k, (t, o)) in times.windows(2).zip(offsets.windows(2)).enumerate() {
            let (&[t0, t1], &[o0, o1]) = (t, o) else {
                return layout("windows");
            };
            if !(t0 >= 0.0 && t0 <= t1 && t1 <= MAX_TIME_S) {
                return Err(OccupancyError::Time { interval: k });
            }
            if o0 > o1 {
                return layout("offsets must be non-decreasing");
            }
            let Some(v) = vertices.get(o0 as usize..o1 as usize) else {
                return layout("offsets must run from 0 to vertices.len()");
            };
            ConvexPolygon::new(v).map_err(|error| OccupancyError::Polygon { interval: k, error })?;
        }
        Ok(Self { times, vertices, offsets, bounds: None })
    }

    /// Adds the polygons' bounding boxes (one per interval), checked equal to the computed
    /// ones, so that [`Maneuver::interval`] does not compute them again.
    pub fn with_bounds(self, bounds: &'a [Rect]) -> Result<Self, OccupancyError> {
        if bounds.len() != self.intervals() {
            return Err(OccupancyError::Layout("bounds.len() must equal the number of intervals"));
        }
        for (k, b) in bounds.iter().enumerate() {
            match self.interval(k) {
                Some((_, _, p)) if p.bounds == *b => {}
                _ => return Err(OccupancyError::Layout("a bounding box differs from its polygon's")),
            }
        }
        Ok(Self { bounds: Some(bounds), ..self })
    }
}

impl Maneuver for SliceManeuver<'_> {
    #[inline]
    fn intervals(&self) -> usize {
        self.times.len().saturating_sub(1)
    }

    #[inline]
    fn interval(&self, k: usize) -> Option<(f64, f64, ConvexPolygon<'_>)> {
        let k1 = k.checked_add(1)?;
        let (t0, t1) = (*self.times.get(k)?, *self.times.get(k1)?);
        let (o0, o1) = (*self.offsets.get(k)? as usize, *self.offsets.get(k1)? as usize);
        let v = self.vertices.get(o0..o1)?;
        let polygon = match self.bounds {
            Some(b) => ConvexPolygon::from_validated(v, *b.get(k)?),
            None => ConvexPolygon::from_validated_vertices(v),
        };
        Some((t0, t1, polygon))
    }
}

/// What an interval may collide with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// The polygon may leave the road.
    Road,
    /// The polygon may collide with the participant of this index.
    Other(usize),
}

/// The answer of [`first_conflict`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// No interval may collide or leave the road.
    Safe,
    /// The first interval that may.
    Conflict {
        /// Its index.
        interval: usize,
        /// Its start time (s).
        t0: f64,
        /// Its end time (s).
        t1: f64,
        /// With what (the road first, then the participants in order).
        cause: Cause,
    },
}

/// A polygon's extent along the road's axes in the maneuver frame: `u = (cos θ, -sin θ)` (the
/// road's `x`) and `w = (sin θ, cos θ)` (the road's `y`), relative to the pose's position.
#[derive(Clone, Copy, Debug)]
struct Spans {
    u_lo: f64,
    u_hi: f64,
    w_lo: f64,
    w_hi: f64,
}

impl Spans {
    /// Whether the rectangle `r` (road axes, relative to the pose's position) is apart from
    /// these spans by more than the tolerance along `u` or `w`.
    #[inline]
    fn separate(&self, r: &Rect) -> bool {
        r.x_lo - self.u_hi > TOL || self.u_lo - r.x_hi > TOL || r.y_lo - self.w_hi > TOL || self.w_lo - r.y_hi > TOL
    }

    /// Whether the spans' `w` lies strictly inside `(lo, hi)`.
    #[inline]
    fn inside_w(&self, lo: f64, hi: f64) -> bool {
        self.w_lo > lo && self.w_hi < hi
    }
}

/// `(min, max)` of `k z` over `z` in `[lo, hi]`.
#[inline]
fn span(k: f64, lo: f64, hi: f64) -> (f64, f64) {
    if k >= 0.0 { (k * lo, k * hi) } else { (k * hi, k * lo) }
}

/// The checked polygon of one interval: its vertex count and box (finite, ordered, within
/// [`MAX_COORD_M`]) checked, and the box's spans on the road's axes (enclosing the polygon's).
#[inline]
fn box_spans(polygon: &ConvexPolygon<'_>, cos: f64, sin: f64, k: usize) -> Result<Spans, OccupancyError> {
    let n = polygon.vertices.len();
    let b = &polygon.bounds;
    if !((3..=MAX_VERTICES).contains(&n) && b.in_range()) {
        let error = if n < 3 {
            PolygonError::TooFewVertices(n)
        } else if n > MAX_VERTICES {
            PolygonError::TooManyVertices(n)
        } else if [b.x_lo, b.x_hi, b.y_lo, b.y_hi].iter().all(|v| v.is_finite()) {
            PolygonError::OutOfRange
        } else {
            PolygonError::NonFinite
        };
        return Err(OccupancyError::Polygon { interval: k, error });
    }
    let (ux0, ux1) = span(cos, b.x_lo, b.x_hi);
    let (uy0, uy1) = span(-sin, b.y_lo, b.y_hi);
    let (wx0, wx1) = span(sin, b.x_lo, b.x_hi);
    let (wy0, wy1) = span(cos, b.y_lo, b.y_hi);
    Ok(Spans { u_lo: ux0 + uy0, u_hi: ux1 + uy1, w_lo: wx0 + wy0, w_hi: wx1 + wy1 })
}

/// The vertices' spans on the road's axes, every vertex checked finite and within
/// [`MAX_COORD_M`]. Four vertices at a time in independent lanes.
fn vertex_spans(vertices: &[[f32; 2]], cos: f64, sin: f64, k: usize) -> Result<Spans, OccupancyError> {
    const LANES: usize = 4;
    let mut u_lo = [f64::INFINITY; LANES];
    let mut u_hi = [f64::NEG_INFINITY; LANES];
    let mut w_lo = [f64::INFINITY; LANES];
    let mut w_hi = [f64::NEG_INFINITY; LANES];
    let mut ok = true;
    let mut lanes = |chunk: &[[f32; 2]], ok: &mut bool| {
        let acc = u_lo.iter_mut().zip(u_hi.iter_mut()).zip(w_lo.iter_mut().zip(w_hi.iter_mut()));
        for (((ul, uh), (wl, wh)), v) in acc.zip(chunk) {
            let (x, y) = (f64::from(v[0]), f64::from(v[1]));
            *ok &= x.abs() <= MAX_COORD_M && y.abs() <= MAX_COORD_M;
            let (u, w) = (cos * x - sin * y, sin * x + cos * y);
            *ul = if u < *ul { u } else { *ul };
            *uh = if u > *uh { u } else { *uh };
            *wl = if w < *wl { w } else { *wl };
            *wh = if w > *wh { w } else { *wh };
        }
    };
    let mut chunks = vertices.chunks_exact(LANES);
    for chunk in &mut chunks {
        lanes(chunk, &mut ok);
    }
    lanes(chunks.remainder(), &mut ok);
    if !ok {
        let finite = vertices.iter().flatten().all(|v| v.is_finite());
        let error = if finite { PolygonError::OutOfRange } else { PolygonError::NonFinite };
        return Err(OccupancyError::Polygon { interval: k, error });
    }
    let min = |v: &[f64; LANES]| v.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    let max = |v: &[f64; LANES]| v.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    Ok(Spans { u_lo: min(&u_lo), u_hi: max(&u_hi), w_lo: min(&w_lo), w_hi: max(&w_hi) })
}

/// Whether an edge normal of the polygon shows a gap larger than the tolerance to the
/// rectangle of centre `m` (maneuver frame) and half-widths `hx`, `hy` along the road's axes
/// (`u = (cos, -sin)`, `w = (sin, cos)`): the rectangle's smallest projection on an outward
/// normal `n` is `n · m - hx |n · u| - hy |n · w|`, the polygon's largest `n · a` for the
/// edge `(a, b)`. Branch-free over the edges, so that the loop vectorizes.
fn edges_separate_rect(vertices: &[[f32; 2]], m: [f64; 2], hx: f64, hy: f64, cos: f64, sin: f64) -> bool {
    let Some(last) = vertices.last() else {
        return false;
    };
    let mut a = [f64::from(last[0]), f64::from(last[1])];
    let mut separated = false;
    for v in vertices {
        let b = [f64::from(v[0]), f64::from(v[1])];
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (nu, nw) = (dy * cos + dx * sin, dy * sin - dx * cos);
        let gap = (dy * (m[0] - a[0]) - dx * (m[1] - a[1])) - hx * nu.abs() - hy * nw.abs();
        separated |= gap > 0.0 && gap * gap > TOL2 * (dx * dx + dy * dy);
        a = b;
    }
    separated
}

/// Whether the polygon may collide with the rectangle `r` (road axes, relative to the pose's
/// position). `exact` holds the vertices' spans once computed (shared by the road check and
/// the participants of one interval).
#[inline]
fn may_collide_rect(
    polygon: &ConvexPolygon<'_>,
    approx: &Spans,
    exact: &mut Option<Spans>,
    r: &Rect,
    (cos, sin, k): (f64, f64, usize),
) -> Result<bool, OccupancyError> {
    // 1. The road's axes, with the polygon's box.
    if approx.separate(r) {
        return Ok(false);
    }
    // 2. The maneuver frame's axes: the rectangle's box there against the polygon's.
    let (cx, cy) = (0.5 * (r.x_lo + r.x_hi), 0.5 * (r.y_lo + r.y_hi));
    let (hx, hy) = (0.5 * (r.x_hi - r.x_lo), 0.5 * (r.y_hi - r.y_lo));
    let (mx, my) = (cos * cx + sin * cy, cos * cy - sin * cx);
    let (ex, ey) = (hx * cos.abs() + hy * sin.abs(), hx * sin.abs() + hy * cos.abs());
    let rect_box = Rect { x_lo: mx - ex, x_hi: mx + ex, y_lo: my - ey, y_hi: my + ey };
    if boxes_separate(&polygon.bounds, &rect_box) {
        return Ok(false);
    }
    // 3. The road's axes (the rectangle's normals), with the vertices.
    let e = match exact {
        Some(e) => *e,
        None => *exact.insert(vertex_spans(polygon.vertices, cos, sin, k)?),
    };
    if e.separate(r) {
        return Ok(false);
    }
    // 4. The polygon's edge normals.
    Ok(!edges_separate_rect(polygon.vertices, [mx, my], hx, hy, cos, sin))
}

/// Whether the polygon may leave the band `(lo, hi)` of the road's `y` relative to the pose
/// (already narrowed by the tolerance on both sides).
#[inline]
fn may_leave(
    polygon: &ConvexPolygon<'_>,
    approx: &Spans,
    exact: &mut Option<Spans>,
    (lo, hi): (f64, f64),
    (cos, sin, k): (f64, f64, usize),
) -> Result<bool, OccupancyError> {
    if approx.inside_w(lo, hi) {
        return Ok(false);
    }
    let e = match exact {
        Some(e) => *e,
        None => *exact.insert(vertex_spans(polygon.vertices, cos, sin, k)?),
    };
    Ok(!e.inside_w(lo, hi))
}

fn check_participants(others: &[Oncoming]) -> Result<(), OccupancyError> {
    for (index, o) in others.iter().enumerate() {
        o.check().map_err(|e| match e {
            OccupancyError::Param { name, why } => OccupancyError::Participant { index, name, why },
            e => e,
        })?;
    }
    Ok(())
}

/// [`first_conflict`] with the pose, road and participants already checked.
fn conflict_checked<M: Maneuver + ?Sized>(
    m: &M,
    frame: &RigidTransform,
    others: &[Oncoming],
    road: &Road,
) -> Result<Verdict, OccupancyError> {
    let n = m.intervals();
    if n == 0 {
        return Err(OccupancyError::Empty);
    }
    let (cos, sin) = (frame.cos, frame.sin);
    let band = (road.y_min - frame.y + TOL, road.y_max - frame.y - TOL);
    for k in 0..n {
        let (t0, t1, polygon) = m.interval(k).ok_or(OccupancyError::MissingInterval(k))?;
        if !(t0 >= 0.0 && t0 <= t1 && t1 <= MAX_TIME_S) {
            return Err(OccupancyError::Time { interval: k });
        }
        let approx = box_spans(&polygon, cos, sin, k)?;
        let mut exact = None;
        let conflict = |cause| Ok(Verdict::Conflict { interval: k, t0, t1, cause });
        if may_leave(&polygon, &approx, &mut exact, band, (cos, sin, k))? {
            return conflict(Cause::Road);
        }
        for (i, o) in others.iter().enumerate() {
            let r = o.rect(t0, t1);
            let rel =
                Rect { x_lo: r.x_lo - frame.x, x_hi: r.x_hi - frame.x, y_lo: r.y_lo - frame.y, y_hi: r.y_hi - frame.y };
            if may_collide_rect(&polygon, &approx, &mut exact, &rel, (cos, sin, k))? {
                return conflict(Cause::Other(i));
            }
        }
    }
    Ok(Verdict::Safe)
}

/// The first interval of the maneuver, placed at `pose`, whose polygon may leave the road or
/// collide with a participant's occupancy over the same interval, or [`Verdict::Safe`]. The
/// road is checked before the participants, which are checked in order. Errors on every
/// invalid input (see [`OccupancyError`]); an error is never a verdict.
pub fn first_conflict<M: Maneuver + ?Sized>(
    m: &M,
    pose: &Pose,
    others: &[Oncoming],
    road: &Road,
) -> Result<Verdict, OccupancyError> {
    let frame = pose.transform()?;
    road.check()?;
    check_participants(others)?;
    conflict_checked(m, &frame, others, road)
}

/// The index of the first maneuver of `library`, in its order, whose [`first_conflict`] is
/// [`Verdict::Safe`]; `None` when every one may conflict. The pose, road and participants are
/// checked once, before any maneuver (so invalid inputs are an error even for an empty
/// library); the first maneuver that errors ends the search with its error, whatever follows.
pub fn first_safe<M: Maneuver>(
    library: &[M],
    pose: &Pose,
    others: &[Oncoming],
    road: &Road,
) -> Result<Option<usize>, OccupancyError> {
    let frame = pose.transform()?;
    road.check()?;
    check_participants(others)?;
    for (i, m) in library.iter().enumerate() {
        if conflict_checked(m, &frame, others, road)? == Verdict::Safe {
            return Ok(Some(i));
        }
    }
    Ok(None)
}
