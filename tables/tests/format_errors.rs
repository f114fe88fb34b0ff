//! One test per `FormatError` variant. Each starts from a valid table, changes bytes at the
//! offsets `docs/FORMAT.md` documents (so these tests also pin the documented layout), and
//! re-seals the checksum unless the checksum is what is under test.

use reachtab_tables::*;

// Offsets from docs/FORMAT.md.
const MAJOR: usize = 8;
const HEADER_LEN_FIELD: usize = 12;
const FILE_LEN: usize = 16;
const KIND: usize = 28;
const NDIMS: usize = 32;
const NSECTIONS: usize = 36;
const NPARAMS: usize = 40;
const NSCALARS: usize = 44;
const CONTROL_ROLE: usize = 52;
const STORAGE_ORDER: usize = 60;
const AXES: usize = 128;
const PARAMS: usize = 384;
const SCALARS: usize = 640;
const SECTIONS: usize = 1664;
const SECTION_RECORD: usize = 104;

/// A 3 x 5 grid (the 60-byte value section leaves 4 bytes of padding before the next
/// section), two params, two scalars, value section first, metadata last.
fn valid() -> AlignedBytes {
    builder().build().expect("valid table")
}

fn builder() -> TableBuilder {
    let values: Vec<f32> = (0..15).map(|i| i as f32 - 7.0).collect();
    TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(-1.0, 1.0, 3), Axis::periodic(0.0, 6.0, 5)])
        .model(1, &[1.0, 0.5])
        .roles(Role::Maximize, Role::Minimize)
        .scalar("horizon", 2.0)
        .scalar("level", 0.25)
        .section_f32(SectionKind::Value, &[3, 5], &values)
        .metadata(&meta())
        .expect("metadata encodes")
}

fn meta() -> Metadata {
    Metadata {
        version: METADATA_VERSION,
        solver: "test".into(),
        created_unix_s: 1,
        spec_name: "t".into(),
        spec_path: None,
        spec_toml: "x = 1".into(),
        settings: vec![("k".into(), "v".into())],
        status: SolveStatus::Initial,
        steps: 0,
        wall_time_s: 0.0,
        threads: 1,
        notes: vec![],
    }
}

fn put_u32(b: &mut [u8], off: usize, v: u32) {
    b[off..off + 4].copy_from_slice(&v.to_le_bytes());
}
fn put_u64(b: &mut [u8], off: usize, v: u64) {
    b[off..off + 8].copy_from_slice(&v.to_le_bytes());
}
fn put_f64(b: &mut [u8], off: usize, v: f64) {
    b[off..off + 8].copy_from_slice(&v.to_le_bytes());
}
fn get_u64(b: &[u8], off: usize) -> u64 {
    u64::from_le_bytes(b[off..off + 8].try_into().unwrap())
}
fn reseal(b: &mut [u8]) {
    let c = checksum(b);
    put_u32(b, OFF_CHECKSUM, c);
}
/// Applies `edit`, re-seals, and returns the reader's verdict.
fn verdict(edit: impl FnOnce(&mut AlignedBytes)) -> FormatError {
    let mut b = valid();
    edit(&mut b);
    reseal(&mut b);
    Table::from_bytes(&b).expect_err("edited table must be refused")
}
fn section(i: usize) -> usize {
    SECTIONS + i * SECTION_RECORD
}

#[test]
fn the_valid_table_is_accepted() {
    let b = valid();
    let t = Table::from_bytes(&b).unwrap();
    assert_eq!(t.sections().len(), 2);
    assert_eq!(t.sections()[1].offset, 4096 + 64, "metadata follows the 60-byte value section, aligned");
}

#[test]
fn bad_magic() {
    let mut b = valid();
    b[1] = b'X';
    assert_eq!(Table::from_bytes(&b).unwrap_err(), FormatError::BadMagic);
    assert_eq!(Table::from_bytes(b"hello, world").unwrap_err(), FormatError::BadMagic);
}

#[test]
fn too_short() {
    let b = valid();
    assert_eq!(Table::from_bytes(&b[..100]).unwrap_err(), FormatError::TooShort { len: 100 });
    assert_eq!(Table::from_bytes(&[]).unwrap_err(), FormatError::TooShort { len: 0 });
}

#[test]
fn unsupported_version() {
    let e = verdict(|b| b[MAJOR..MAJOR + 2].copy_from_slice(&2u16.to_le_bytes()));
    assert_eq!(e, FormatError::UnsupportedVersion { major: 2, minor: 0, supported: 1 });
    assert!(e.to_string().contains("unsupported format version 2.0"));
}

#[test]
fn header_length() {
    assert_eq!(verdict(|b| put_u32(b, HEADER_LEN_FIELD, 2048)), FormatError::HeaderLength { found: 2048 });
}

#[test]
fn file_too_large() {
    assert_eq!(verdict(|b| put_u64(b, FILE_LEN, 1 << 41)), FormatError::FileTooLarge { declared: 1 << 41 });
}

#[test]
fn truncated() {
    let mut b = valid();
    let n = b.len();
    b.truncate(n - 1);
    assert_eq!(Table::from_bytes(&b).unwrap_err(), FormatError::Truncated { declared: n as u64, actual: n as u64 - 1 });
}

#[test]
fn trailing_bytes() {
    let b = valid();
    let mut longer = AlignedBytes::zeroed(b.len() + 64);
    longer[..b.len()].copy_from_slice(&b);
    assert_eq!(
        Table::from_bytes(&longer).unwrap_err(),
        FormatError::TrailingBytes { declared: b.len() as u64, actual: b.len() as u64 + 64 }
    );
}

#[test]
fn buffer_misaligned() {
    let b = valid();
    let mut shifted = AlignedBytes::zeroed(b.len() + 1);
    shifted[1..].copy_from_slice(&b);
    assert_eq!(Table::from_bytes(&shifted[1..]).unwrap_err(), FormatError::BufferMisaligned { misalignment: 1 });
}

#[test]
fn checksum_mismatch() {
    let mut b = valid();
    b[4096 + 3] ^= 0x10; // a value byte
    assert!(matches!(Table::from_bytes(&b).unwrap_err(), FormatError::ChecksumMismatch { .. }));
    // ...and the structure is still readable when the caller asks not to verify.
    let t = Table::from_bytes_with(&b, ReadOptions { verify_checksum: false }).unwrap();
    assert!(!t.checksum_ok());
}

#[test]
fn non_zero_reserved() {
    assert_eq!(verdict(|b| b[100] = 1), FormatError::NonZeroReserved { offset: 100 });
    assert_eq!(verdict(|b| b[4000] = 1), FormatError::NonZeroReserved { offset: 4000 });
    // An unused axis slot.
    assert_eq!(verdict(|b| b[AXES + 2 * 32 + 5] = 1), FormatError::NonZeroReserved { offset: AXES + 64 + 5 });
}

#[test]
fn newer_minor_version_may_use_reserved_bytes() {
    let mut b = valid();
    b[10..12].copy_from_slice(&7u16.to_le_bytes());
    b[100] = 1;
    reseal(&mut b);
    let t = Table::from_bytes(&b).expect("1.7 file readable by a 1.0 reader");
    assert_eq!(t.version(), (1, 7));
}

#[test]
fn unknown_table_kind() {
    assert_eq!(verdict(|b| put_u32(b, KIND, 99)), FormatError::UnknownTableKind { value: 99 });
}

#[test]
fn storage_order() {
    assert_eq!(verdict(|b| put_u32(b, STORAGE_ORDER, 2)), FormatError::StorageOrder { value: 2 });
}

#[test]
fn unknown_role() {
    assert_eq!(verdict(|b| put_u32(b, CONTROL_ROLE, 7)), FormatError::UnknownRole { input: "control", value: 7 });
}

#[test]
fn no_axes() {
    assert_eq!(verdict(|b| put_u32(b, NDIMS, 0)), FormatError::NoAxes);
}

#[test]
fn too_many_dims() {
    assert_eq!(verdict(|b| put_u32(b, NDIMS, 9)), FormatError::TooManyDims { ndims: 9 });
}

#[test]
fn axis_non_finite() {
    assert_eq!(verdict(|b| put_f64(b, AXES, f64::NAN)), FormatError::AxisNonFinite { axis: 0 });
    assert_eq!(verdict(|b| put_f64(b, AXES + 32 + 8, f64::INFINITY)), FormatError::AxisNonFinite { axis: 1 });
}

#[test]
fn axis_empty() {
    assert_eq!(verdict(|b| put_f64(b, AXES, 1.0)), FormatError::AxisEmpty { axis: 0 });
}

#[test]
fn axis_too_few_nodes() {
    assert_eq!(verdict(|b| put_u64(b, AXES + 16, 1)), FormatError::AxisTooFewNodes { axis: 0, n: 1 });
}

#[test]
fn axis_too_many_nodes() {
    let n = MAX_AXIS_NODES + 1;
    assert_eq!(verdict(|b| put_u64(b, AXES + 16, n)), FormatError::AxisTooManyNodes { axis: 0, n });
}

#[test]
fn axis_periodic_flag() {
    assert_eq!(verdict(|b| put_u32(b, AXES + 24, 2)), FormatError::AxisPeriodicFlag { axis: 0, value: 2 });
}

#[test]
fn too_many_params() {
    assert_eq!(verdict(|b| put_u32(b, NPARAMS, 33)), FormatError::TooManyParams { nparams: 33 });
}

#[test]
fn param_non_finite() {
    assert_eq!(verdict(|b| put_f64(b, PARAMS + 8, f64::NAN)), FormatError::ParamNonFinite { index: 1 });
}

#[test]
fn too_many_scalars() {
    assert_eq!(verdict(|b| put_u32(b, NSCALARS, 33)), FormatError::TooManyScalars { nscalars: 33 });
}

#[test]
fn scalar_name() {
    assert_eq!(verdict(|b| b[SCALARS] = b'H'), FormatError::ScalarName { index: 0 });
    // Non-NUL byte after the terminating NUL.
    assert_eq!(verdict(|b| b[SCALARS + 20] = b'x'), FormatError::ScalarName { index: 0 });
}

#[test]
fn duplicate_scalar() {
    let e = verdict(|b| {
        let first: [u8; 24] = b[SCALARS..SCALARS + 24].try_into().unwrap();
        b[SCALARS + 32..SCALARS + 56].copy_from_slice(&first);
    });
    assert_eq!(e, FormatError::DuplicateScalar { index: 1 });
}

#[test]
fn scalar_non_finite() {
    assert_eq!(verdict(|b| put_f64(b, SCALARS + 24, f64::NEG_INFINITY)), FormatError::ScalarNonFinite { index: 0 });
}

#[test]
fn too_many_sections() {
    assert_eq!(verdict(|b| put_u32(b, NSECTIONS, 17)), FormatError::TooManySections { nsections: 17 });
}

#[test]
fn unknown_section_kind() {
    assert_eq!(verdict(|b| put_u32(b, section(0), 99)), FormatError::UnknownSectionKind { section: 0, value: 99 });
}

#[test]
fn duplicate_section() {
    assert_eq!(
        verdict(|b| put_u32(b, section(1), SectionKind::Value as u32)),
        FormatError::DuplicateSection { section: 1 }
    );
}

#[test]
fn unknown_dtype() {
    assert_eq!(verdict(|b| put_u32(b, section(0) + 4, 99)), FormatError::UnknownDtype { section: 0, value: 99 });
}

#[test]
fn section_rank() {
    assert_eq!(verdict(|b| put_u32(b, section(0) + 24, 0)), FormatError::SectionRank { section: 0, rank: 0 });
    assert_eq!(verdict(|b| put_u32(b, section(0) + 24, 10)), FormatError::SectionRank { section: 0, rank: 10 });
}

#[test]
fn zero_extent() {
    assert_eq!(verdict(|b| put_u64(b, section(0) + 32, 0)), FormatError::ZeroExtent { section: 0 });
}

#[test]
fn element_count_overflow() {
    // A section of shape [2, 2^64 - 2] (safetensors' classic).
    let e = verdict(|b| {
        put_u32(b, section(1) + 24, 2);
        put_u64(b, section(1) + 32, 2);
        put_u64(b, section(1) + 40, 18_446_744_073_709_551_614);
    });
    assert_eq!(e, FormatError::ElementCountOverflow { section: Some(1) });
    // Count fits u64 but the byte count (x4 for f32) does not.
    let e = verdict(|b| put_u64(b, section(0) + 32, 1 << 62));
    assert_eq!(e, FormatError::ElementCountOverflow { section: Some(0) });
    // Grid: four axes of 2^24 nodes is 2^96 nodes.
    let e = verdict(|b| {
        put_u32(b, NDIMS, 4);
        for a in 0..4 {
            put_f64(b, AXES + 32 * a, 0.0);
            put_f64(b, AXES + 32 * a + 8, 1.0);
            put_u64(b, AXES + 32 * a + 16, MAX_AXIS_NODES);
        }
    });
    assert_eq!(e, FormatError::ElementCountOverflow { section: None });
}

#[test]
fn section_length() {
    let e = verdict(|b| put_u64(b, section(0) + 16, 64));
    assert_eq!(e, FormatError::SectionLength { section: 0, expected: 60, declared: 64 });
}

#[test]
fn section_misaligned() {
    let e = verdict(|b| put_u64(b, section(1) + 8, 4096 + 60));
    assert_eq!(e, FormatError::SectionMisaligned { section: 1, offset: 4096 + 60 });
}

#[test]
fn section_overlap() {
    assert_eq!(verdict(|b| put_u64(b, section(0) + 8, 4096 - 64)), FormatError::SectionOverlap { section: 0 });
}

#[test]
fn section_gap() {
    assert_eq!(verdict(|b| put_u64(b, section(1) + 8, 4096 + 128)), FormatError::SectionGap { section: 1 });
}

#[test]
fn section_out_of_bounds() {
    let e = verdict(|b| {
        let len = get_u64(b, section(1) + 16) + 64;
        put_u64(b, section(1) + 16, len);
        put_u64(b, section(1) + 32, len);
    });
    assert_eq!(e, FormatError::SectionOutOfBounds { section: 1 });
}

#[test]
fn non_zero_padding() {
    assert_eq!(verdict(|b| b[4096 + 61] = 1), FormatError::NonZeroPadding { offset: 4096 + 61 });
}

#[test]
fn uncovered_tail() {
    let b = valid();
    let n = b.len();
    let mut longer = AlignedBytes::zeroed(n + 64);
    longer[..n].copy_from_slice(&b);
    put_u64(&mut longer, FILE_LEN, n as u64 + 64);
    reseal(&mut longer);
    assert_eq!(
        Table::from_bytes(&longer).unwrap_err(),
        FormatError::UncoveredTail { end: n as u64, file_len: n as u64 + 64 }
    );
}

#[test]
fn missing_section() {
    let e = verdict(|b| put_u32(b, section(0), SectionKind::TimeToReach as u32));
    assert_eq!(e, FormatError::MissingSection { kind: "value" });
}

#[test]
fn section_shape() {
    let e = verdict(|b| {
        put_u64(b, section(0) + 32, 5);
        put_u64(b, section(0) + 40, 3);
    });
    assert_eq!(e, FormatError::SectionShape { section: 0 });
}

#[test]
fn every_message_names_its_problem_without_panicking() {
    // Display must work for every variant; spot-check that messages are specific.
    let e = FormatError::SectionOverlap { section: 3 };
    assert_eq!(e.to_string(), "section 3: overlaps what precedes it");
}

#[test]
fn builder_refuses_what_the_reader_would() {
    let err = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 2)])
        .section_f32(SectionKind::Value, &[3], &[0.0; 3])
        .build()
        .unwrap_err();
    assert!(matches!(err, WriteError::Invalid(FormatError::SectionShape { section: 0 })), "{err}");
    let err = builder().scalar("Bad Name", 1.0).build().unwrap_err();
    assert!(matches!(err, WriteError::ScalarName(_)));
    let err = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, f64::NAN, 2)])
        .section_f32(SectionKind::Value, &[2], &[0.0; 2])
        .build()
        .unwrap_err();
    assert!(matches!(err, WriteError::Invalid(FormatError::AxisNonFinite { axis: 0 })));
}
