//! Opening a table file: memory-mapped (the controller's way: no copy, pages loaded on
//! demand) or read into an aligned buffer. The crate's one `unsafe` block is here.

use crate::aligned::AlignedBytes;
use crate::error::FormatError;
use crate::table::{Header, ReadOptions, Table};
use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

/// Why a table file could not be opened.
#[derive(Debug)]
pub enum OpenError {
    /// The file could not be opened, mapped or read.
    Io {
        /// The file.
        path: PathBuf,
        /// The failure.
        source: io::Error,
    },
    /// The bytes are not a valid table.
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: FormatError,
    },
}

impl OpenError {
    /// The format error, if that is what this is.
    pub fn format_error(&self) -> Option<FormatError> {
        match self {
            Self::Format { source, .. } => Some(*source),
            Self::Io { .. } => None,
        }
    }
}

impl core::fmt::Display for OpenError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Io { path, .. } => write!(f, "cannot read {}", path.display()),
            Self::Format { path, .. } => write!(f, "{}: invalid table", path.display()),
        }
    }
}

impl std::error::Error for OpenError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Format { source, .. } => Some(source),
        }
    }
}

enum Storage {
    Mapped(memmap2::Mmap),
    Owned(AlignedBytes),
}

/// A table file, validated once when opened.
pub struct TableFile {
    storage: Storage,
    header: Header,
}

impl TableFile {
    /// Maps `path` and validates it (checksum included).
    ///
    /// A map reads the file's pages on demand, so if another process truncates the file in
    /// place while it is mapped, a later read of a page past the new end raises `SIGBUS` and
    /// ends the process: validation cannot guard bytes that disappear after it. reachtab's
    /// writer never does that (it renames a new file over the old one, which leaves a mapped
    /// inode whole). Where other programs may rewrite a table in place, use
    /// [`TableFile::read`], which copies the file into an aligned buffer once.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, OpenError> {
        Self::open_with(path, ReadOptions::default())
    }

    /// Maps `path` and validates it with explicit options.
    pub fn open_with(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, OpenError> {
        let path = path.as_ref();
        let io_err = |source| OpenError::Io { path: path.to_path_buf(), source };
        let file = File::open(path).map_err(io_err)?;
        let len = file.metadata().map_err(io_err)?.len();
        let storage = if len == 0 {
            // Zero-length maps are an error on some platforms; an empty file is simply short.
            Storage::Owned(AlignedBytes::zeroed(0))
        } else {
            // SAFETY: the map is read-only and private to this process. Rust's aliasing rules
            // only hold while nobody writes the file in place; reachtab never does (its writer
            // renames a complete temporary file over the target, which leaves a mapped inode
            // untouched), and a table directory is not a place for other writers. Validation
            // below reads the bytes once; a concurrent in-place writer could make later reads
            // disagree with it, which is why tables are written by rename only.
            #[allow(unsafe_code)]
            let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io_err)?;
            Storage::Mapped(map)
        };
        Self::validate(storage, path, options)
    }

    /// Reads `path` into an aligned buffer (no map) and validates it: one copy, and nothing a
    /// later change to the file can do to the bytes held.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, OpenError> {
        let path = path.as_ref();
        let io_err = |source| OpenError::Io { path: path.to_path_buf(), source };
        let mut file = File::open(path).map_err(io_err)?;
        let mut bytes = std::vec::Vec::new();
        file.read_to_end(&mut bytes).map_err(io_err)?;
        Self::validate(Storage::Owned(AlignedBytes::copy_from(&bytes)), path, ReadOptions::default())
    }

    /// Validates bytes already in memory.
    pub fn from_aligned(bytes: AlignedBytes, options: ReadOptions) -> Result<Self, FormatError> {
        let header = *Table::from_bytes_with(&bytes, options)?.header();
        Ok(Self { storage: Storage::Owned(bytes), header })
    }

    fn validate(storage: Storage, path: &Path, options: ReadOptions) -> Result<Self, OpenError> {
        let bytes: &[u8] = match &storage {
            Storage::Mapped(m) => m,
            Storage::Owned(b) => b,
        };
        let header = *Table::from_bytes_with(bytes, options)
            .map_err(|source| OpenError::Format { path: path.to_path_buf(), source })?
            .header();
        Ok(Self { storage, header })
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        match &self.storage {
            Storage::Mapped(m) => m,
            Storage::Owned(b) => b,
        }
    }

    /// The validated table.
    pub fn table(&self) -> Table<'_> {
        // The header was produced from exactly these bytes when the file was opened.
        Table { bytes: self.bytes(), header: self.header }
    }
}
