//! Every way a byte buffer can fail to be a valid table: one variant per check, payloads are
//! numbers and static names only, so the type works without an allocator.

use core::fmt;

/// Why [`Table::from_bytes`](crate::Table::from_bytes) refused a buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatError {
    /// The first eight bytes are not the .rtab signature: this is not a table.
    BadMagic,
    /// The buffer is shorter than the fixed header.
    TooShort {
        /// Bytes present.
        len: usize,
    },
    /// The file is of a major version this reader does not know.
    UnsupportedVersion {
        /// Major version in the file.
        major: u16,
        /// Minor version in the file.
        minor: u16,
        /// The one major version this reader supports.
        supported: u16,
    },
    /// The header-length field is not [`HEADER_LEN`](crate::HEADER_LEN).
    HeaderLength {
        /// Value found.
        found: u32,
    },
    /// The declared file length exceeds [`MAX_FILE_LEN`](crate::MAX_FILE_LEN).
    FileTooLarge {
        /// Declared length.
        declared: u64,
    },
    /// The buffer is shorter than the declared file length (a cut-off download or copy).
    Truncated {
        /// Declared length.
        declared: u64,
        /// Bytes present.
        actual: u64,
    },
    /// The buffer is longer than the declared file length.
    TrailingBytes {
        /// Declared length.
        declared: u64,
        /// Bytes present.
        actual: u64,
    },
    /// The buffer does not start at a multiple of [`BUFFER_ALIGN`](crate::BUFFER_ALIGN).
    BufferMisaligned {
        /// Start address modulo the required alignment.
        misalignment: usize,
    },
    /// The stored CRC-32 does not match the bytes: the file is corrupt.
    ChecksumMismatch {
        /// Checksum in the header.
        stored: u32,
        /// Checksum of the bytes.
        computed: u32,
    },
    /// A byte the format reserves (must be zero in this minor version) is not zero.
    NonZeroReserved {
        /// Byte offset in the file.
        offset: usize,
    },
    /// Unknown table kind.
    UnknownTableKind {
        /// Value found.
        value: u32,
    },
    /// Storage order other than row-major.
    StorageOrder {
        /// Value found.
        value: u32,
    },
    /// Unknown role code for the control or the disturbance.
    UnknownRole {
        /// `"control"` or `"disturbance"`.
        input: &'static str,
        /// Value found.
        value: u32,
    },
    /// The table has no axes.
    NoAxes,
    /// More axes than [`MAX_DIMS`](crate::MAX_DIMS).
    TooManyDims {
        /// Axes declared.
        ndims: u32,
    },
    /// An axis bound is NaN or infinite.
    AxisNonFinite {
        /// Axis index.
        axis: usize,
    },
    /// An axis has `lo >= hi`.
    AxisEmpty {
        /// Axis index.
        axis: usize,
    },
    /// An axis that `f64` holds but `f32` (the runtime's arithmetic) does not: a bound, the
    /// span `hi - lo`, the spacing or its inverse is infinite or zero in `f32`, or the bounds
    /// round to the same `f32`.
    AxisF32 {
        /// Axis index.
        axis: usize,
        /// Which quantity does not fit.
        what: &'static str,
    },
    /// An axis has fewer than 2 nodes.
    AxisTooFewNodes {
        /// Axis index.
        axis: usize,
        /// Nodes declared.
        n: u64,
    },
    /// An axis has more than [`MAX_AXIS_NODES`](crate::MAX_AXIS_NODES) nodes.
    AxisTooManyNodes {
        /// Axis index.
        axis: usize,
        /// Nodes declared.
        n: u64,
    },
    /// An axis's periodic flag is neither 0 nor 1.
    AxisPeriodicFlag {
        /// Axis index.
        axis: usize,
        /// Value found.
        value: u32,
    },
    /// More model parameters than [`MAX_PARAMS`](crate::MAX_PARAMS).
    TooManyParams {
        /// Parameters declared.
        nparams: u32,
    },
    /// A model parameter is NaN or infinite.
    ParamNonFinite {
        /// Parameter index.
        index: usize,
    },
    /// More scalars than [`MAX_SCALARS`](crate::MAX_SCALARS).
    TooManyScalars {
        /// Scalars declared.
        nscalars: u32,
    },
    /// A scalar name is empty, not `[a-z][a-z0-9_.]*`, or not NUL padded.
    ScalarName {
        /// Scalar index.
        index: usize,
    },
    /// Two scalars share a name.
    DuplicateScalar {
        /// Index of the second one.
        index: usize,
    },
    /// A scalar value is NaN or infinite.
    ScalarNonFinite {
        /// Scalar index.
        index: usize,
    },
    /// An axis label's name or unit is not UTF-8 text without control characters, NUL padded
    /// (format 1.1), or a label is given for an axis the table does not have.
    AxisLabelText {
        /// Axis index.
        axis: usize,
    },
    /// More sections than [`MAX_SECTIONS`](crate::MAX_SECTIONS).
    TooManySections {
        /// Sections declared.
        nsections: u32,
    },
    /// Unknown section kind.
    UnknownSectionKind {
        /// Section index.
        section: usize,
        /// Value found.
        value: u32,
    },
    /// Two sections of the same kind.
    DuplicateSection {
        /// Index of the second one.
        section: usize,
    },
    /// Unknown element type.
    UnknownDtype {
        /// Section index.
        section: usize,
        /// Value found.
        value: u32,
    },
    /// Rank 0 or above [`MAX_RANK`](crate::MAX_RANK).
    SectionRank {
        /// Section index.
        section: usize,
        /// Rank declared.
        rank: u32,
    },
    /// A shape entry is zero.
    ZeroExtent {
        /// Section index.
        section: usize,
    },
    /// Element or byte count of a section (or the grid) overflows `u64`/`usize`.
    ElementCountOverflow {
        /// Section index, or `None` for the grid.
        section: Option<usize>,
    },
    /// The section's byte length is not its element count times the element size.
    SectionLength {
        /// Section index.
        section: usize,
        /// Bytes the shape and dtype call for.
        expected: u64,
        /// Bytes declared.
        declared: u64,
    },
    /// A section does not start at a multiple of [`SECTION_ALIGN`](crate::SECTION_ALIGN).
    SectionMisaligned {
        /// Section index.
        section: usize,
        /// Offset declared.
        offset: u64,
    },
    /// A section starts before the previous one (or the header) ends.
    SectionOverlap {
        /// Section index.
        section: usize,
    },
    /// Bytes between two sections (or after the header) belong to no section.
    SectionGap {
        /// Section index.
        section: usize,
    },
    /// A section runs past the end of the file.
    SectionOutOfBounds {
        /// Section index.
        section: usize,
    },
    /// Alignment padding between sections is not zero.
    NonZeroPadding {
        /// Byte offset in the file.
        offset: u64,
    },
    /// Bytes after the last section belong to no section.
    UncoveredTail {
        /// Where the last section ends.
        end: u64,
        /// Declared file length.
        file_len: u64,
    },
    /// A section this table kind requires is missing.
    MissingSection {
        /// The kind required.
        kind: &'static str,
    },
    /// The axes do not fit the table kind (an occupancy table has one bounded time axis).
    KindAxes {
        /// The table kind's name.
        kind: &'static str,
        /// What its axes must be.
        expected: &'static str,
    },
    /// A section has the wrong dtype or shape for its kind in this table.
    SectionShape {
        /// Section index.
        section: usize,
    },
    /// A section that holds values has an element that is NaN or infinite (`time_to_reach`
    /// may hold `+inf`, "not reached"; nothing else may).
    NonFiniteValue {
        /// Section index.
        section: usize,
        /// The section's kind name.
        kind: &'static str,
        /// Index of the first such element (row-major).
        index: u64,
    },
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FormatError::*;
        match *self {
            BadMagic => write!(f, "not an .rtab table: bad magic bytes"),
            TooShort { len } => {
                write!(f, "truncated: {len} bytes is shorter than the {} byte header", crate::HEADER_LEN)
            }
            UnsupportedVersion { major, minor, supported } => {
                write!(f, "unsupported format version {major}.{minor}: this reader supports major version {supported}")
            }
            HeaderLength { found } => write!(f, "header length field is {found}, expected {}", crate::HEADER_LEN),
            FileTooLarge { declared } => {
                write!(f, "declared file length {declared} exceeds the limit of {} bytes", crate::MAX_FILE_LEN)
            }
            Truncated { declared, actual } => {
                write!(f, "truncated: header declares {declared} bytes, file has {actual}")
            }
            TrailingBytes { declared, actual } => {
                write!(f, "trailing bytes: header declares {declared} bytes, file has {actual}")
            }
            BufferMisaligned { misalignment } => {
                write!(f, "buffer starts {misalignment} bytes past a multiple of {}", crate::BUFFER_ALIGN)
            }
            ChecksumMismatch { stored, computed } => write!(
                f,
                "checksum mismatch: header says {stored:#010x}, bytes give {computed:#010x} (file is corrupt)"
            ),
            NonZeroReserved { offset } => write!(f, "reserved header byte at offset {offset} is not zero"),
            UnknownTableKind { value } => write!(f, "unknown table kind {value}"),
            StorageOrder { value } => write!(f, "unknown storage order {value} (only 1 = row-major)"),
            UnknownRole { input, value } => write!(f, "unknown {input} role {value}"),
            NoAxes => write!(f, "table has no axes"),
            TooManyDims { ndims } => write!(f, "{ndims} axes exceeds the maximum of {}", crate::MAX_DIMS),
            AxisNonFinite { axis } => write!(f, "axis {axis}: bound is not finite"),
            AxisEmpty { axis } => write!(f, "axis {axis}: lo >= hi"),
            AxisF32 { axis, what } => write!(f, "axis {axis}: {what} is not a finite, positive f32"),
            AxisTooFewNodes { axis, n } => write!(f, "axis {axis}: {n} nodes, at least 2 needed"),
            AxisTooManyNodes { axis, n } => {
                write!(f, "axis {axis}: {n} nodes exceeds the maximum of {}", crate::MAX_AXIS_NODES)
            }
            AxisPeriodicFlag { axis, value } => write!(f, "axis {axis}: periodic flag {value} is not 0 or 1"),
            TooManyParams { nparams } => {
                write!(f, "{nparams} model parameters exceeds the maximum of {}", crate::MAX_PARAMS)
            }
            ParamNonFinite { index } => {
                write!(f, "model parameter {index} is not finite, or beyond f32's range (|p| <= 3.4e38)")
            }
            TooManyScalars { nscalars } => {
                write!(f, "{nscalars} scalars exceeds the maximum of {}", crate::MAX_SCALARS)
            }
            ScalarName { index } => write!(f, "scalar {index}: invalid name"),
            AxisLabelText { axis } => write!(f, "axis {axis}: invalid label (UTF-8 name and unit, NUL padded)"),
            DuplicateScalar { index } => write!(f, "scalar {index}: name used twice"),
            ScalarNonFinite { index } => {
                write!(f, "scalar {index}: value is not finite, or beyond f32's range (|v| <= 3.4e38)")
            }
            TooManySections { nsections } => {
                write!(f, "{nsections} sections exceeds the maximum of {}", crate::MAX_SECTIONS)
            }
            UnknownSectionKind { section, value } => write!(f, "section {section}: unknown kind {value}"),
            DuplicateSection { section } => write!(f, "section {section}: a second section of the same kind"),
            UnknownDtype { section, value } => write!(f, "section {section}: unknown dtype {value}"),
            SectionRank { section, rank } => {
                write!(f, "section {section}: rank {rank} is not in 1..={}", crate::MAX_RANK)
            }
            ZeroExtent { section } => write!(f, "section {section}: a shape entry is zero"),
            ElementCountOverflow { section: Some(s) } => write!(f, "section {s}: element count overflows"),
            ElementCountOverflow { section: None } => write!(f, "grid node count overflows"),
            SectionLength { section, expected, declared } => {
                write!(f, "section {section}: length {declared} bytes, shape and dtype need {expected}")
            }
            SectionMisaligned { section, offset } => {
                write!(f, "section {section}: offset {offset} is not a multiple of {}", crate::SECTION_ALIGN)
            }
            SectionOverlap { section } => write!(f, "section {section}: overlaps what precedes it"),
            SectionGap { section } => write!(f, "section {section}: bytes before it belong to no section"),
            SectionOutOfBounds { section } => write!(f, "section {section}: runs past the end of the file"),
            NonZeroPadding { offset } => write!(f, "alignment padding at offset {offset} is not zero"),
            UncoveredTail { end, file_len } => {
                write!(f, "bytes {end}..{file_len} after the last section belong to no section")
            }
            MissingSection { kind } => write!(f, "required section `{kind}` is missing"),
            KindAxes { kind, expected } => write!(f, "a table of kind `{kind}` needs {expected}"),
            SectionShape { section } => write!(f, "section {section}: dtype or shape does not fit this table's grid"),
            NonFiniteValue { section, kind, index } => {
                write!(f, "section {section} ({kind}): element {index} is NaN or infinite")
            }
        }
    }
}

impl core::error::Error for FormatError {}
