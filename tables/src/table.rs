//! The reader: `Table::from_bytes` validates a whole buffer once, without allocating; every
//! accessor afterwards is infallible.

use crate::error::FormatError;
use crate::layout::*;

/// One grid axis. Node-centred: a non-periodic axis has nodes at `lo + i dx`, `i = 0..n`,
/// including `hi`; a periodic axis covers `[lo, hi)` with no node at `hi`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Axis {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound (excluded on a periodic axis).
    pub hi: f64,
    /// Number of nodes, at least 2.
    pub n: u64,
    /// Whether the axis wraps around with period `hi - lo`.
    pub periodic: bool,
}

impl Axis {
    /// A non-periodic axis.
    pub const fn bounded(lo: f64, hi: f64, n: u64) -> Self {
        Self { lo, hi, n, periodic: false }
    }
    /// A periodic axis over `[lo, hi)`.
    pub const fn periodic(lo: f64, hi: f64, n: u64) -> Self {
        Self { lo, hi, n, periodic: true }
    }
    /// Node spacing: `(hi - lo) / (n - 1)`, or `(hi - lo) / n` on a periodic axis.
    pub fn spacing(&self) -> f64 {
        let cells = if self.periodic { self.n } else { self.n.saturating_sub(1) };
        (self.hi - self.lo) / cells as f64
    }
    /// Coordinate of node `i`.
    pub fn node(&self, i: u64) -> f64 {
        self.lo + i as f64 * self.spacing()
    }

    /// The format's rule for the runtime's `f32` arithmetic: both bounds, the span
    /// `hi - lo`, the spacing and its inverse are finite and positive (the span, spacing and
    /// inverse) in `f32`, and the bounds stay apart. `Err` names the quantity that does not.
    pub fn check_f32(&self) -> Result<(), &'static str> {
        let (lo, hi) = (self.lo as f32, self.hi as f32);
        if !(lo.is_finite() && hi.is_finite()) {
            return Err("a bound");
        }
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !positive(hi - lo) {
            return Err("the span hi - lo");
        }
        let dx = self.spacing();
        if !positive(dx as f32) || !(dx as f32).is_normal() {
            return Err("the spacing");
        }
        if !positive((1.0 / dx) as f32) {
            return Err("the inverse spacing");
        }
        Ok(())
    }
}

/// Whether `v` is finite and within `f32`'s range, so that the runtime's conversion to
/// `f32` stays finite.
pub fn fits_f32(v: f64) -> bool {
    v.is_finite() && v.abs() <= f32::MAX as f64
}

/// Bytes read between two looks at the values in [`scan_sections`]: small enough to stay in
/// the first-level cache, so the checksum and the finiteness check share one read.
const SCAN_CHUNK: usize = 16 * 1024;

/// The one pass over a table's bytes after its header fields were validated: the CRC-32 (when
/// `verify`) and the finiteness of every section that holds values, chunk by chunk. Returns the
/// computed checksum and the first non-finite value found.
fn scan_sections(bytes: &[u8], header: &Header, verify: bool) -> (Option<u32>, Option<FormatError>) {
    let mut h = crc32fast::Hasher::new();
    if verify {
        h.update(bytes.get(..OFF_CHECKSUM).unwrap_or(&[]));
        h.update(&[0u8; 4]);
        h.update(bytes.get(OFF_CHECKSUM + 4..HEADER_LEN).unwrap_or(&[]));
    }
    let mut found = None;
    let mut prev_end = HEADER_LEN;
    let sections = header.sections.get(..usize::from(header.nsections)).unwrap_or(&[]);
    for (index, info) in sections.iter().enumerate() {
        // Offsets and lengths were validated to tile the buffer, so these fit and slice.
        let start = usize::try_from(info.offset).unwrap_or(usize::MAX);
        let end = start.saturating_add(usize::try_from(info.length).unwrap_or(usize::MAX));
        if verify {
            h.update(bytes.get(prev_end..start).unwrap_or(&[]));
        }
        let data = bytes.get(start..end).unwrap_or(&[]);
        let rule = Finite::of(info.kind);
        let mut element = 0u64;
        for chunk in data.chunks(SCAN_CHUNK) {
            if verify {
                h.update(chunk);
            }
            if found.is_none()
                && let Some(at) = rule.first_bad(chunk, info.dtype)
            {
                found =
                    Some(FormatError::NonFiniteValue { section: index, kind: info.kind.name(), index: element + at });
            }
            element += (chunk.len() as u64) / info.dtype.size();
            if found.is_some() && !verify {
                break;
            }
        }
        prev_end = end;
    }
    (verify.then(|| h.finalize()), found)
}

macro_rules! all_finite {
    ($name:ident, $t:ty) => {
        /// Whether every element is finite: `x - x` is 0 for a finite `x` and NaN for NaN or
        /// an infinity, and a sum of them stays 0 until a NaN enters. Sixteen independent
        /// lanes, which the baseline x86-64 instruction set (SSE2) vectorizes without
        /// reassociating anything.
        fn $name(v: &[$t]) -> bool {
            let mut acc = [0.0 as $t; 16];
            let mut lanes = v.chunks_exact(16);
            for c in &mut lanes {
                for (a, x) in acc.iter_mut().zip(c) {
                    *a += x - x;
                }
            }
            let tail = lanes.remainder().iter().fold(0.0, |a, x| a + (x - x));
            acc.iter().fold(tail, |a, x| a + x) == 0.0
        }
    };
}
all_finite!(all_finite_f32, f32);
all_finite!(all_finite_f64, f64);

/// Which values a section may hold.
#[derive(Clone, Copy)]
enum Finite {
    /// Not values (metadata bytes).
    Unchecked,
    /// Finite only.
    Strict,
    /// Finite or `+inf` (`time_to_reach`: not reached).
    OrPlusInfinity,
}

impl Finite {
    fn of(kind: SectionKind) -> Self {
        match kind {
            SectionKind::Metadata | SectionKind::PolygonOffsets | SectionKind::ZonotopeOffsets => Self::Unchecked,
            SectionKind::TimeToReach => Self::OrPlusInfinity,
            SectionKind::Value
            | SectionKind::Times
            | SectionKind::ValueSlices
            | SectionKind::WindowStart
            | SectionKind::Reference
            | SectionKind::PolygonVertices
            | SectionKind::PolygonBounds
            | SectionKind::ZonotopeCenters
            | SectionKind::ZonotopeGenerators => Self::Strict,
        }
    }

    /// Index of the first element of `chunk` (of `dtype`) that breaks the rule.
    fn first_bad(self, chunk: &[u8], dtype: Dtype) -> Option<u64> {
        // A branch-free reduction first (it vectorizes); the position is looked for only once
        // a chunk is known to hold a bad element.
        let pos = |bad: bool, i: usize| bad.then_some(i as u64);
        match (self, dtype) {
            (Self::Unchecked, _) | (_, Dtype::U8 | Dtype::U32) => None,
            (Self::Strict, Dtype::F32) => {
                let v: &[f32] = bytemuck::try_cast_slice(chunk).ok()?;
                if all_finite_f32(v) {
                    return None;
                }
                v.iter().position(|x| !x.is_finite()).map(|i| i as u64)
            }
            (Self::Strict, Dtype::F64) => {
                let v: &[f64] = bytemuck::try_cast_slice(chunk).ok()?;
                if all_finite_f64(v) {
                    return None;
                }
                v.iter().position(|x| !x.is_finite()).map(|i| i as u64)
            }
            (Self::OrPlusInfinity, Dtype::F32) => {
                let v: &[f32] = bytemuck::try_cast_slice(chunk).ok()?;
                v.iter().enumerate().find_map(|(i, x)| pos(x.is_nan() || *x == f32::NEG_INFINITY, i))
            }
            (Self::OrPlusInfinity, Dtype::F64) => {
                let v: &[f64] = bytemuck::try_cast_slice(chunk).ok()?;
                v.iter().enumerate().find_map(|(i, x)| pos(x.is_nan() || *x == f64::NEG_INFINITY, i))
            }
        }
    }
}

/// A named scalar result stored in the header (levels, bounds, horizon, convergence).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scalar {
    name: [u8; SCALAR_NAME_LEN],
    name_len: u8,
    /// The value.
    pub value: f64,
}

impl Scalar {
    const EMPTY: Scalar = Scalar { name: [0; SCALAR_NAME_LEN], name_len: 0, value: 0.0 };

    /// The name, `[a-z][a-z0-9_.]*`, at most [`SCALAR_NAME_LEN`] bytes.
    pub fn name(&self) -> &str {
        let bytes = self.name.get(..usize::from(self.name_len)).unwrap_or(&[]);
        // Validated as ASCII when read or built, so this cannot fail.
        core::str::from_utf8(bytes).unwrap_or("")
    }

    /// Checks and packs a name; `None` if it is not a valid scalar name.
    pub fn new(name: &str, value: f64) -> Option<Self> {
        let bytes = name.as_bytes();
        if !valid_scalar_name(bytes) {
            return None;
        }
        let mut packed = [0u8; SCALAR_NAME_LEN];
        packed.get_mut(..bytes.len())?.copy_from_slice(bytes);
        Some(Scalar { name: packed, name_len: bytes.len() as u8, value })
    }

    #[cfg(feature = "std")]
    pub(crate) fn raw_name(&self) -> &[u8; SCALAR_NAME_LEN] {
        &self.name
    }
}

/// An axis's name and unit (format 1.1), e.g. `x_rel` and `m`; both empty when the table
/// gives none (a 1.0 file, or a writer that did not name the axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AxisLabel {
    name: [u8; AXIS_LABEL_LEN],
    name_len: u8,
    unit: [u8; AXIS_LABEL_LEN],
    unit_len: u8,
}

impl AxisLabel {
    /// No name, no unit.
    pub const EMPTY: AxisLabel =
        AxisLabel { name: [0; AXIS_LABEL_LEN], name_len: 0, unit: [0; AXIS_LABEL_LEN], unit_len: 0 };

    /// Packs a name and a unit; `None` unless each is UTF-8 of at most [`AXIS_LABEL_LEN`]
    /// bytes with no control character and no NUL.
    pub fn new(name: &str, unit: &str) -> Option<Self> {
        let (name, name_len) = pack_label(name.as_bytes())?;
        let (unit, unit_len) = pack_label(unit.as_bytes())?;
        Some(AxisLabel { name, name_len, unit, unit_len })
    }

    /// The axis's name (empty: unnamed).
    pub fn name(&self) -> &str {
        // Validated as UTF-8 when read or built, so this cannot fail.
        core::str::from_utf8(self.name.get(..usize::from(self.name_len)).unwrap_or(&[])).unwrap_or("")
    }

    /// The unit of its coordinate (empty: none given, or dimensionless).
    pub fn unit(&self) -> &str {
        core::str::from_utf8(self.unit.get(..usize::from(self.unit_len)).unwrap_or(&[])).unwrap_or("")
    }

    /// Whether neither a name nor a unit is given.
    pub fn is_empty(&self) -> bool {
        self.name_len == 0 && self.unit_len == 0
    }

    /// Reads a stored record (name bytes, unit bytes), refusing what [`AxisLabel::new`] would.
    fn from_record(name: &[u8; AXIS_LABEL_LEN], unit: &[u8; AXIS_LABEL_LEN]) -> Option<Self> {
        let (name, name_len) = unpack_label(name)?;
        let (unit, unit_len) = unpack_label(unit)?;
        Some(AxisLabel { name, name_len, unit, unit_len })
    }

    #[cfg(feature = "std")]
    pub(crate) fn raw(&self) -> (&[u8; AXIS_LABEL_LEN], &[u8; AXIS_LABEL_LEN]) {
        (&self.name, &self.unit)
    }
}

fn valid_label(b: &[u8]) -> bool {
    b.len() <= AXIS_LABEL_LEN && core::str::from_utf8(b).is_ok_and(|t| !t.chars().any(char::is_control))
}

fn pack_label(b: &[u8]) -> Option<([u8; AXIS_LABEL_LEN], u8)> {
    if !valid_label(b) {
        return None;
    }
    let mut packed = [0u8; AXIS_LABEL_LEN];
    packed.get_mut(..b.len())?.copy_from_slice(b);
    Some((packed, b.len() as u8))
}

fn unpack_label(raw: &[u8; AXIS_LABEL_LEN]) -> Option<([u8; AXIS_LABEL_LEN], u8)> {
    let len = raw.iter().position(|&c| c == 0).unwrap_or(AXIS_LABEL_LEN);
    let (text, pad) = raw.split_at(len);
    (valid_label(text) && pad.iter().all(|&c| c == 0)).then_some((*raw, len as u8))
}

fn valid_scalar_name(b: &[u8]) -> bool {
    match b.split_first() {
        Some((first, rest)) => {
            b.len() <= SCALAR_NAME_LEN
                && first.is_ascii_lowercase()
                && rest.iter().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == b'_' || *c == b'.')
        }
        None => false,
    }
}

/// One entry of the section directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SectionInfo {
    /// What the section holds.
    pub kind: SectionKind,
    /// Element type.
    pub dtype: Dtype,
    /// Byte offset in the file, a multiple of [`SECTION_ALIGN`].
    pub offset: u64,
    /// Byte length: exactly the element count times the element size.
    pub length: u64,
    rank: u8,
    shape: [u64; MAX_RANK],
}

impl SectionInfo {
    const EMPTY: SectionInfo = SectionInfo {
        kind: SectionKind::Metadata,
        dtype: Dtype::U8,
        offset: 0,
        length: 0,
        rank: 0,
        shape: [0; MAX_RANK],
    };

    /// Shape, outermost axis first.
    pub fn shape(&self) -> &[u64] {
        self.shape.get(..usize::from(self.rank)).unwrap_or(&[])
    }

    /// Number of elements.
    pub fn elements(&self) -> u64 {
        self.length / self.dtype.size()
    }
}

/// A validated section's bytes with its directory entry.
#[derive(Clone, Copy, Debug)]
pub struct Section<'a> {
    /// Directory entry.
    pub info: SectionInfo,
    /// The section's bytes, exactly `info.length` of them.
    pub bytes: &'a [u8],
}

impl<'a> Section<'a> {
    /// The elements as `f32`, or `None` if the dtype is not `F32`.
    pub fn as_f32(&self) -> Option<&'a [f32]> {
        match self.info.dtype {
            // Offsets are multiples of 64 in a buffer aligned to 8, so the cast cannot fail.
            Dtype::F32 => bytemuck::try_cast_slice(self.bytes).ok(),
            _ => None,
        }
    }
    /// The elements as `f64`, or `None` if the dtype is not `F64`.
    pub fn as_f64(&self) -> Option<&'a [f64]> {
        match self.info.dtype {
            Dtype::F64 => bytemuck::try_cast_slice(self.bytes).ok(),
            _ => None,
        }
    }
    /// The elements as `u32`, or `None` if the dtype is not `U32`.
    pub fn as_u32(&self) -> Option<&'a [u32]> {
        match self.info.dtype {
            Dtype::U32 => bytemuck::try_cast_slice(self.bytes).ok(),
            _ => None,
        }
    }
}

/// Everything in the fixed header, decoded and validated. Plain data (`Copy`): a mapped file
/// keeps one and hands out [`Table`]s that borrow the map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Header {
    version_major: u16,
    version_minor: u16,
    kind: TableKind,
    file_len: u64,
    checksum: u32,
    model_id: u32,
    control_role: Role,
    disturbance_role: Role,
    ndims: u8,
    axes: [Axis; MAX_DIMS],
    labels: [AxisLabel; MAX_DIMS],
    nparams: u8,
    params: [f64; MAX_PARAMS],
    nscalars: u8,
    scalars: [Scalar; MAX_SCALARS],
    nsections: u8,
    sections: [SectionInfo; MAX_SECTIONS],
}

/// Knobs of validation.
#[derive(Clone, Copy, Debug)]
pub struct ReadOptions {
    /// Verify the CRC-32 over the whole file (default: yes). `inspect` turns it off to show a
    /// corrupt table's header next to the mismatch; a controller should leave it on.
    pub verify_checksum: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self { verify_checksum: true }
    }
}

/// A validated table borrowing its bytes (a memory map, `include_bytes!`, or a buffer).
#[derive(Clone, Copy, Debug)]
pub struct Table<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) header: Header,
}

/// CRC-32 (IEEE) of a whole table with the checksum field read as zero.
pub fn checksum(bytes: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    let (head, rest) = bytes.split_at(OFF_CHECKSUM.min(bytes.len()));
    h.update(head);
    if rest.len() >= 4 {
        h.update(&[0u8; 4]);
        h.update(rest.get(4..).unwrap_or(&[]));
    } else {
        h.update(rest);
    }
    h.finalize()
}

struct Bytes<'b>(&'b [u8; HEADER_LEN]);

impl Bytes<'_> {
    fn arr<const N: usize>(&self, off: usize) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(src) = self.0.get(off..off + N) {
            out.copy_from_slice(src);
        }
        out
    }
    fn u16(&self, off: usize) -> u16 {
        u16::from_le_bytes(self.arr(off))
    }
    fn u32(&self, off: usize) -> u32 {
        u32::from_le_bytes(self.arr(off))
    }
    fn u64(&self, off: usize) -> u64 {
        u64::from_le_bytes(self.arr(off))
    }
    fn f64(&self, off: usize) -> f64 {
        f64::from_le_bytes(self.arr(off))
    }
    fn zero(&self, from: usize, to: usize) -> Result<(), FormatError> {
        match self.0.get(from..to) {
            Some(r) => match r.iter().position(|&b| b != 0) {
                Some(p) => Err(FormatError::NonZeroReserved { offset: from + p }),
                None => Ok(()),
            },
            None => Ok(()),
        }
    }
}

impl<'a> Table<'a> {
    /// Validates `bytes` as a table, checksum included. See [`FormatError`] for every check.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, FormatError> {
        Self::from_bytes_with(bytes, ReadOptions::default())
    }

    /// Validates with explicit options.
    pub fn from_bytes_with(bytes: &'a [u8], options: ReadOptions) -> Result<Self, FormatError> {
        let header = Header::parse(bytes, options)?;
        Ok(Table { bytes, header })
    }

    /// Rebuilds a table from a header that [`Table::from_bytes`] produced for these same bytes.
    /// Used by owners of a buffer (a memory map) that validated it once. Checks only that the
    /// lengths agree; a wrong pairing is a logic error that can give wrong data, never UB.
    pub fn from_validated(bytes: &'a [u8], header: Header) -> Option<Self> {
        (bytes.len() as u64 == header.file_len).then_some(Table { bytes, header })
    }

    /// The decoded header (plain data).
    pub fn header(&self) -> &Header {
        &self.header
    }
    /// The whole file.
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }
    /// What the table describes.
    pub fn kind(&self) -> TableKind {
        self.header.kind
    }
    /// `(major, minor)` format version of the file.
    pub fn version(&self) -> (u16, u16) {
        (self.header.version_major, self.header.version_minor)
    }
    /// Stored CRC-32.
    pub fn checksum(&self) -> u32 {
        self.header.checksum
    }
    /// Whether the stored checksum matches the bytes (always true for a table read with
    /// `verify_checksum`).
    pub fn checksum_ok(&self) -> bool {
        checksum(self.bytes) == self.header.checksum
    }
    /// Grid axes, outermost first (row-major storage: the last varies fastest).
    pub fn axes(&self) -> &[Axis] {
        self.header.axes.get(..usize::from(self.header.ndims)).unwrap_or(&[])
    }
    /// Each axis's name and unit, one per axis ([`AxisLabel::EMPTY`] where the table gives
    /// none).
    pub fn axis_labels(&self) -> &[AxisLabel] {
        self.header.labels.get(..usize::from(self.header.ndims)).unwrap_or(&[])
    }
    /// Total grid nodes (validated not to overflow).
    pub fn nodes(&self) -> u64 {
        self.axes().iter().map(|a| a.n).product()
    }
    /// Model id (0: none); the runtime's registry maps it to a model.
    pub fn model_id(&self) -> u32 {
        self.header.model_id
    }
    /// Model parameter vector, in the order the model documents.
    pub fn params(&self) -> &[f64] {
        self.header.params.get(..usize::from(self.header.nparams)).unwrap_or(&[])
    }
    /// Role of the model's control input.
    pub fn control_role(&self) -> Role {
        self.header.control_role
    }
    /// Role of the model's disturbance input.
    pub fn disturbance_role(&self) -> Role {
        self.header.disturbance_role
    }
    /// Named scalar results.
    pub fn scalars(&self) -> &[Scalar] {
        self.header.scalars.get(..usize::from(self.header.nscalars)).unwrap_or(&[])
    }
    /// The scalar called `name`.
    pub fn scalar(&self, name: &str) -> Option<f64> {
        self.scalars().iter().find(|s| s.name() == name).map(|s| s.value)
    }
    /// Section directory, in file order.
    pub fn sections(&self) -> &[SectionInfo] {
        self.header.sections.get(..usize::from(self.header.nsections)).unwrap_or(&[])
    }
    /// The section of a kind, if present.
    pub fn section(&self, kind: SectionKind) -> Option<Section<'a>> {
        let info = *self.sections().iter().find(|s| s.kind == kind)?;
        let start = usize::try_from(info.offset).ok()?;
        let end = start.checked_add(usize::try_from(info.length).ok()?)?;
        Some(Section { info, bytes: self.bytes.get(start..end)? })
    }
    /// The metadata section's bytes (bincode), if present.
    pub fn metadata_bytes(&self) -> Option<&'a [u8]> {
        self.section(SectionKind::Metadata).map(|s| s.bytes)
    }
}

impl Header {
    /// Total file length.
    pub fn file_len(&self) -> u64 {
        self.file_len
    }

    fn parse(bytes: &[u8], options: ReadOptions) -> Result<Header, FormatError> {
        use FormatError::*;
        if let Some(m) = bytes.get(OFF_MAGIC..OFF_MAGIC + MAGIC.len()) {
            if m != MAGIC {
                return Err(BadMagic);
            }
        } else if !MAGIC.starts_with(bytes) {
            return Err(BadMagic);
        }
        let fixed: &[u8; HEADER_LEN] = bytes.first_chunk().ok_or(TooShort { len: bytes.len() })?;
        let b = Bytes(fixed);

        let version_major = b.u16(OFF_VERSION_MAJOR);
        let version_minor = b.u16(OFF_VERSION_MINOR);
        if version_major != VERSION_MAJOR {
            return Err(UnsupportedVersion { major: version_major, minor: version_minor, supported: VERSION_MAJOR });
        }
        let header_len = b.u32(OFF_HEADER_LEN);
        if header_len as usize != HEADER_LEN {
            return Err(HeaderLength { found: header_len });
        }
        let file_len = b.u64(OFF_FILE_LEN);
        if file_len > MAX_FILE_LEN {
            return Err(FileTooLarge { declared: file_len });
        }
        let actual = bytes.len() as u64;
        if actual < file_len {
            return Err(Truncated { declared: file_len, actual });
        }
        if actual > file_len {
            return Err(TrailingBytes { declared: file_len, actual });
        }
        let misalignment = (bytes.as_ptr() as usize) % BUFFER_ALIGN;
        if misalignment != 0 {
            return Err(BufferMisaligned { misalignment });
        }
        let stored = b.u32(OFF_CHECKSUM);
        // The fields are read first and the checksum computed in the same pass over the bytes
        // that checks the values (`scan_sections`); a mismatch still takes precedence over
        // every later finding, since corruption explains it.
        let mismatch = |e: FormatError| {
            if options.verify_checksum {
                let computed = checksum(bytes);
                if computed != stored {
                    return ChecksumMismatch { stored, computed };
                }
            }
            e
        };
        let header = Self::parse_fields(bytes, &b, file_len, version_major, version_minor, stored).map_err(mismatch)?;
        let (computed, non_finite) = scan_sections(bytes, &header, options.verify_checksum);
        if let Some(computed) = computed
            && computed != stored
        {
            return Err(ChecksumMismatch { stored, computed });
        }
        match non_finite {
            Some(e) => Err(e),
            None => Ok(header),
        }
    }

    fn parse_fields(
        bytes: &[u8],
        b: &Bytes<'_>,
        file_len: u64,
        version_major: u16,
        version_minor: u16,
        stored: u32,
    ) -> Result<Header, FormatError> {
        use FormatError::*;
        // Bytes reserved in this minor version must be zero; a newer minor may use them.
        #[allow(clippy::absurd_extreme_comparisons)] // VERSION_MINOR is 0 today, not forever.
        let strict = version_minor <= VERSION_MINOR;
        if strict {
            b.zero(PREAMBLE_USED, PREAMBLE_LEN)?;
            b.zero(HEADER_USED, HEADER_LEN)?;
        }

        let kind_raw = b.u32(OFF_KIND);
        let kind = TableKind::from_u32(kind_raw).ok_or(UnknownTableKind { value: kind_raw })?;
        let order = b.u32(OFF_STORAGE_ORDER);
        if order != STORAGE_ROW_MAJOR {
            return Err(StorageOrder { value: order });
        }
        let role = |off, input| {
            let v = b.u32(off);
            Role::from_u32(v).ok_or(UnknownRole { input, value: v })
        };
        let control_role = role(OFF_CONTROL_ROLE, "control")?;
        let disturbance_role = role(OFF_DISTURBANCE_ROLE, "disturbance")?;
        let model_id = b.u32(OFF_MODEL_ID);

        // Axes.
        let ndims_raw = b.u32(OFF_NDIMS);
        if ndims_raw == 0 {
            return Err(NoAxes);
        }
        if ndims_raw as usize > MAX_DIMS {
            return Err(TooManyDims { ndims: ndims_raw });
        }
        let ndims = ndims_raw as usize;
        let mut axes = [Axis::default(); MAX_DIMS];
        let mut nodes: u64 = 1;
        for (i, axis) in axes.iter_mut().enumerate() {
            let off = OFF_AXES + i * AXIS_RECORD_LEN;
            if i >= ndims {
                if strict {
                    b.zero(off, off + AXIS_RECORD_LEN)?;
                }
                continue;
            }
            let lo = b.f64(off);
            let hi = b.f64(off + 8);
            let n = b.u64(off + 16);
            let flag = b.u32(off + 24);
            if strict {
                b.zero(off + 28, off + 32)?;
            }
            if !lo.is_finite() || !hi.is_finite() {
                return Err(AxisNonFinite { axis: i });
            }
            if lo >= hi {
                return Err(AxisEmpty { axis: i });
            }
            if n < 2 {
                return Err(AxisTooFewNodes { axis: i, n });
            }
            if n > MAX_AXIS_NODES {
                return Err(AxisTooManyNodes { axis: i, n });
            }
            let periodic = match flag {
                0 => false,
                1 => true,
                value => return Err(AxisPeriodicFlag { axis: i, value }),
            };
            nodes = nodes.checked_mul(n).ok_or(ElementCountOverflow { section: None })?;
            *axis = Axis { lo, hi, n, periodic };
            axis.check_f32().map_err(|what| AxisF32 { axis: i, what })?;
        }
        // Every grid-shaped section is indexed with usize, so the node count must fit one.
        usize::try_from(nodes).map_err(|_| ElementCountOverflow { section: None })?;

        // Axis labels: bytes reserved (zero) before 1.1.
        let mut labels = [AxisLabel::EMPTY; MAX_DIMS];
        if version_minor < LABELS_MINOR {
            b.zero(OFF_LABELS, HEADER_USED)?;
        } else {
            for (i, label) in labels.iter_mut().enumerate() {
                let off = OFF_LABELS + i * LABEL_RECORD_LEN;
                if i >= ndims {
                    if strict {
                        b.zero(off, off + LABEL_RECORD_LEN)?;
                    }
                    continue;
                }
                let name: [u8; AXIS_LABEL_LEN] = b.arr(off);
                let unit: [u8; AXIS_LABEL_LEN] = b.arr(off + AXIS_LABEL_LEN);
                *label = AxisLabel::from_record(&name, &unit).ok_or(AxisLabelText { axis: i })?;
            }
        }

        // Parameters.
        let nparams_raw = b.u32(OFF_NPARAMS);
        if nparams_raw as usize > MAX_PARAMS {
            return Err(TooManyParams { nparams: nparams_raw });
        }
        let nparams = nparams_raw as usize;
        let mut params = [0.0f64; MAX_PARAMS];
        for (i, p) in params.iter_mut().enumerate() {
            let off = OFF_PARAMS + i * 8;
            if i >= nparams {
                if strict {
                    b.zero(off, off + 8)?;
                }
                continue;
            }
            *p = b.f64(off);
            if !fits_f32(*p) {
                return Err(ParamNonFinite { index: i });
            }
        }

        // Scalars.
        let nscalars_raw = b.u32(OFF_NSCALARS);
        if nscalars_raw as usize > MAX_SCALARS {
            return Err(TooManyScalars { nscalars: nscalars_raw });
        }
        let nscalars = nscalars_raw as usize;
        let mut scalars = [Scalar::EMPTY; MAX_SCALARS];
        for i in 0..MAX_SCALARS {
            let off = OFF_SCALARS + i * SCALAR_RECORD_LEN;
            if i >= nscalars {
                if strict {
                    b.zero(off, off + SCALAR_RECORD_LEN)?;
                }
                continue;
            }
            let raw: [u8; SCALAR_NAME_LEN] = b.arr(off);
            let len = raw.iter().position(|&c| c == 0).unwrap_or(SCALAR_NAME_LEN);
            let (name, pad) = raw.split_at(len);
            if !valid_scalar_name(name) || pad.iter().any(|&c| c != 0) {
                return Err(ScalarName { index: i });
            }
            let value = b.f64(off + SCALAR_NAME_LEN);
            if !fits_f32(value) {
                return Err(ScalarNonFinite { index: i });
            }
            if scalars.iter().take(i).any(|s| s.name == raw) {
                return Err(DuplicateScalar { index: i });
            }
            if let Some(slot) = scalars.get_mut(i) {
                *slot = Scalar { name: raw, name_len: len as u8, value };
            }
        }

        // Sections: in file order, each 64-byte aligned right after the previous one, padding
        // zero, the last ending exactly at the end of the file.
        let nsections_raw = b.u32(OFF_NSECTIONS);
        if nsections_raw as usize > MAX_SECTIONS {
            return Err(TooManySections { nsections: nsections_raw });
        }
        let nsections = nsections_raw as usize;
        let mut sections = [SectionInfo::EMPTY; MAX_SECTIONS];
        let mut prev_end = HEADER_LEN as u64;
        for i in 0..MAX_SECTIONS {
            let off = OFF_SECTIONS + i * SECTION_RECORD_LEN;
            if i >= nsections {
                if strict {
                    b.zero(off, off + SECTION_RECORD_LEN)?;
                }
                continue;
            }
            let section = i;
            let kind_raw = b.u32(off);
            let kind = SectionKind::from_u32(kind_raw).ok_or(UnknownSectionKind { section, value: kind_raw })?;
            if sections.iter().take(i).any(|s| s.kind == kind) {
                return Err(DuplicateSection { section });
            }
            let dtype_raw = b.u32(off + 4);
            let dtype = Dtype::from_u32(dtype_raw).ok_or(UnknownDtype { section, value: dtype_raw })?;
            let offset = b.u64(off + 8);
            let length = b.u64(off + 16);
            let rank = b.u32(off + 24);
            if strict {
                b.zero(off + 28, off + 32)?;
            }
            if rank == 0 || rank as usize > MAX_RANK {
                return Err(SectionRank { section, rank });
            }
            let mut shape = [0u64; MAX_RANK];
            let mut count: u64 = 1;
            for (j, s) in shape.iter_mut().enumerate() {
                let so = off + 32 + 8 * j;
                if j >= rank as usize {
                    if strict {
                        b.zero(so, so + 8)?;
                    }
                    continue;
                }
                *s = b.u64(so);
                if *s == 0 {
                    return Err(ZeroExtent { section });
                }
                count = count.checked_mul(*s).ok_or(ElementCountOverflow { section: Some(section) })?;
            }
            let expected = count.checked_mul(dtype.size()).ok_or(ElementCountOverflow { section: Some(section) })?;
            if expected != length {
                return Err(SectionLength { section, expected, declared: length });
            }
            if !offset.is_multiple_of(SECTION_ALIGN as u64) {
                return Err(SectionMisaligned { section, offset });
            }
            if offset < prev_end {
                return Err(SectionOverlap { section });
            }
            // prev_end <= offset <= MAX_FILE_LEN, so this cannot overflow.
            let padded = align_up(prev_end).ok_or(SectionOutOfBounds { section })?;
            if offset > padded {
                return Err(SectionGap { section });
            }
            let end = offset.checked_add(length).ok_or(SectionOutOfBounds { section })?;
            if end > file_len {
                return Err(SectionOutOfBounds { section });
            }
            check_padding(bytes, prev_end, offset)?;
            prev_end = end;
            if let Some(slot) = sections.get_mut(i) {
                *slot = SectionInfo { kind, dtype, offset, length, rank: rank as u8, shape };
            }
        }
        if prev_end != file_len {
            return Err(UncoveredTail { end: prev_end, file_len });
        }

        let header = Header {
            version_major,
            version_minor,
            kind,
            file_len,
            checksum: stored,
            model_id,
            control_role,
            disturbance_role,
            ndims: ndims as u8,
            axes,
            labels,
            nparams: nparams as u8,
            params,
            nscalars: nscalars as u8,
            scalars,
            nsections: nsections as u8,
            sections,
        };
        header.check_kind()?;
        Ok(header)
    }

    /// Kind-specific requirements: which sections must exist and fit the grid.
    fn check_kind(&self) -> Result<(), FormatError> {
        let grid: &[Axis] = &self.axes[..usize::from(self.ndims).min(MAX_DIMS)];
        let grid_shape =
            |s: &SectionInfo| s.rank as usize == grid.len() && s.shape().iter().zip(grid).all(|(a, ax)| *a == ax.n);
        let sections = &self.sections[..usize::from(self.nsections).min(MAX_SECTIONS)];
        // Occupancy tables: one time axis whose nodes bound the intervals.
        let intervals = match (self.kind, grid) {
            (TableKind::Occupancy, [t]) if t.n >= 2 && !t.periodic => Some(t.n - 1),
            _ => None,
        };
        if self.kind == TableKind::Occupancy && intervals.is_none() {
            return Err(FormatError::KindAxes {
                kind: TableKind::Occupancy.name(),
                expected: "one bounded time axis of at least 2 nodes",
            });
        }
        let matrix = |s: &SectionInfo, cols: u64| s.rank == 2 && s.shape()[1] == cols;
        let per_interval = |s: &SectionInfo, cols: u64| matrix(s, cols) && Some(s.shape()[0]) == intervals;
        for (i, s) in sections.iter().enumerate() {
            let ok = match s.kind {
                SectionKind::Metadata => s.dtype == Dtype::U8 && s.rank == 1,
                SectionKind::Value | SectionKind::TimeToReach | SectionKind::WindowStart => {
                    matches!(s.dtype, Dtype::F32 | Dtype::F64) && grid_shape(s)
                }
                SectionKind::Times => s.dtype == Dtype::F64 && s.rank == 1,
                SectionKind::ValueSlices => {
                    matches!(s.dtype, Dtype::F32 | Dtype::F64)
                        && s.rank as usize == grid.len() + 1
                        && s.shape().iter().skip(1).zip(grid).all(|(a, ax)| *a == ax.n)
                        && sections
                            .iter()
                            .any(|t| t.kind == SectionKind::Times && t.shape().first() == s.shape().first())
                }
                SectionKind::Reference => s.dtype == Dtype::F64 && matrix(s, OCCUPANCY_REFERENCE_COLUMNS),
                SectionKind::PolygonVertices => s.dtype == Dtype::F32 && matrix(s, 2),
                SectionKind::PolygonBounds => s.dtype == Dtype::F32 && per_interval(s, 4),
                SectionKind::ZonotopeCenters => s.dtype == Dtype::F64 && per_interval(s, OCCUPANCY_STATES),
                SectionKind::ZonotopeGenerators => s.dtype == Dtype::F64 && matrix(s, OCCUPANCY_STATES),
                SectionKind::PolygonOffsets | SectionKind::ZonotopeOffsets => {
                    s.dtype == Dtype::U32 && s.rank == 1 && Some(s.shape()[0]) == intervals.map(|k| k + 1)
                }
            };
            if !ok {
                return Err(FormatError::SectionShape { section: i });
            }
        }
        match self.kind {
            TableKind::ValueFunction | TableKind::TrackingErrorBound => {
                if !sections.iter().any(|s| s.kind == SectionKind::Value) {
                    return Err(FormatError::MissingSection { kind: SectionKind::Value.name() });
                }
            }
            TableKind::Occupancy => {
                for kind in OCCUPANCY_SECTIONS {
                    if !sections.iter().any(|s| s.kind == kind) {
                        return Err(FormatError::MissingSection { kind: kind.name() });
                    }
                }
            }
            TableKind::CaptureSet | TableKind::SafeDistance => {}
        }
        Ok(())
    }
}

fn check_padding(bytes: &[u8], from: u64, to: u64) -> Result<(), FormatError> {
    // Both bounds are within the validated file length, which fits in usize (it is a slice).
    let (Ok(f), Ok(t)) = (usize::try_from(from), usize::try_from(to)) else {
        return Err(FormatError::NonZeroPadding { offset: from });
    };
    match bytes.get(f..t) {
        Some(pad) => match pad.iter().position(|&b| b != 0) {
            Some(p) => Err(FormatError::NonZeroPadding { offset: from + p as u64 }),
            None => Ok(()),
        },
        None => Err(FormatError::NonZeroPadding { offset: from }),
    }
}
