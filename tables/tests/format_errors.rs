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
const LABELS: usize = 3328;
const LABEL_RECORD: usize = 48;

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
        .axis_labels(&[("x_rel", "m"), ("heading", "rad")])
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
    let e = verdict(|b| b[MAJOR..MAJOR + 4].copy_from_slice(&[2, 0, 0, 0]));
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
    // Exactly MAX_FILE_LEN is a length the reader accepts: this buffer is then truncated.
    let n = valid().len() as u64;
    assert_eq!(
        verdict(|b| put_u64(b, FILE_LEN, MAX_FILE_LEN)),
        FormatError::Truncated { declared: MAX_FILE_LEN, actual: n }
    );
    assert_eq!(
        verdict(|b| put_u64(b, FILE_LEN, MAX_FILE_LEN + 1)),
        FormatError::FileTooLarge { declared: MAX_FILE_LEN + 1 }
    );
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

/// Everything the reader decodes from a table's header, for comparing two reads.
fn decoded(t: &Table) -> String {
    format!(
        "{:?}",
        (
            t.kind(),
            t.version(),
            t.axes(),
            t.axis_labels(),
            t.model_id(),
            t.params(),
            (t.control_role(), t.disturbance_role()),
            t.scalars(),
            t.sections(),
            t.header().file_len()
        )
    )
}

#[test]
fn every_byte_is_a_field_section_data_or_checked_zero() {
    // Invariant of the strict (same minor version) reader: a byte it ignores is a byte a
    // corrupted or hand-made file could carry unnoticed. So changing any one byte, then
    // re-sealing, must either be refused or change what the reader decodes, unless the byte
    // is section data (which the reader hands out as it is).
    let original = valid();
    let reference = decoded(&Table::from_bytes(&original).unwrap());
    let data: Vec<(usize, usize)> = Table::from_bytes(&original)
        .unwrap()
        .sections()
        .iter()
        .map(|s| (s.offset as usize, (s.offset + s.length) as usize))
        .collect();
    let mut ignored = Vec::new();
    for p in 0..original.len() {
        if (OFF_CHECKSUM..OFF_CHECKSUM + 4).contains(&p) || data.iter().any(|&(a, e)| (a..e).contains(&p)) {
            continue;
        }
        for flip in [0x01u8, 0x80] {
            let mut b = valid();
            b[p] ^= flip;
            reseal(&mut b);
            if let Ok(t) = Table::from_bytes(&b)
                && decoded(&t) == reference
            {
                ignored.push((p, flip));
            }
        }
    }
    assert!(ignored.is_empty(), "bytes changed without being refused or read: {ignored:?}");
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
fn axis_labels_read_back_and_bad_text_is_refused() {
    let t = Table::from_bytes(&valid()).unwrap().axis_labels().to_vec();
    assert_eq!([(t[0].name(), t[0].unit()), (t[1].name(), t[1].unit())], [("x_rel", "m"), ("heading", "rad")]);
    let name = |axis: usize| LABELS + axis * LABEL_RECORD;
    let unit = |axis: usize| LABELS + axis * LABEL_RECORD + 24;
    // Not UTF-8, a control character, a byte after the padding, a label past the last axis.
    assert_eq!(verdict(|b| b[name(0)] = 0xff), FormatError::AxisLabelText { axis: 0 });
    assert_eq!(verdict(|b| b[unit(1)] = b'\n'), FormatError::AxisLabelText { axis: 1 });
    assert_eq!(verdict(|b| b[name(1) + 20] = b'x'), FormatError::AxisLabelText { axis: 1 });
    assert_eq!(verdict(|b| b[name(2)] = b'x'), FormatError::NonZeroReserved { offset: name(2) });
    // Full 24 bytes with no NUL, and multi-byte UTF-8, are names.
    let full = "abcdefghijklmnopqrstuvwx";
    let b = builder().axis_labels(&[(full, "m/s²")]).build().unwrap();
    let l = Table::from_bytes(&b).unwrap().axis_labels()[0];
    assert_eq!((l.name(), l.unit()), (full, "m/s²"));
    assert!(Table::from_bytes(&b).unwrap().axis_labels()[1].is_empty());
    // The writer refuses what the reader would.
    for labels in [&[("abcdefghijklmnopqrstuvwxy", "")][..], &[("a\tb", "")], &[("a", ""), ("b", ""), ("c", "")]] {
        assert!(matches!(builder().axis_labels(labels).build(), Err(WriteError::AxisLabel(_))), "{labels:?}");
    }
}

#[test]
fn a_1_0_file_has_no_labels_and_its_label_bytes_must_be_zero() {
    let mut b = valid();
    b[10..12].copy_from_slice(&0u16.to_le_bytes());
    b[LABELS..LABELS + 2 * LABEL_RECORD].fill(0);
    reseal(&mut b);
    let t = Table::from_bytes(&b).expect("a 1.0 file");
    assert!(t.axis_labels().iter().all(|l| l.is_empty()));
    b[LABELS] = b'x';
    reseal(&mut b);
    assert_eq!(Table::from_bytes(&b).unwrap_err(), FormatError::NonZeroReserved { offset: LABELS });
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
fn every_variant_has_its_own_message_with_its_numbers() {
    use FormatError::*;
    let all = [
        BadMagic,
        TooShort { len: 101 },
        UnsupportedVersion { major: 102, minor: 103, supported: 1 },
        HeaderLength { found: 104 },
        FileTooLarge { declared: 105 },
        Truncated { declared: 106, actual: 107 },
        TrailingBytes { declared: 108, actual: 109 },
        BufferMisaligned { misalignment: 110 },
        ChecksumMismatch { stored: 111, computed: 112 },
        NonZeroReserved { offset: 113 },
        UnknownTableKind { value: 114 },
        StorageOrder { value: 115 },
        UnknownRole { input: "control", value: 116 },
        NoAxes,
        TooManyDims { ndims: 117 },
        AxisNonFinite { axis: 118 },
        AxisEmpty { axis: 119 },
        AxisF32 { axis: 120, what: "the spacing" },
        AxisTooFewNodes { axis: 121, n: 122 },
        AxisTooManyNodes { axis: 123, n: 124 },
        AxisPeriodicFlag { axis: 125, value: 126 },
        TooManyParams { nparams: 127 },
        ParamNonFinite { index: 128 },
        TooManyScalars { nscalars: 129 },
        ScalarName { index: 130 },
        DuplicateScalar { index: 131 },
        ScalarNonFinite { index: 132 },
        TooManySections { nsections: 133 },
        UnknownSectionKind { section: 134, value: 135 },
        DuplicateSection { section: 136 },
        UnknownDtype { section: 137, value: 138 },
        SectionRank { section: 139, rank: 140 },
        ZeroExtent { section: 141 },
        ElementCountOverflow { section: Some(142) },
        ElementCountOverflow { section: None },
        SectionLength { section: 143, expected: 144, declared: 145 },
        SectionMisaligned { section: 146, offset: 147 },
        SectionOverlap { section: 148 },
        SectionGap { section: 149 },
        SectionOutOfBounds { section: 150 },
        NonZeroPadding { offset: 151 },
        UncoveredTail { end: 152, file_len: 153 },
        MissingSection { kind: "value" },
        SectionShape { section: 154 },
        NonFiniteValue { section: 155, kind: "value", index: 156 },
        AxisLabelText { axis: 157 },
        KindAxes { kind: "occupancy", expected: "one bounded time axis" },
    ];
    // An exhaustive match without a wildcard: a new variant does not compile until it has an
    // index here, and the count below then fails until it is in the list.
    let index = |e: &FormatError| match e {
        BadMagic => 0,
        TooShort { .. } => 1,
        UnsupportedVersion { .. } => 2,
        HeaderLength { .. } => 3,
        FileTooLarge { .. } => 4,
        Truncated { .. } => 5,
        TrailingBytes { .. } => 6,
        BufferMisaligned { .. } => 7,
        ChecksumMismatch { .. } => 8,
        NonZeroReserved { .. } => 9,
        UnknownTableKind { .. } => 10,
        StorageOrder { .. } => 11,
        UnknownRole { .. } => 12,
        NoAxes => 13,
        TooManyDims { .. } => 14,
        AxisNonFinite { .. } => 15,
        AxisEmpty { .. } => 16,
        AxisF32 { .. } => 17,
        AxisTooFewNodes { .. } => 18,
        AxisTooManyNodes { .. } => 19,
        AxisPeriodicFlag { .. } => 20,
        TooManyParams { .. } => 21,
        ParamNonFinite { .. } => 22,
        TooManyScalars { .. } => 23,
        ScalarName { .. } => 24,
        DuplicateScalar { .. } => 25,
        ScalarNonFinite { .. } => 26,
        TooManySections { .. } => 27,
        UnknownSectionKind { .. } => 28,
        DuplicateSection { .. } => 29,
        UnknownDtype { .. } => 30,
        SectionRank { .. } => 31,
        ZeroExtent { .. } => 32,
        ElementCountOverflow { .. } => 33,
        SectionLength { .. } => 34,
        SectionMisaligned { .. } => 35,
        SectionOverlap { .. } => 36,
        SectionGap { .. } => 37,
        SectionOutOfBounds { .. } => 38,
        NonZeroPadding { .. } => 39,
        UncoveredTail { .. } => 40,
        MissingSection { .. } => 41,
        SectionShape { .. } => 42,
        NonFiniteValue { .. } => 43,
        AxisLabelText { .. } => 44,
        KindAxes { .. } => 45,
    };
    let mut seen = [false; 46];
    for e in &all {
        seen[index(e)] = true;
    }
    assert!(seen.iter().all(|s| *s), "variants missing from the list: {seen:?}");
    let messages: Vec<String> = all.iter().map(|e| e.to_string()).collect();
    for (e, m) in all.iter().zip(&messages) {
        // Every number the variant carries (101..=156 above) appears in its message.
        let numbers = match e {
            ChecksumMismatch { .. } => "0x0000006f 0x00000070".to_string(), // printed in hex
            _ => format!("{e:?}"),
        };
        for n in numbers
            .split(|c: char| !c.is_ascii_alphanumeric())
            .filter(|n| (n.len() == 3 && n.bytes().all(|c| c.is_ascii_digit())) || n.starts_with("0x"))
        {
            assert!(m.contains(n), "{e:?} prints {m:?}, without {n}");
        }
        assert_eq!(messages.iter().filter(|o| *o == m).count(), 1, "{m:?} is not specific to {e:?}");
    }
    assert_eq!(SectionOverlap { section: 3 }.to_string(), "section 3: overlaps what precedes it");
}

/// A 2 x 40 grid with the four sections that hold values: `value`, `time_to_reach` (every
/// third node `+inf`, "not reached"), `times` (f64) and `value_slices`.
fn with_value_sections() -> TableBuilder {
    let grid = [Axis::bounded(0.0, 1.0, 2), Axis::periodic(0.0, 4.0, 40)];
    let values: Vec<f32> = (0..80).map(|i| i as f32 * 0.5 - 3.0).collect();
    let ttr: Vec<f32> = (0..80).map(|i| if i % 3 == 0 { f32::INFINITY } else { i as f32 * 0.1 }).collect();
    let slices: Vec<f32> = values.iter().chain(&values).copied().collect();
    TableBuilder::new(TableKind::ValueFunction, &grid)
        .section_f32(SectionKind::Value, &[2, 40], &values)
        .section_f32(SectionKind::TimeToReach, &[2, 40], &ttr)
        .section_f64(SectionKind::Times, &[2], &[-1.0, 0.0])
        .section_f32(SectionKind::ValueSlices, &[2, 2, 40], &slices)
}

#[test]
fn non_finite_values_are_refused_in_f64_sections_too() {
    let grid = [Axis::bounded(0.0, 1.0, 2), Axis::periodic(0.0, 4.0, 40)];
    let values: Vec<f64> = (0..80).map(|i| f64::from(i) * 0.5 - 3.0).collect();
    let ttr: Vec<f64> = (0..80).map(|i| if i % 3 == 0 { f64::INFINITY } else { f64::from(i) * 0.1 }).collect();
    let slices: Vec<f64> = values.iter().chain(&values).copied().collect();
    let build = || {
        TableBuilder::new(TableKind::ValueFunction, &grid)
            .section_f64(SectionKind::Value, &[2, 40], &values)
            .section_f64(SectionKind::TimeToReach, &[2, 40], &ttr)
            .section_f64(SectionKind::Times, &[2], &[-1.0, 0.0])
            .section_f64(SectionKind::ValueSlices, &[2, 2, 40], &slices)
            .build()
            .expect("finite f64 tables build, +inf in time_to_reach is allowed")
    };
    let with = |i: usize, at: usize, v: f64| {
        let mut b = build();
        let off = section_start(&b, i) + 8 * at;
        b[off..off + 8].copy_from_slice(&v.to_le_bytes());
        reseal(&mut b);
        Table::from_bytes(&b).map(|_| ())
    };
    assert_eq!(with(1, 4, f64::INFINITY), Ok(()));
    assert_eq!(with(1, 4, -1e300), Ok(()), "time_to_reach may hold any finite f64");
    for v in [f64::NAN, f64::NEG_INFINITY] {
        assert_eq!(with(1, 4, v), Err(FormatError::NonFiniteValue { section: 1, kind: "time_to_reach", index: 4 }));
    }
    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(with(0, 79, v), Err(FormatError::NonFiniteValue { section: 0, kind: "value", index: 79 }));
        assert_eq!(with(3, 80, v), Err(FormatError::NonFiniteValue { section: 3, kind: "value_slices", index: 80 }));
    }
}

#[test]
fn value_slices_must_repeat_the_grid_shape() {
    // Same rank and length as the grid's [2, 2, 40], axes swapped: refused.
    let mut b = with_value_sections().build().unwrap();
    put_u64(&mut b, section(3) + 40, 40);
    put_u64(&mut b, section(3) + 48, 2);
    reseal(&mut b);
    assert_eq!(Table::from_bytes(&b).unwrap_err(), FormatError::SectionShape { section: 3 });
}

#[test]
fn value_slices_need_a_times_section_of_their_length() {
    let grid = [Axis::bounded(0.0, 1.0, 2), Axis::periodic(0.0, 4.0, 40)];
    let slices = vec![0.5f32; 3 * 80];
    let base =
        || TableBuilder::new(TableKind::ValueFunction, &grid).section_f32(SectionKind::Value, &[2, 40], &[0.0; 80]);
    // Three slices, two times: refused.
    let err = base()
        .section_f64(SectionKind::Times, &[2], &[-1.0, 0.0])
        .section_f32(SectionKind::ValueSlices, &[3, 2, 40], &slices)
        .build()
        .unwrap_err();
    assert!(matches!(err, WriteError::Invalid(FormatError::SectionShape { section: 2 })), "{err}");
    // No times at all: refused.
    let err = base().section_f32(SectionKind::ValueSlices, &[3, 2, 40], &slices).build().unwrap_err();
    assert!(matches!(err, WriteError::Invalid(FormatError::SectionShape { section: 1 })), "{err}");
    // Three and three: accepted.
    let ok = base().section_f64(SectionKind::Times, &[3], &[-2.0, -1.0, 0.0]).section_f32(
        SectionKind::ValueSlices,
        &[3, 2, 40],
        &slices,
    );
    assert!(ok.build().is_ok());
}

#[test]
fn the_largest_counts_of_params_and_scalars_are_allowed() {
    let params: Vec<f64> = (0..MAX_PARAMS).map(|i| i as f64).collect();
    let mut b = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 2)])
        .model(1, &params)
        .section_f32(SectionKind::Value, &[2], &[0.0, 1.0]);
    for i in 0..MAX_SCALARS {
        b = b.scalar(&format!("s{i}"), i as f64);
    }
    let bytes = b.build().expect("MAX_PARAMS params and MAX_SCALARS scalars fit");
    let t = Table::from_bytes(&bytes).unwrap();
    assert_eq!((t.params().len(), t.scalars().len()), (MAX_PARAMS, MAX_SCALARS));
    assert_eq!(t.scalar(&format!("s{}", MAX_SCALARS - 1)), Some((MAX_SCALARS - 1) as f64));
}

#[test]
fn eight_axes_with_value_slices_use_the_largest_rank() {
    let grid = [Axis::bounded(0.0, 1.0, 2); MAX_DIMS];
    let nodes = 1 << MAX_DIMS;
    let mut slice_shape = vec![1u64];
    slice_shape.extend([2u64; MAX_DIMS]);
    assert_eq!(slice_shape.len(), MAX_RANK);
    let b = TableBuilder::new(TableKind::ValueFunction, &grid)
        .section_f32(SectionKind::Value, &[2; MAX_DIMS], &vec![1.0; nodes])
        .section_f64(SectionKind::Times, &[1], &[0.0])
        .section_f32(SectionKind::ValueSlices, &slice_shape, &vec![1.0; nodes])
        .build()
        .expect("rank MAX_RANK is allowed");
    let t = Table::from_bytes(&b).unwrap();
    assert_eq!(t.section(SectionKind::ValueSlices).unwrap().info.shape(), &slice_shape[..]);
}

fn section_start(b: &[u8], i: usize) -> usize {
    get_u64(b, section(i) + 8) as usize
}

#[test]
fn non_finite_values_are_refused_in_every_value_section() {
    let b = with_value_sections().build().expect("finite tables build, +inf in time_to_reach is allowed");
    let t = Table::from_bytes(&b).unwrap();
    assert_eq!(t.section(SectionKind::TimeToReach).unwrap().as_f32().unwrap()[0], f32::INFINITY);
    let set_f32 = |i: usize, at: usize, v: f32| {
        move |b: &mut AlignedBytes| {
            let off = section_start(b, i) + 4 * at;
            b[off..off + 4].copy_from_slice(&v.to_le_bytes());
        }
    };
    let refused = |edit: &dyn Fn(&mut AlignedBytes)| {
        let mut b = with_value_sections().build().unwrap();
        edit(&mut b);
        reseal(&mut b);
        Table::from_bytes(&b).expect_err("a non-finite value must be refused")
    };
    for (v, name) in [(f32::NAN, "NaN"), (f32::INFINITY, "+inf"), (f32::NEG_INFINITY, "-inf")] {
        assert_eq!(
            refused(&set_f32(0, 77, v)),
            FormatError::NonFiniteValue { section: 0, kind: "value", index: 77 },
            "{name} in value"
        );
        assert_eq!(
            refused(&set_f32(3, 159, v)),
            FormatError::NonFiniteValue { section: 3, kind: "value_slices", index: 159 },
            "{name} in value_slices"
        );
    }
    // time_to_reach: +inf means "not reached"; NaN and -inf are refused.
    let mut b = with_value_sections().build().unwrap();
    set_f32(1, 5, f32::INFINITY)(&mut b);
    reseal(&mut b);
    assert!(Table::from_bytes(&b).is_ok());
    for v in [f32::NAN, f32::NEG_INFINITY] {
        assert_eq!(
            refused(&set_f32(1, 5, v)),
            FormatError::NonFiniteValue { section: 1, kind: "time_to_reach", index: 5 }
        );
    }
    // f64 times; a signalling-NaN bit pattern and a negative NaN too.
    for bits in [0x7ff0_0000_0000_0001u64, 0xfff8_0000_0000_0000, f64::INFINITY.to_bits()] {
        let e = refused(&|b: &mut AlignedBytes| {
            let off = section_start(b, 2) + 8;
            b[off..off + 8].copy_from_slice(&bits.to_le_bytes());
        });
        assert_eq!(e, FormatError::NonFiniteValue { section: 2, kind: "times", index: 1 });
    }
    // f32::MAX and the largest subnormal are finite values.
    let mut b = with_value_sections().build().unwrap();
    set_f32(0, 0, f32::MAX)(&mut b);
    set_f32(0, 1, -f32::MAX)(&mut b);
    set_f32(0, 2, f32::from_bits(0x007f_ffff))(&mut b);
    reseal(&mut b);
    assert!(Table::from_bytes(&b).is_ok());
}

#[test]
fn a_non_finite_value_is_found_past_the_first_chunk_and_checked_without_the_checksum() {
    // 40 000 f32 = 160 000 bytes: the scan reads in chunks of 16 KiB.
    let n = 40_000u64;
    let build = || {
        TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(-1.0, 1.0, n)])
            .section_f32(SectionKind::Value, &[n], &vec![0.25; n as usize])
            .build()
            .unwrap()
    };
    for at in [0usize, 4095, 4096, 4097, 39_999] {
        let mut b = build();
        let off = 4096 + 4 * at;
        b[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        // Unsealed: the checksum takes precedence (corruption explains the NaN)...
        assert!(matches!(Table::from_bytes(&b).unwrap_err(), FormatError::ChecksumMismatch { .. }));
        // ...without verification the NaN is still refused...
        let unverified = Table::from_bytes_with(&b, ReadOptions { verify_checksum: false }).unwrap_err();
        assert_eq!(unverified, FormatError::NonFiniteValue { section: 0, kind: "value", index: at as u64 });
        // ...and sealed, it is the finding.
        reseal(&mut b);
        assert_eq!(
            Table::from_bytes(&b).unwrap_err(),
            FormatError::NonFiniteValue { section: 0, kind: "value", index: at as u64 }
        );
    }
}

#[test]
fn a_field_error_in_a_corrupt_file_reads_as_a_checksum_mismatch() {
    let mut b = valid();
    put_u32(&mut b, KIND, 99);
    assert!(matches!(Table::from_bytes(&b).unwrap_err(), FormatError::ChecksumMismatch { .. }));
    let e = Table::from_bytes_with(&b, ReadOptions { verify_checksum: false }).unwrap_err();
    assert_eq!(e, FormatError::UnknownTableKind { value: 99 });
}

#[test]
fn axes_params_and_scalars_beyond_f32_are_refused() {
    let axis = |lo: f64, hi: f64| {
        move |b: &mut AlignedBytes| {
            put_f64(b, AXES, lo);
            put_f64(b, AXES + 8, hi);
        }
    };
    let f32_err = |lo, hi| match verdict(axis(lo, hi)) {
        FormatError::AxisF32 { axis: 0, what } => what,
        other => panic!("[{lo}, {hi}]: {other:?}"),
    };
    assert_eq!(f32_err(-1e300, 1e300), "a bound");
    assert_eq!(f32_err(-1.0, 1e39), "a bound");
    assert_eq!(f32_err(-3e38, 3e38), "the span hi - lo");
    assert_eq!(f32_err(0.0, 1e-46), "the span hi - lo");
    // Bounds 1 apart at 1e30 round to the same f32.
    assert_eq!(f32_err(1e30, 1e30 + 1e15), "the span hi - lo");
    // Two cells of 1e-39 (an f32 subnormal) on the 3-node axis.
    assert_eq!(f32_err(0.0, 2e-39), "the spacing");
    // The limits accepted: bounds of +-1e38, and cells of f32's smallest normal number (whose
    // inverse, 8.5e37, fits).
    let ok = |lo: f64, hi: f64| {
        let mut b = valid();
        axis(lo, hi)(&mut b);
        reseal(&mut b);
        Table::from_bytes(&b).map(|_| ()).map_err(|e| format!("[{lo}, {hi}]: {e}"))
    };
    ok(-1e38, 1e38).unwrap();
    ok(0.0, 2.0 * f32::MIN_POSITIVE as f64).unwrap();
    // Parameters and scalars: finite is not enough, they must fit f32.
    assert_eq!(verdict(|b| put_f64(b, PARAMS, 1e39)), FormatError::ParamNonFinite { index: 0 });
    assert_eq!(verdict(|b| put_f64(b, PARAMS + 8, -f64::MAX)), FormatError::ParamNonFinite { index: 1 });
    assert_eq!(verdict(|b| put_f64(b, SCALARS + 32 + 24, 1e39)), FormatError::ScalarNonFinite { index: 1 });
    let mut b = valid();
    put_f64(&mut b, PARAMS, f32::MAX as f64);
    put_f64(&mut b, SCALARS + 24, -(f32::MAX as f64));
    reseal(&mut b);
    Table::from_bytes(&b).expect("f32::MAX itself fits");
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
