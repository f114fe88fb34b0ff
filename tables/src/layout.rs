//! Byte layout of the fixed .rtab header (format 1.x) and the small vocabularies stored in it.
//! `docs/FORMAT.md` is the prose version of this file; keep the two in step.

/// File signature. The high first byte and the CR LF / EOF bytes catch text-mode transfers
/// and files that are not tables, as PNG's signature does.
pub const MAGIC: [u8; 8] = [0x89, b'R', b'T', b'A', b'B', b'\r', b'\n', 0x1a];
/// Major version written and the newest one read. A reader refuses any other major version.
pub const VERSION_MAJOR: u16 = 1;
/// Minor version written. Newer minors only add meaning to bytes that are reserved (zero)
/// here, so a 1.0 reader accepts a 1.n file and ignores what it does not know. 1.1 gives the
/// axes names and units; 1.2 adds the occupancy tables' sections (kinds 7 to 13).
pub const VERSION_MINOR: u16 = 2;

/// Length of the fixed header in bytes; the first section starts right after it.
pub const HEADER_LEN: usize = 4096;
/// Every section starts at a multiple of this many bytes (one cache line; enough for any
/// SIMD load and for `f64`).
pub const SECTION_ALIGN: usize = 64;
/// The buffer handed to the reader must start at a multiple of this (so `f64` views are
/// aligned). Memory maps are page aligned; `AlignedBytes` provides it for owned buffers.
pub const BUFFER_ALIGN: usize = 8;

/// Most grid axes a table may have.
pub const MAX_DIMS: usize = 8;
/// Most axes of one section's shape (a time series of a `MAX_DIMS` grid has one more).
pub const MAX_RANK: usize = MAX_DIMS + 1;
/// Most sections in one table.
pub const MAX_SECTIONS: usize = 16;
/// Most model parameters.
pub const MAX_PARAMS: usize = 32;
/// Most named scalar results.
pub const MAX_SCALARS: usize = 32;
/// Bytes of a scalar's name, NUL padded.
pub const SCALAR_NAME_LEN: usize = 24;
/// Bytes of an axis label's name, and of its unit: UTF-8, NUL padded (format 1.1).
pub const AXIS_LABEL_LEN: usize = 24;
/// Most nodes along one axis. Keeps every node index exact in `f32` arithmetic.
pub const MAX_AXIS_NODES: u64 = 1 << 24;
/// Largest file the reader accepts (1 TiB): a declared length beyond it is refused before any
/// arithmetic is done with it.
pub const MAX_FILE_LEN: u64 = 1 << 40;

// Preamble, bytes [0, 128).
pub(crate) const OFF_MAGIC: usize = 0;
pub(crate) const OFF_VERSION_MAJOR: usize = 8;
pub(crate) const OFF_VERSION_MINOR: usize = 10;
pub(crate) const OFF_HEADER_LEN: usize = 12;
pub(crate) const OFF_FILE_LEN: usize = 16;
/// Offset of the CRC-32 field; the checksum is computed with these four bytes taken as zero.
pub const OFF_CHECKSUM: usize = 24;
pub(crate) const OFF_KIND: usize = 28;
pub(crate) const OFF_NDIMS: usize = 32;
pub(crate) const OFF_NSECTIONS: usize = 36;
pub(crate) const OFF_NPARAMS: usize = 40;
pub(crate) const OFF_NSCALARS: usize = 44;
pub(crate) const OFF_MODEL_ID: usize = 48;
pub(crate) const OFF_CONTROL_ROLE: usize = 52;
pub(crate) const OFF_DISTURBANCE_ROLE: usize = 56;
pub(crate) const OFF_STORAGE_ORDER: usize = 60;
pub(crate) const PREAMBLE_USED: usize = 64;
pub(crate) const PREAMBLE_LEN: usize = 128;

// Axis records: lo f64, hi f64, n u64, periodic u32, reserved u32.
pub(crate) const OFF_AXES: usize = PREAMBLE_LEN;
pub(crate) const AXIS_RECORD_LEN: usize = 32;
// Model parameters: f64 each.
pub(crate) const OFF_PARAMS: usize = OFF_AXES + MAX_DIMS * AXIS_RECORD_LEN;
// Scalars: name [u8; 24], value f64.
pub(crate) const OFF_SCALARS: usize = OFF_PARAMS + MAX_PARAMS * 8;
pub(crate) const SCALAR_RECORD_LEN: usize = SCALAR_NAME_LEN + 8;
// Section directory: kind u32, dtype u32, offset u64, length u64, rank u32, reserved u32,
// shape [u64; MAX_RANK].
pub(crate) const OFF_SECTIONS: usize = OFF_SCALARS + MAX_SCALARS * SCALAR_RECORD_LEN;
pub(crate) const SECTION_RECORD_LEN: usize = 32 + 8 * MAX_RANK;
// Axis labels (1.1): name [u8; 24], unit [u8; 24], UTF-8, NUL padded.
pub(crate) const OFF_LABELS: usize = OFF_SECTIONS + MAX_SECTIONS * SECTION_RECORD_LEN;
pub(crate) const LABEL_RECORD_LEN: usize = 2 * AXIS_LABEL_LEN;
pub(crate) const HEADER_USED: usize = OFF_LABELS + MAX_DIMS * LABEL_RECORD_LEN;
/// The first minor version with axis labels.
pub(crate) const LABELS_MINOR: u16 = 1;

const _: () = assert!(HEADER_USED <= HEADER_LEN);
const _: () = assert!(HEADER_LEN.is_multiple_of(SECTION_ALIGN));

/// Occupancy tables: states of a zonotope's centre and generators
/// `(β, ψ, ψ', v, s_x, s_y)`.
pub const OCCUPANCY_STATES: u64 = 6;
/// Occupancy tables: columns of a reference sample `[t, s_x_d, s_y_d, psi_d, dpsi_d, v_d]`.
pub const OCCUPANCY_REFERENCE_COLUMNS: u64 = 6;
/// The sections an occupancy table must have.
pub const OCCUPANCY_SECTIONS: [SectionKind; 7] = [
    SectionKind::Reference,
    SectionKind::PolygonVertices,
    SectionKind::PolygonOffsets,
    SectionKind::PolygonBounds,
    SectionKind::ZonotopeCenters,
    SectionKind::ZonotopeGenerators,
    SectionKind::ZonotopeOffsets,
];

/// The only storage order: row-major, the last axis varies fastest.
pub const STORAGE_ROW_MAJOR: u32 = 1;

/// What a table describes; decides which sections it must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum TableKind {
    /// A value function V(x) on a grid (BRS, BRT, reach–avoid, time to reach).
    ValueFunction = 1,
    /// A tracking-error bound: value of the relative game plus per-axis bounds (FaSTrack).
    TrackingErrorBound = 2,
    /// Capture sets per mode estimate (hidden-mode intersection).
    CaptureSet = 3,
    /// A safe-distance table (adaptive cruise control).
    SafeDistance = 4,
    /// An occupancy sequence (set-based prediction).
    Occupancy = 5,
}

impl TableKind {
    /// Decodes the stored number.
    pub const fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::ValueFunction,
            2 => Self::TrackingErrorBound,
            3 => Self::CaptureSet,
            4 => Self::SafeDistance,
            5 => Self::Occupancy,
            _ => return None,
        })
    }
    /// Stable lower-case name used by the CLI and in JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Self::ValueFunction => "value_function",
            Self::TrackingErrorBound => "tracking_error_bound",
            Self::CaptureSet => "capture_set",
            Self::SafeDistance => "safe_distance",
            Self::Occupancy => "occupancy",
        }
    }
}

/// What a section holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum SectionKind {
    /// Bincode-encoded `Metadata` (spec and provenance); `u8`, rank 1.
    Metadata = 1,
    /// The value function at the final time, shaped like the grid.
    Value = 2,
    /// Stored times of `ValueSlices`, `f64`, rank 1.
    Times = 3,
    /// The value function at each stored time: shape `[times, grid...]`.
    ValueSlices = 4,
    /// Earliest time from which each node reaches the target: shaped like the grid.
    TimeToReach = 5,
    /// The value at the start of the current convergence window (checkpoints only): shaped
    /// like the grid.
    WindowStart = 6,
    /// Occupancy tables: the reference maneuver's samples, `f64`, shape `[samples, 6]`, each
    /// row `[t, s_x_d, s_y_d, psi_d, dpsi_d, v_d]`.
    Reference = 7,
    /// Occupancy tables: every interval's polygon vertices, counter-clockwise, `f32`, shape
    /// `[vertices, 2]`.
    PolygonVertices = 8,
    /// Occupancy tables: where each interval's polygon starts in `polygon_vertices`, `u32`,
    /// shape `[intervals + 1]`.
    PolygonOffsets = 9,
    /// Occupancy tables: each polygon's bounding box `[x_lo, x_hi, y_lo, y_hi]` (the extremes
    /// of its vertices), `f32`, shape `[intervals, 4]`.
    PolygonBounds = 10,
    /// Occupancy tables: each interval's zonotope centre, `f64`, shape `[intervals, 6]`.
    ZonotopeCenters = 11,
    /// Occupancy tables: the zonotopes' generators one after another, `f64`, shape
    /// `[generators, 6]`.
    ZonotopeGenerators = 12,
    /// Occupancy tables: where each interval's generators start in `zonotope_generators`,
    /// `u32`, shape `[intervals + 1]`.
    ZonotopeOffsets = 13,
}

impl SectionKind {
    /// Decodes the stored number.
    pub const fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::Metadata,
            2 => Self::Value,
            3 => Self::Times,
            4 => Self::ValueSlices,
            5 => Self::TimeToReach,
            6 => Self::WindowStart,
            7 => Self::Reference,
            8 => Self::PolygonVertices,
            9 => Self::PolygonOffsets,
            10 => Self::PolygonBounds,
            11 => Self::ZonotopeCenters,
            12 => Self::ZonotopeGenerators,
            13 => Self::ZonotopeOffsets,
            _ => return None,
        })
    }
    /// Stable lower-case name used by the CLI and in JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Metadata => "metadata",
            Self::Value => "value",
            Self::Times => "times",
            Self::ValueSlices => "value_slices",
            Self::TimeToReach => "time_to_reach",
            Self::WindowStart => "window_start",
            Self::Reference => "reference",
            Self::PolygonVertices => "polygon_vertices",
            Self::PolygonOffsets => "polygon_offsets",
            Self::PolygonBounds => "polygon_bounds",
            Self::ZonotopeCenters => "zonotope_centers",
            Self::ZonotopeGenerators => "zonotope_generators",
            Self::ZonotopeOffsets => "zonotope_offsets",
        }
    }
}

/// Element type of a section.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Dtype {
    /// Raw bytes.
    U8 = 1,
    /// IEEE 754 binary32, little-endian.
    F32 = 2,
    /// IEEE 754 binary64, little-endian.
    F64 = 3,
    /// Unsigned 32-bit integer, little-endian.
    U32 = 4,
}

impl Dtype {
    /// Decodes the stored number.
    pub const fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            1 => Self::U8,
            2 => Self::F32,
            3 => Self::F64,
            4 => Self::U32,
            _ => return None,
        })
    }
    /// Bytes per element.
    pub const fn size(self) -> u64 {
        match self {
            Self::U8 => 1,
            Self::F32 | Self::U32 => 4,
            Self::F64 => 8,
        }
    }
    /// Stable lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::U8 => "u8",
            Self::F32 => "f32",
            Self::F64 => "f64",
            Self::U32 => "u32",
        }
    }
}

/// Which way a player pushes the value: the control of an avoid problem maximizes V (stays
/// out of the set V <= 0), the control of a reach problem minimizes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Role {
    /// The model has no such input (or it plays no part).
    Absent = 0,
    /// This input minimizes the Hamiltonian.
    Minimize = 1,
    /// This input maximizes the Hamiltonian.
    Maximize = 2,
}

impl Role {
    /// Decodes the stored number.
    pub const fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => Self::Absent,
            1 => Self::Minimize,
            2 => Self::Maximize,
            _ => return None,
        })
    }
    /// Stable lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Absent => "absent",
            Self::Minimize => "minimize",
            Self::Maximize => "maximize",
        }
    }
}

/// Rounds `x` up to a multiple of [`SECTION_ALIGN`]; `None` on overflow.
pub const fn align_up(x: u64) -> Option<u64> {
    let a = SECTION_ALIGN as u64;
    match x.checked_add(a - 1) {
        Some(v) => Some(v / a * a),
        None => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The numbers and names below are the file format (FORMAT.md's tables) and the CLI's JSON:
    // a change to any of them breaks files or scripts written today.

    #[test]
    fn table_kinds_decode_to_their_numbers_and_names() {
        let all = [
            (1, TableKind::ValueFunction, "value_function"),
            (2, TableKind::TrackingErrorBound, "tracking_error_bound"),
            (3, TableKind::CaptureSet, "capture_set"),
            (4, TableKind::SafeDistance, "safe_distance"),
            (5, TableKind::Occupancy, "occupancy"),
        ];
        for (n, kind, name) in all {
            assert_eq!(TableKind::from_u32(n), Some(kind), "kind {n}");
            assert_eq!(kind as u32, n);
            assert_eq!(kind.name(), name);
        }
        for n in [0, 6, 7, u32::MAX] {
            assert_eq!(TableKind::from_u32(n), None, "kind {n}");
        }
    }

    #[test]
    fn section_kinds_decode_to_their_numbers_and_names() {
        let all = [
            (1, SectionKind::Metadata, "metadata"),
            (2, SectionKind::Value, "value"),
            (3, SectionKind::Times, "times"),
            (4, SectionKind::ValueSlices, "value_slices"),
            (5, SectionKind::TimeToReach, "time_to_reach"),
            (6, SectionKind::WindowStart, "window_start"),
            (7, SectionKind::Reference, "reference"),
            (8, SectionKind::PolygonVertices, "polygon_vertices"),
            (9, SectionKind::PolygonOffsets, "polygon_offsets"),
            (10, SectionKind::PolygonBounds, "polygon_bounds"),
            (11, SectionKind::ZonotopeCenters, "zonotope_centers"),
            (12, SectionKind::ZonotopeGenerators, "zonotope_generators"),
            (13, SectionKind::ZonotopeOffsets, "zonotope_offsets"),
        ];
        for (n, kind, name) in all {
            assert_eq!(SectionKind::from_u32(n), Some(kind), "section kind {n}");
            assert_eq!(kind as u32, n);
            assert_eq!(kind.name(), name);
        }
        for n in [0, 14, u32::MAX] {
            assert_eq!(SectionKind::from_u32(n), None, "section kind {n}");
        }
    }

    #[test]
    fn dtypes_decode_to_their_numbers_names_and_sizes() {
        let all =
            [(1, Dtype::U8, "u8", 1), (2, Dtype::F32, "f32", 4), (3, Dtype::F64, "f64", 8), (4, Dtype::U32, "u32", 4)];
        for (n, dtype, name, size) in all {
            assert_eq!(Dtype::from_u32(n), Some(dtype), "dtype {n}");
            assert_eq!(dtype as u32, n);
            assert_eq!(dtype.name(), name);
            assert_eq!(dtype.size(), size);
        }
        for n in [0, 5, u32::MAX] {
            assert_eq!(Dtype::from_u32(n), None, "dtype {n}");
        }
    }

    #[test]
    fn roles_decode_to_their_numbers_and_names() {
        let all = [(0, Role::Absent, "absent"), (1, Role::Minimize, "minimize"), (2, Role::Maximize, "maximize")];
        for (n, role, name) in all {
            assert_eq!(Role::from_u32(n), Some(role), "role {n}");
            assert_eq!(role as u32, n);
            assert_eq!(role.name(), name);
        }
        for n in [3, u32::MAX] {
            assert_eq!(Role::from_u32(n), None, "role {n}");
        }
    }

    #[test]
    fn align_up_rounds_to_the_next_multiple_and_reports_overflow() {
        let a = SECTION_ALIGN as u64;
        for (x, want) in [(0, 0), (1, a), (a - 1, a), (a, a), (a + 1, 2 * a), (5 * a + 7, 6 * a)] {
            assert_eq!(align_up(x), Some(want), "align_up({x})");
        }
        assert_eq!(align_up(u64::MAX - a + 2), None);
        assert_eq!(align_up(u64::MAX - a + 1), Some(u64::MAX - a + 1));
    }
}
