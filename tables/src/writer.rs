//! The writer: lays out header and sections, checksums, re-validates the result with the
//! reader, and writes it atomically (temp file, fsync, rename).

use crate::aligned::AlignedBytes;
use crate::error::FormatError;
use crate::layout::*;
use crate::metadata::{Metadata, MetadataError};
use crate::table::{Axis, AxisLabel, Scalar, Table, checksum};
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::string::String;
use std::sync::atomic::{AtomicU64, Ordering};
use std::vec::Vec;

/// Why a table could not be built or written.
#[derive(Debug)]
pub enum WriteError {
    /// The assembled bytes fail validation (bad axes, NaN parameters, shape mismatch, ...).
    Invalid(FormatError),
    /// A scalar name is not `[a-z][a-z0-9_.]*` of at most 24 bytes.
    ScalarName(String),
    /// An axis label (its index) is not UTF-8 of at most 24 bytes without control characters,
    /// or there are more labels than axes.
    AxisLabel(usize),
    /// The metadata could not be encoded.
    Metadata(MetadataError),
    /// Writing the file failed.
    Io {
        /// The file being written.
        path: PathBuf,
        /// The failure.
        source: io::Error,
    },
}

impl core::fmt::Display for WriteError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Invalid(_) => write!(f, "table would be invalid"),
            Self::ScalarName(n) => write!(f, "invalid scalar name {n:?}: use [a-z][a-z0-9_.]*, at most 24 bytes"),
            Self::AxisLabel(i) => write!(
                f,
                "axis {i}: label needs at most 24 bytes of UTF-8 each for name and unit, no control characters, and an axis to name"
            ),
            Self::Metadata(_) => write!(f, "cannot encode the metadata section"),
            Self::Io { path, .. } => write!(f, "cannot write {}", path.display()),
        }
    }
}

impl std::error::Error for WriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Invalid(e) => Some(e),
            Self::Metadata(e) => Some(e),
            Self::Io { source, .. } => Some(source),
            Self::ScalarName(_) | Self::AxisLabel(_) => None,
        }
    }
}

impl From<FormatError> for WriteError {
    fn from(e: FormatError) -> Self {
        Self::Invalid(e)
    }
}

struct PendingSection {
    kind: SectionKind,
    dtype: Dtype,
    shape: Vec<u64>,
    data: Vec<u8>,
}

/// Assembles a table. Nothing is checked until [`TableBuilder::build`], which runs the same
/// validation as the reader, so a builder can never produce a table the reader refuses.
pub struct TableBuilder {
    kind: TableKind,
    axes: Vec<Axis>,
    model_id: u32,
    params: Vec<f64>,
    control_role: Role,
    disturbance_role: Role,
    scalars: Vec<(String, f64)>,
    labels: Vec<(String, String)>,
    sections: Vec<PendingSection>,
}

impl TableBuilder {
    /// A table of `kind` over `axes`, with no model and no sections yet.
    pub fn new(kind: TableKind, axes: &[Axis]) -> Self {
        Self {
            kind,
            axes: axes.to_vec(),
            model_id: 0,
            params: Vec::new(),
            control_role: Role::Absent,
            disturbance_role: Role::Absent,
            scalars: Vec::new(),
            labels: Vec::new(),
            sections: Vec::new(),
        }
    }

    /// Sets the model id and its parameter vector.
    pub fn model(mut self, id: u32, params: &[f64]) -> Self {
        self.model_id = id;
        self.params = params.to_vec();
        self
    }

    /// Sets the roles of the control and disturbance inputs.
    pub fn roles(mut self, control: Role, disturbance: Role) -> Self {
        self.control_role = control;
        self.disturbance_role = disturbance;
        self
    }

    /// Names the axes and their units, `(name, unit)` one per axis from the first (fewer than
    /// the axes leave the rest unnamed); each at most 24 bytes of UTF-8.
    pub fn axis_labels(mut self, labels: &[(&str, &str)]) -> Self {
        self.labels = labels.iter().map(|(n, u)| (String::from(*n), String::from(*u))).collect();
        self
    }

    /// Adds a named scalar result.
    pub fn scalar(mut self, name: &str, value: f64) -> Self {
        self.scalars.push((name.into(), value));
        self
    }

    /// Adds an `f32` section.
    pub fn section_f32(self, kind: SectionKind, shape: &[u64], data: &[f32]) -> Self {
        let bytes = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.section_raw(kind, Dtype::F32, shape, bytes)
    }

    /// Adds an `f64` section.
    pub fn section_f64(self, kind: SectionKind, shape: &[u64], data: &[f64]) -> Self {
        let bytes = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.section_raw(kind, Dtype::F64, shape, bytes)
    }

    /// Adds a `u32` section.
    pub fn section_u32(self, kind: SectionKind, shape: &[u64], data: &[u32]) -> Self {
        let bytes = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.section_raw(kind, Dtype::U32, shape, bytes)
    }

    /// Adds the metadata section.
    pub fn metadata(self, meta: &Metadata) -> Result<Self, WriteError> {
        let bytes = meta.encode().map_err(WriteError::Metadata)?;
        let len = bytes.len() as u64;
        Ok(self.section_raw(SectionKind::Metadata, Dtype::U8, &[len], bytes))
    }

    /// Adds a section of already little-endian bytes.
    pub fn section_raw(mut self, kind: SectionKind, dtype: Dtype, shape: &[u64], data: Vec<u8>) -> Self {
        self.sections.push(PendingSection { kind, dtype, shape: shape.to_vec(), data });
        self
    }

    /// Lays out, checksums and validates the table.
    pub fn build(&self) -> Result<AlignedBytes, WriteError> {
        use FormatError::*;
        let count = |n: usize, max: usize| -> Option<u32> { (n <= max).then_some(n as u32) };
        let ndims = count(self.axes.len(), MAX_DIMS).ok_or(TooManyDims { ndims: self.axes.len() as u32 })?;
        let nparams =
            count(self.params.len(), MAX_PARAMS).ok_or(TooManyParams { nparams: self.params.len() as u32 })?;
        let nscalars =
            count(self.scalars.len(), MAX_SCALARS).ok_or(TooManyScalars { nscalars: self.scalars.len() as u32 })?;
        let nsections = count(self.sections.len(), MAX_SECTIONS)
            .ok_or(TooManySections { nsections: self.sections.len() as u32 })?;
        if self.labels.len() > self.axes.len() {
            return Err(WriteError::AxisLabel(self.axes.len()));
        }
        let mut labels = Vec::with_capacity(self.labels.len());
        for (i, (name, unit)) in self.labels.iter().enumerate() {
            labels.push(AxisLabel::new(name, unit).ok_or(WriteError::AxisLabel(i))?);
        }
        let mut scalars = Vec::with_capacity(self.scalars.len());
        for (name, value) in &self.scalars {
            scalars.push(Scalar::new(name, *value).ok_or_else(|| WriteError::ScalarName(name.clone()))?);
        }

        // Layout: sections back to back from the end of the header, each 64-byte aligned.
        let mut offsets = Vec::with_capacity(self.sections.len());
        let mut end = HEADER_LEN as u64;
        for (i, s) in self.sections.iter().enumerate() {
            let off = align_up(end).ok_or(ElementCountOverflow { section: Some(i) })?;
            offsets.push(off);
            end = off + s.data.len() as u64;
        }
        if end > MAX_FILE_LEN {
            return Err(FileTooLarge { declared: end }.into());
        }
        let file_len = end;
        let mut buf = AlignedBytes::zeroed(file_len as usize);
        let out = buf.as_mut_slice();
        let mut put = |off: usize, bytes: &[u8]| out[off..off + bytes.len()].copy_from_slice(bytes);

        put(OFF_MAGIC, &MAGIC);
        put(OFF_VERSION_MAJOR, &VERSION_MAJOR.to_le_bytes());
        put(OFF_VERSION_MINOR, &VERSION_MINOR.to_le_bytes());
        put(OFF_HEADER_LEN, &(HEADER_LEN as u32).to_le_bytes());
        put(OFF_FILE_LEN, &file_len.to_le_bytes());
        put(OFF_KIND, &(self.kind as u32).to_le_bytes());
        put(OFF_NDIMS, &ndims.to_le_bytes());
        put(OFF_NSECTIONS, &nsections.to_le_bytes());
        put(OFF_NPARAMS, &nparams.to_le_bytes());
        put(OFF_NSCALARS, &nscalars.to_le_bytes());
        put(OFF_MODEL_ID, &self.model_id.to_le_bytes());
        put(OFF_CONTROL_ROLE, &(self.control_role as u32).to_le_bytes());
        put(OFF_DISTURBANCE_ROLE, &(self.disturbance_role as u32).to_le_bytes());
        put(OFF_STORAGE_ORDER, &STORAGE_ROW_MAJOR.to_le_bytes());
        for (i, a) in self.axes.iter().enumerate() {
            let off = OFF_AXES + i * AXIS_RECORD_LEN;
            put(off, &a.lo.to_le_bytes());
            put(off + 8, &a.hi.to_le_bytes());
            put(off + 16, &a.n.to_le_bytes());
            put(off + 24, &u32::from(a.periodic).to_le_bytes());
        }
        for (i, p) in self.params.iter().enumerate() {
            put(OFF_PARAMS + 8 * i, &p.to_le_bytes());
        }
        for (i, l) in labels.iter().enumerate() {
            let (name, unit) = l.raw();
            put(OFF_LABELS + i * LABEL_RECORD_LEN, name);
            put(OFF_LABELS + i * LABEL_RECORD_LEN + AXIS_LABEL_LEN, unit);
        }
        for (i, s) in scalars.iter().enumerate() {
            let off = OFF_SCALARS + i * SCALAR_RECORD_LEN;
            put(off, s.raw_name());
            put(off + SCALAR_NAME_LEN, &s.value.to_le_bytes());
        }
        for (i, (s, &data_off)) in self.sections.iter().zip(&offsets).enumerate() {
            let off = OFF_SECTIONS + i * SECTION_RECORD_LEN;
            // A shape longer than MAX_RANK is stored as rank only; the reader refuses it.
            put(off, &(s.kind as u32).to_le_bytes());
            put(off + 4, &(s.dtype as u32).to_le_bytes());
            put(off + 8, &data_off.to_le_bytes());
            put(off + 16, &(s.data.len() as u64).to_le_bytes());
            put(off + 24, &(s.shape.len() as u32).to_le_bytes());
            for (j, d) in s.shape.iter().take(MAX_RANK).enumerate() {
                put(off + 32 + 8 * j, &d.to_le_bytes());
            }
            put(data_off as usize, &s.data);
        }
        let crc = checksum(&buf);
        buf.as_mut_slice()[OFF_CHECKSUM..OFF_CHECKSUM + 4].copy_from_slice(&crc.to_le_bytes());
        Table::from_bytes(&buf)?;
        Ok(buf)
    }

    /// Builds and writes the table atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let bytes = self.build()?;
        write_atomic(path, &bytes).map_err(|source| WriteError::Io { path: path.to_path_buf(), source })
    }
}

/// Writes `bytes` to a sibling temporary file, fsyncs it, and renames it over `path`, so a
/// crash leaves either the old file or the complete new one under the real name, and a reader
/// that has the old file mapped keeps seeing the old bytes (rename replaces the directory
/// entry, not the mapped inode).
///
/// The temporary file is `.<name>.tmp-<pid>-<n>`, `n` counting this process's writes, so two
/// threads or processes writing the same path never share one (the last rename wins, and each
/// rename installs a complete table). A writer that was killed leaves its temporary behind;
/// after a successful write, those of `path` whose process is gone are removed (see
/// [`stale_temporaries`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let (dir, name) = dir_and_name(path)?;
    let mut tmp_name = temp_prefix(name);
    tmp_name.push(std::format!("{}-{}", std::process::id(), WRITES.fetch_add(1, Ordering::Relaxed)));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = File::create_new(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        // Make the rename itself durable.
        #[cfg(unix)]
        File::open(&dir)?.sync_all()?;
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    } else {
        for stale in stale_temporaries(path) {
            let _ = fs::remove_file(stale);
        }
    }
    result
}

/// Temporary files of [`write_atomic`] for `path` left by writers that are no longer running
/// (killed mid-write): `.<name>.tmp-<pid>-<n>` whose process does not exist. Where processes
/// cannot be looked up (no `/proc`), none are reported.
pub fn stale_temporaries(path: &Path) -> Vec<PathBuf> {
    let Ok((dir, name)) = dir_and_name(path) else { return Vec::new() };
    let prefix = temp_prefix(name);
    let Some(prefix) = prefix.to_str() else { return Vec::new() };
    let proc_fs = Path::new("/proc/self").exists();
    let Ok(entries) = fs::read_dir(&dir) else { return Vec::new() };
    let mut out = Vec::new();
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix(prefix)) else { continue };
        let Some((pid, n)) = rest.split_once('-') else { continue };
        if pid.parse::<u32>().is_err() || n.parse::<u64>().is_err() {
            continue;
        }
        if proc_fs && !Path::new("/proc").join(pid).exists() {
            out.push(dir.join(&file));
        }
    }
    out.sort();
    out
}

fn dir_and_name(path: &Path) -> io::Result<(PathBuf, &std::ffi::OsStr)> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?;
    Ok((dir, name))
}

fn temp_prefix(name: &std::ffi::OsStr) -> std::ffi::OsString {
    let mut p = std::ffi::OsString::from(".");
    p.push(name);
    p.push(".tmp-");
    p
}
