//! Occupancy tables (format kind 5): one maneuver's precomputed occupancy, validated once by
//! [`OccupancyTable::new`] and then read without checks, allocation or panics. The table is a
//! [`Maneuver`], so [`first_conflict`](crate::occupancy::first_conflict) reads it in place.
//!
//! **Layout** (`docs/FORMAT.md`, "Occupancy tables"). One bounded grid axis, time, of
//! `K + 1` nodes from `0` to the horizon `T`: interval `k` (`k = 0..K`) is `[node(k),
//! node(k + 1)]`. Per interval a counter-clockwise convex polygon in the maneuver's frame
//! (`polygon_vertices`, `polygon_offsets`, `polygon_bounds`) and a zonotope of the vehicle's
//! state `(β, ψ, ψ', v, s_x, s_y)` (`zonotope_centers`, `zonotope_generators`,
//! `zonotope_offsets`); the reference maneuver's samples (`reference`); model id 0 with
//! [`OCCUPANCY_PARAMS`] parameters ([`TableParams`]).
//!
//! **Times.** `node(k) = k (T / K)` for `k < K`, the arithmetic of
//! [`Axis::node`](reachtab_tables::Axis::node) with `lo = 0`, and `node(K) = T` exactly (the
//! product can round past `T`). The nodes strictly increase: the reader's axis rule keeps the
//! spacing a normal `f32`, so `T / K` is at least `2^-24` of `T` and far above rounding.
//!
//! **What [`OccupancyTable::new`] checks**, each failure its own [`OccupancyTableError`]: the
//! kind; one bounded axis with `lo = 0` and `hi <=` [`MAX_TIME_S`]; all seven sections, with
//! their dtypes and lengths; polygon offsets from 0, non-decreasing, ending at the vertex
//! count, and each polygon accepted by [`ConvexPolygon::new`] (3 to [`MAX_VERTICES`](crate::occupancy::MAX_VERTICES) finite
//! vertices, counter-clockwise, strictly convex); each stored bounding box equal, as `f64`, to
//! its polygon's extremes; zonotope offsets from 0, non-decreasing, ending at the generator
//! count, and finite centres and generators; reference rows finite with non-decreasing times;
//! the model id and the parameters ([`TableParams::from_array`]). `O(V · MAX_VERTICES)` for
//! `V` vertices (the convexity test), once, at load.
//!
//! **What the accessors trust.** Only what `new` checked: they slice with `get` and answer
//! `None` beyond the interval count, never panic.

use crate::occupancy::{ConvexPolygon, MAX_TIME_S, Maneuver, PolygonError, Rect};
use reachtab_tables::{Section, SectionKind, Table, TableKind};

/// Number of parameters of an occupancy table (model id 0), in the order of
/// [`TableParams::to_array`].
pub const OCCUPANCY_PARAMS: usize = 31;

/// The states of a zonotope's centre and generators: `(β, ψ, ψ', v, s_x, s_y)`.
const STATES: usize = 6;

/// The parameters' names, in their stored order (for errors).
const PARAM_NAMES: [&str; OCCUPANCY_PARAMS] = [
    "m",
    "iz",
    "cf",
    "cr",
    "lf",
    "lr",
    "k1",
    "k2",
    "k3",
    "k4",
    "k5",
    "length",
    "width",
    "initial_lo.beta",
    "initial_lo.psi",
    "initial_lo.dpsi",
    "initial_lo.v",
    "initial_lo.s_x",
    "initial_lo.s_y",
    "initial_hi.beta",
    "initial_hi.psi",
    "initial_hi.dpsi",
    "initial_hi.v",
    "initial_hi.s_x",
    "initial_hi.s_y",
    "u_x",
    "u_y",
    "u_psi",
    "u_dpsi",
    "u_v",
    "r",
];

/// Why a table is not a usable occupancy table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OccupancyTableError {
    /// The table is of another kind (its kind's name).
    WrongKind {
        /// The table's kind.
        found: &'static str,
    },
    /// The axes are not one bounded time axis from 0 to at most [`MAX_TIME_S`].
    TimeAxis {
        /// What is wrong.
        why: &'static str,
    },
    /// A section is missing, or of the wrong dtype or length.
    Section {
        /// The section kind's name.
        kind: &'static str,
        /// What is wrong.
        why: &'static str,
    },
    /// An entry of `polygon_offsets` breaks the layout.
    PolygonOffsets {
        /// The entry's index.
        offset: usize,
        /// The rule it breaks.
        why: &'static str,
    },
    /// An interval's polygon is refused by [`ConvexPolygon::new`].
    Polygon {
        /// The interval.
        interval: usize,
        /// Why.
        error: PolygonError,
    },
    /// An interval's stored bounding box is not its polygon's.
    PolygonBounds {
        /// The interval.
        interval: usize,
    },
    /// An entry of `zonotope_offsets` breaks the layout.
    ZonotopeOffsets {
        /// The entry's index.
        offset: usize,
        /// The rule it breaks.
        why: &'static str,
    },
    /// An interval's zonotope centre or one of its generators is NaN or infinite.
    Zonotope {
        /// The interval.
        interval: usize,
    },
    /// A row of `reference` is refused.
    Reference {
        /// The row.
        row: usize,
        /// The rule it breaks.
        why: &'static str,
    },
    /// The model id is not 0.
    ModelId {
        /// The table's model id.
        found: u32,
    },
    /// The table does not have [`OCCUPANCY_PARAMS`] parameters.
    ParamCount {
        /// How many it has.
        found: usize,
    },
    /// A parameter is out of range.
    Param {
        /// Its index in the stored order.
        index: usize,
        /// Its name.
        name: &'static str,
        /// The rule it breaks.
        why: &'static str,
    },
}

impl core::fmt::Display for OccupancyTableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::WrongKind { found } => write!(f, "not an occupancy table: kind `{found}`"),
            Self::TimeAxis { why } => write!(f, "occupancy table: the time axis {why}"),
            Self::Section { kind, why } => write!(f, "occupancy table: section `{kind}` {why}"),
            Self::PolygonOffsets { offset, why } => write!(f, "occupancy table: polygon_offsets[{offset}] {why}"),
            Self::Polygon { interval, error } => write!(f, "occupancy table: interval {interval}: {error}"),
            Self::PolygonBounds { interval } => {
                write!(f, "occupancy table: interval {interval}: the stored bounding box is not its polygon's")
            }
            Self::ZonotopeOffsets { offset, why } => write!(f, "occupancy table: zonotope_offsets[{offset}] {why}"),
            Self::Zonotope { interval } => {
                write!(f, "occupancy table: interval {interval}: a zonotope centre or generator is not finite")
            }
            Self::Reference { row, why } => write!(f, "occupancy table: reference row {row}: {why}"),
            Self::ModelId { found } => write!(f, "occupancy table: model id {found}, expected 0"),
            Self::ParamCount { found } => {
                write!(f, "occupancy table: {found} parameters, expected {OCCUPANCY_PARAMS}")
            }
            Self::Param { index, name, why } => write!(f, "occupancy table: parameter {index} ({name}) {why}"),
        }
    }
}

impl core::error::Error for OccupancyTableError {}

/// The parameters of an occupancy table (model id 0): the vehicle, the initial set, the noise
/// and the reference's update period. Stored in this order ([`Self::to_array`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableParams {
    /// Mass (kg), `> 0`. Stored at 0.
    pub m: f64,
    /// Yaw moment of inertia (kg m²), `> 0`. Stored at 1.
    pub iz: f64,
    /// Front cornering stiffness (N/rad), `> 0`. Stored at 2.
    pub cf: f64,
    /// Rear cornering stiffness (N/rad), `> 0`. Stored at 3.
    pub cr: f64,
    /// Distance from the centre of gravity to the front axle (m), `> 0`. Stored at 4.
    pub lf: f64,
    /// Distance from the centre of gravity to the rear axle (m), `> 0`. Stored at 5.
    pub lr: f64,
    /// The tracking controller's gains `k1..k5`, each `>= 0`. Stored at 6..11.
    pub k: [f64; 5],
    /// The vehicle's length (m), `> 0`. Stored at 11.
    pub length: f64,
    /// The vehicle's width (m), `> 0`. Stored at 12.
    pub width: f64,
    /// The initial set's lower corner, states `(β, ψ, ψ', v, s_x, s_y)`. Stored at 13..19.
    pub initial_lo: [f64; 6],
    /// The initial set's upper corner, each `>=` the lower corner's. Stored at 19..25.
    pub initial_hi: [f64; 6],
    /// The noise half-widths `u_x, u_y, u_psi, u_dpsi, u_v`, each `>= 0`. Stored at 25..30.
    pub noise: [f64; 5],
    /// The reference's update period (s), `> 0`. Stored at 30.
    pub r: f64,
}

impl TableParams {
    /// Reads and checks the stored parameters: all finite; `m, iz, cf, cr, lf, lr, length,
    /// width, r > 0`; the gains and the noise `>= 0`; the initial set's lower corner at most
    /// its upper corner, state by state (an error names the lower corner's entry). The first
    /// parameter, in the stored order, that breaks a rule is the error.
    pub fn from_array(p: &[f64; OCCUPANCY_PARAMS]) -> Result<Self, OccupancyTableError> {
        for (index, (&v, &name)) in p.iter().zip(PARAM_NAMES.iter()).enumerate() {
            let why = if !v.is_finite() {
                Some("must be finite")
            } else {
                match index {
                    0..=5 | 11 | 12 | 30 if v <= 0.0 => Some("must be positive"),
                    6..=10 | 25..=29 if v < 0.0 => Some("must not be negative"),
                    13..=18 => match p.get(index + STATES) {
                        Some(&hi) if hi.is_finite() && v > hi => Some("must not exceed the upper corner's"),
                        _ => None,
                    },
                    _ => None,
                }
            };
            if let Some(why) = why {
                return Err(OccupancyTableError::Param { index, name, why });
            }
        }
        let [m, iz, cf, cr, lf, lr, k1, k2, k3, k4, k5, length, width, lo @ .., r] = *p;
        let [l0, l1, l2, l3, l4, l5, h0, h1, h2, h3, h4, h5, u0, u1, u2, u3, u4] = lo;
        Ok(Self {
            m,
            iz,
            cf,
            cr,
            lf,
            lr,
            k: [k1, k2, k3, k4, k5],
            length,
            width,
            initial_lo: [l0, l1, l2, l3, l4, l5],
            initial_hi: [h0, h1, h2, h3, h4, h5],
            noise: [u0, u1, u2, u3, u4],
            r,
        })
    }

    /// The stored form (inverse of [`Self::from_array`]).
    pub fn to_array(&self) -> [f64; OCCUPANCY_PARAMS] {
        let [k1, k2, k3, k4, k5] = self.k;
        let [l0, l1, l2, l3, l4, l5] = self.initial_lo;
        let [h0, h1, h2, h3, h4, h5] = self.initial_hi;
        let [u0, u1, u2, u3, u4] = self.noise;
        [
            self.m,
            self.iz,
            self.cf,
            self.cr,
            self.lf,
            self.lr,
            k1,
            k2,
            k3,
            k4,
            k5,
            self.length,
            self.width,
            l0,
            l1,
            l2,
            l3,
            l4,
            l5,
            h0,
            h1,
            h2,
            h3,
            h4,
            h5,
            u0,
            u1,
            u2,
            u3,
            u4,
            self.r,
        ]
    }
}

/// A validated occupancy table (see the module documentation): the maneuver's intervals, their
/// polygons and zonotopes, the reference and the parameters, borrowed from the table's bytes.
#[derive(Clone, Copy, Debug)]
pub struct OccupancyTable<'a> {
    intervals: usize,
    horizon: f64,
    spacing: f64,
    inverse_spacing: f64,
    reference: &'a [[f64; 6]],
    vertices: &'a [[f32; 2]],
    offsets: &'a [u32],
    bounds: &'a [[f32; 4]],
    centers: &'a [[f64; 6]],
    generators: &'a [[f64; 6]],
    zonotope_offsets: &'a [u32],
    params: TableParams,
}

/// The section of `kind`, refused when missing.
fn section<'a>(t: &Table<'a>, kind: SectionKind) -> Result<Section<'a>, OccupancyTableError> {
    t.section(kind).ok_or(OccupancyTableError::Section { kind: kind.name(), why: "is missing" })
}

fn wrong_dtype(kind: SectionKind) -> OccupancyTableError {
    OccupancyTableError::Section { kind: kind.name(), why: "has the wrong dtype" }
}

/// The rows of `N` columns of an `f64` section.
fn rows_f64<'a, const N: usize>(t: &Table<'a>, kind: SectionKind) -> Result<&'a [[f64; N]], OccupancyTableError> {
    let flat = section(t, kind)?.as_f64().ok_or(wrong_dtype(kind))?;
    match flat.as_chunks::<N>() {
        (rows, []) => Ok(rows),
        _ => Err(OccupancyTableError::Section { kind: kind.name(), why: "has the wrong number of columns" }),
    }
}

/// The rows of `N` columns of an `f32` section.
fn rows_f32<'a, const N: usize>(t: &Table<'a>, kind: SectionKind) -> Result<&'a [[f32; N]], OccupancyTableError> {
    let flat = section(t, kind)?.as_f32().ok_or(wrong_dtype(kind))?;
    match flat.as_chunks::<N>() {
        (rows, []) => Ok(rows),
        _ => Err(OccupancyTableError::Section { kind: kind.name(), why: "has the wrong number of columns" }),
    }
}

/// A `u32` offsets section of `intervals + 1` entries, from 0, non-decreasing, ending at
/// `end`. `Err((offset, why))` names the first entry that breaks a rule.
fn offsets<'a>(
    t: &Table<'a>,
    kind: SectionKind,
    intervals: usize,
    end: usize,
) -> Result<Result<&'a [u32], (usize, &'static str)>, OccupancyTableError> {
    let o = section(t, kind)?.as_u32().ok_or(wrong_dtype(kind))?;
    if o.len() != intervals.saturating_add(1) {
        return Err(OccupancyTableError::Section { kind: kind.name(), why: "must have intervals + 1 entries" });
    }
    if o.first() != Some(&0) {
        return Ok(Err((0, "must be 0")));
    }
    for (i, w) in o.windows(2).enumerate() {
        if let [a, b] = w
            && a > b
        {
            return Ok(Err((i + 1, "must not be below the previous entry")));
        }
    }
    if o.last().map(|&e| e as usize) != Some(end) {
        return Ok(Err((intervals, "must equal the number of rows it indexes")));
    }
    Ok(Ok(o))
}

impl<'a> OccupancyTable<'a> {
    /// Validates an occupancy table once (every rule of the module documentation); the first
    /// failure found is the error.
    pub fn new(table: &Table<'a>) -> Result<Self, OccupancyTableError> {
        use OccupancyTableError as E;
        if table.kind() != TableKind::Occupancy {
            return Err(E::WrongKind { found: table.kind().name() });
        }
        let axis = match table.axes() {
            [a] => *a,
            _ => return Err(E::TimeAxis { why: "must be the only axis" }),
        };
        if axis.periodic {
            return Err(E::TimeAxis { why: "must not be periodic" });
        }
        if axis.lo != 0.0 {
            return Err(E::TimeAxis { why: "must start at 0" });
        }
        if !(axis.hi > 0.0 && axis.hi <= MAX_TIME_S) {
            return Err(E::TimeAxis { why: "must end in (0, MAX_TIME_S]" });
        }
        let intervals = usize::try_from(axis.n.saturating_sub(1)).unwrap_or(0);
        if intervals == 0 {
            return Err(E::TimeAxis { why: "must have at least 2 nodes" });
        }

        let reference = rows_f64::<6>(table, SectionKind::Reference)?;
        let vertices = rows_f32::<2>(table, SectionKind::PolygonVertices)?;
        let bounds = rows_f32::<4>(table, SectionKind::PolygonBounds)?;
        if bounds.len() != intervals {
            let kind = SectionKind::PolygonBounds.name();
            return Err(E::Section { kind, why: "must have one row per interval" });
        }
        let centers = rows_f64::<STATES>(table, SectionKind::ZonotopeCenters)?;
        if centers.len() != intervals {
            let kind = SectionKind::ZonotopeCenters.name();
            return Err(E::Section { kind, why: "must have one row per interval" });
        }
        let generators = rows_f64::<STATES>(table, SectionKind::ZonotopeGenerators)?;
        let offsets_p = offsets(table, SectionKind::PolygonOffsets, intervals, vertices.len())?
            .map_err(|(offset, why)| E::PolygonOffsets { offset, why })?;

        // Polygons and their boxes. The offsets run from 0 to vertices.len() without falling,
        // so every slice exists; `get` keeps that a checked fact.
        for (interval, (w, b)) in offsets_p.windows(2).zip(bounds).enumerate() {
            let v = match w {
                [o0, o1] => vertices.get(*o0 as usize..*o1 as usize),
                _ => None,
            };
            let v = v.ok_or(E::PolygonOffsets { offset: interval, why: "must index the vertices" })?;
            let p = ConvexPolygon::new(v).map_err(|error| E::Polygon { interval, error })?;
            if p.bounds() != rect(b) {
                return Err(E::PolygonBounds { interval });
            }
        }

        // Zonotopes.
        let offsets_z = offsets(table, SectionKind::ZonotopeOffsets, intervals, generators.len())?
            .map_err(|(offset, why)| E::ZonotopeOffsets { offset, why })?;
        for (interval, (w, c)) in offsets_z.windows(2).zip(centers).enumerate() {
            let g = match w {
                [o0, o1] => generators.get(*o0 as usize..*o1 as usize),
                _ => None,
            };
            let g = g.ok_or(E::ZonotopeOffsets { offset: interval, why: "must index the generators" })?;
            if !c.iter().chain(g.iter().flatten()).all(|v| v.is_finite()) {
                return Err(E::Zonotope { interval });
            }
        }

        // The reference.
        let mut previous = f64::NEG_INFINITY;
        for (row, r) in reference.iter().enumerate() {
            if !r.iter().all(|v| v.is_finite()) {
                return Err(E::Reference { row, why: "must be finite" });
            }
            let [t, ..] = *r;
            if t < previous {
                return Err(E::Reference { row, why: "its time must not be below the previous row's" });
            }
            previous = t;
        }

        // The model.
        if table.model_id() != 0 {
            return Err(E::ModelId { found: table.model_id() });
        }
        let p: &[f64; OCCUPANCY_PARAMS] =
            table.params().try_into().map_err(|_| E::ParamCount { found: table.params().len() })?;
        let params = TableParams::from_array(p)?;

        let spacing = axis.spacing();
        Ok(Self {
            intervals,
            horizon: axis.hi,
            spacing,
            inverse_spacing: 1.0 / spacing,
            reference,
            vertices,
            offsets: offsets_p,
            bounds,
            centers,
            generators,
            zonotope_offsets: offsets_z,
            params,
        })
    }

    /// The number of intervals `K`.
    #[inline]
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// The horizon `T` (s): the end of the last interval.
    #[inline]
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// Node `k` (s), `k <= K` (beyond: `T`).
    #[inline]
    fn node(&self, k: usize) -> f64 {
        if k < self.intervals { k as f64 * self.spacing } else { self.horizon }
    }

    /// Interval `k`'s start and end times (s); `None` for `k >= K`.
    #[inline]
    pub fn times(&self, k: usize) -> Option<(f64, f64)> {
        (k < self.intervals).then(|| (self.node(k), self.node(k + 1)))
    }

    /// The interval containing `t` (s): `k` with `node(k) <= t < node(k + 1)`, and the last
    /// interval for `t = T`. A time on a node belongs to the later interval. `None` for a
    /// time outside `[0, T]` or NaN.
    #[inline]
    pub fn interval_at(&self, t: f64) -> Option<usize> {
        if !(t >= 0.0 && t <= self.horizon) {
            return None;
        }
        let last = self.intervals.checked_sub(1)?;
        // The estimate (truncation of a non-negative product below 2^24; the cast saturates)
        // is within one node of the answer; the steps settle it.
        let mut k = ((t * self.inverse_spacing) as usize).min(last);
        while k > 0 && self.node(k) > t {
            k -= 1;
        }
        while k < last && self.node(k + 1) <= t {
            k += 1;
        }
        Some(k)
    }

    /// Interval `k`'s polygon (maneuver frame, counter-clockwise), with its stored bounding
    /// box; `None` for `k >= K`.
    #[inline]
    pub fn polygon(&self, k: usize) -> Option<ConvexPolygon<'a>> {
        let o0 = *self.offsets.get(k)? as usize;
        let o1 = *self.offsets.get(k.checked_add(1)?)? as usize;
        let v = self.vertices.get(o0..o1)?;
        Some(ConvexPolygon::from_validated(v, rect(self.bounds.get(k)?)))
    }

    /// The reference maneuver's samples, rows `[t, s_x_d, s_y_d, psi_d, dpsi_d, v_d]`, times
    /// non-decreasing.
    #[inline]
    pub fn reference(&self) -> &'a [[f64; 6]] {
        self.reference
    }

    /// Interval `k`'s zonotope: its centre and its generators (possibly none), states
    /// `(β, ψ, ψ', v, s_x, s_y)`; `None` for `k >= K`.
    #[inline]
    pub fn zonotope(&self, k: usize) -> Option<(&'a [f64; 6], &'a [[f64; 6]])> {
        let o0 = *self.zonotope_offsets.get(k)? as usize;
        let o1 = *self.zonotope_offsets.get(k.checked_add(1)?)? as usize;
        Some((self.centers.get(k)?, self.generators.get(o0..o1)?))
    }

    /// The table's parameters.
    #[inline]
    pub fn params(&self) -> TableParams {
        self.params
    }
}

/// A stored box row `[x_lo, x_hi, y_lo, y_hi]` as a [`Rect`].
#[inline]
fn rect(b: &[f32; 4]) -> Rect {
    let [x_lo, x_hi, y_lo, y_hi] = *b;
    Rect { x_lo: x_lo.into(), x_hi: x_hi.into(), y_lo: y_lo.into(), y_hi: y_hi.into() }
}

impl Maneuver for OccupancyTable<'_> {
    #[inline]
    fn intervals(&self) -> usize {
        self.intervals
    }

    #[inline]
    fn interval(&self, k: usize) -> Option<(f64, f64, ConvexPolygon<'_>)> {
        let (t0, t1) = self.times(k)?;
        Some((t0, t1, self.polygon(k)?))
    }
}
