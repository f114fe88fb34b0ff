//! The `.rtab` table format of reachtab.
//!
//! A table is a fixed 4096-byte little-endian header (signature, version, kind, grid axes,
//! model id and parameters, named scalars, a section directory and a CRC-32) followed by
//! 64-byte aligned sections that tile the rest of the file exactly. [`Table::from_bytes`]
//! validates a buffer once, without allocating, and every accessor after that is infallible.
//! With feature `std`: [`TableBuilder`] (the writer, atomic), [`Metadata`] (bincode) and
//! [`TableFile`] (memory-mapped opening). The byte layout is in `docs/FORMAT.md`.
#![no_std]
#![cfg_attr(not(feature = "std"), forbid(unsafe_code))]
#![cfg_attr(feature = "std", deny(unsafe_code))]
#![warn(missing_docs)]

#[cfg(target_endian = "big")]
compile_error!("reachtab tables are little-endian and viewed in place: big-endian targets are not supported");

#[cfg(feature = "std")]
extern crate std;

mod error;
mod layout;
mod table;

#[cfg(feature = "std")]
mod aligned;
#[cfg(feature = "std")]
mod file;
#[cfg(feature = "std")]
mod metadata;
#[cfg(feature = "std")]
mod writer;

pub use error::FormatError;
pub use layout::{
    AXIS_LABEL_LEN, BUFFER_ALIGN, Dtype, HEADER_LEN, MAGIC, MAX_AXIS_NODES, MAX_DIMS, MAX_FILE_LEN, MAX_PARAMS,
    MAX_RANK, MAX_SCALARS, MAX_SECTIONS, OCCUPANCY_REFERENCE_COLUMNS, OCCUPANCY_SECTIONS, OCCUPANCY_STATES,
    OFF_CHECKSUM, Role, SCALAR_NAME_LEN, SECTION_ALIGN, STORAGE_ROW_MAJOR, SectionKind, TableKind, VERSION_MAJOR,
    VERSION_MINOR, align_up,
};
pub use table::{Axis, AxisLabel, Header, ReadOptions, Scalar, Section, SectionInfo, Table, checksum};

#[cfg(feature = "std")]
pub use aligned::AlignedBytes;
#[cfg(feature = "std")]
pub use file::{OpenError, TableFile};
#[cfg(feature = "std")]
pub use metadata::{MAX_METADATA_LEN, METADATA_VERSION, Metadata, MetadataError, SolveStatus};
#[cfg(feature = "std")]
pub use writer::{TableBuilder, WriteError, stale_temporaries, write_atomic};
