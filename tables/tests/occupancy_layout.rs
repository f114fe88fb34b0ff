//! The reader's rules for occupancy tables (kind 5): one bounded time axis whose `K + 1` nodes
//! bound `K` intervals, the seven occupancy sections with their dtypes and shapes against `K`,
//! and finite values. Every table is built with `TableBuilder`, whose `build` runs the reader,
//! so each refusal is the reader's `FormatError`.

use reachtab_tables::*;

/// Intervals of the valid table.
const K: u64 = 4;
/// Its horizon (s).
const T: f64 = 0.4;

#[derive(Clone, Debug)]
enum Data {
    F32(Vec<f32>),
    F64(Vec<f64>),
    U32(Vec<u32>),
}

#[derive(Clone, Debug)]
struct Sec {
    kind: SectionKind,
    shape: Vec<u64>,
    data: Data,
}

fn sec(kind: SectionKind, shape: &[u64], data: Data) -> Sec {
    Sec { kind, shape: shape.to_vec(), data }
}

fn time_axis() -> Vec<Axis> {
    vec![Axis::bounded(0.0, T, K + 1)]
}

/// A valid occupancy table's sections: four triangles (12 vertices), three reference samples,
/// two generators (intervals 1 and 3 have none).
fn valid_sections() -> Vec<Sec> {
    let mut vertices = Vec::new();
    let mut bounds = Vec::new();
    for k in 0..K {
        let x = k as f32;
        vertices.extend_from_slice(&[x, 0.0, x + 1.0, 0.0, x, 1.0]);
        bounds.extend_from_slice(&[x, x + 1.0, 0.0, 1.0]);
    }
    let reference: Vec<f64> = (0..18).map(|i| f64::from(i) * 0.1).collect();
    let centers: Vec<f64> = (0..K * 6).map(|i| i as f64).collect();
    let generators: Vec<f64> = (0..12).map(|i| f64::from(i) * 0.01).collect();
    vec![
        sec(SectionKind::Reference, &[3, 6], Data::F64(reference)),
        sec(SectionKind::PolygonVertices, &[3 * K, 2], Data::F32(vertices)),
        sec(SectionKind::PolygonOffsets, &[K + 1], Data::U32(vec![0, 3, 6, 9, 12])),
        sec(SectionKind::PolygonBounds, &[K, 4], Data::F32(bounds)),
        sec(SectionKind::ZonotopeCenters, &[K, 6], Data::F64(centers)),
        sec(SectionKind::ZonotopeGenerators, &[2, 6], Data::F64(generators)),
        sec(SectionKind::ZonotopeOffsets, &[K + 1], Data::U32(vec![0, 1, 1, 2, 2])),
    ]
}

fn index_of(secs: &[Sec], kind: SectionKind) -> usize {
    secs.iter().position(|s| s.kind == kind).unwrap()
}

fn builder(kind: TableKind, axes: &[Axis], secs: &[Sec]) -> TableBuilder {
    let mut b = TableBuilder::new(kind, axes).model(0, &[1.0; 31]);
    for s in secs {
        b = match &s.data {
            Data::F32(v) => b.section_f32(s.kind, &s.shape, v),
            Data::F64(v) => b.section_f64(s.kind, &s.shape, v),
            Data::U32(v) => b.section_u32(s.kind, &s.shape, v),
        };
    }
    b
}

/// The reader's verdict on an occupancy table of these axes and sections.
fn read(axes: &[Axis], secs: &[Sec]) -> Result<(), FormatError> {
    read_kind(TableKind::Occupancy, axes, secs)
}

fn read_kind(kind: TableKind, axes: &[Axis], secs: &[Sec]) -> Result<(), FormatError> {
    match builder(kind, axes, secs).build() {
        Ok(bytes) => Table::from_bytes(&bytes).map(|_| ()),
        Err(WriteError::Invalid(e)) => Err(e),
        Err(e) => panic!("not a format error: {e}"),
    }
}

#[test]
fn a_valid_occupancy_table_reads() {
    let secs = valid_sections();
    let bytes = builder(TableKind::Occupancy, &time_axis(), &secs).build().expect("valid");
    let t = Table::from_bytes(&bytes).unwrap();
    assert_eq!(t.kind(), TableKind::Occupancy);
    assert_eq!(t.axes(), &time_axis()[..]);
    assert_eq!(t.version(), (1, 2));
    for (s, want) in t.sections().iter().zip(&secs) {
        assert_eq!(s.kind, want.kind);
        assert_eq!(s.shape(), &want.shape[..]);
    }
    let vertices = t.section(SectionKind::PolygonVertices).unwrap().as_f32().unwrap();
    assert_eq!(&vertices[..6], &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
    let offsets = t.section(SectionKind::ZonotopeOffsets).unwrap().as_u32().unwrap();
    assert_eq!(offsets, &[0, 1, 1, 2, 2]);
    let reference = t.section(SectionKind::Reference).unwrap().as_f64().unwrap();
    assert_eq!(reference.len(), 18);
    // Any order of the sections, and a single interval, also read.
    let mut reversed = secs.clone();
    reversed.reverse();
    assert_eq!(read(&time_axis(), &reversed), Ok(()));
    let one = vec![
        sec(SectionKind::Reference, &[1, 6], Data::F64(vec![0.0; 6])),
        sec(SectionKind::PolygonVertices, &[3, 2], Data::F32(vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0])),
        sec(SectionKind::PolygonOffsets, &[2], Data::U32(vec![0, 3])),
        sec(SectionKind::PolygonBounds, &[1, 4], Data::F32(vec![0.0, 1.0, 0.0, 1.0])),
        sec(SectionKind::ZonotopeCenters, &[1, 6], Data::F64(vec![0.0; 6])),
        sec(SectionKind::ZonotopeGenerators, &[1, 6], Data::F64(vec![0.0; 6])),
        sec(SectionKind::ZonotopeOffsets, &[2], Data::U32(vec![0, 1])),
    ];
    assert_eq!(read(&[Axis::bounded(0.0, 1.0, 2)], &one), Ok(()));
}

#[test]
fn each_missing_section_is_named() {
    // The format's list (docs/FORMAT.md), not the crate's: a kind dropped from the crate's
    // list is still required here.
    let required = [
        SectionKind::Reference,
        SectionKind::PolygonVertices,
        SectionKind::PolygonOffsets,
        SectionKind::PolygonBounds,
        SectionKind::ZonotopeCenters,
        SectionKind::ZonotopeGenerators,
        SectionKind::ZonotopeOffsets,
    ];
    assert_eq!(OCCUPANCY_SECTIONS, required);
    for kind in required {
        let secs: Vec<Sec> = valid_sections().into_iter().filter(|s| s.kind != kind).collect();
        assert_eq!(read(&time_axis(), &secs), Err(FormatError::MissingSection { kind: kind.name() }), "{kind:?}");
    }
    // No section at all: the first of the list.
    assert_eq!(read(&time_axis(), &[]), Err(FormatError::MissingSection { kind: "reference" }));
}

#[test]
fn the_axes_must_be_one_bounded_time_axis() {
    let kind_axes =
        Err(FormatError::KindAxes { kind: "occupancy", expected: "one bounded time axis of at least 2 nodes" });
    // Sections whose shapes do not depend on the interval count, so that the axes decide.
    let free: Vec<Sec> = valid_sections()
        .into_iter()
        .filter(|s| {
            matches!(s.kind, SectionKind::Reference | SectionKind::PolygonVertices | SectionKind::ZonotopeGenerators)
        })
        .collect();
    let two = [Axis::bounded(0.0, T, K + 1), Axis::bounded(0.0, 1.0, 2)];
    let periodic = [Axis::periodic(0.0, T, K + 1)];
    for axes in [&two[..], &periodic[..]] {
        assert_eq!(read(axes, &free), kind_axes, "{axes:?}");
        assert_eq!(read(axes, &[]), kind_axes, "{axes:?}");
    }
    // With every section too: the axes are judged before any section's shape.
    let secs = valid_sections();
    for axes in [&two[..], &periodic[..]] {
        assert_eq!(read(axes, &secs), kind_axes, "{axes:?}");
    }
    // One node (no interval) is refused by the axis rule of every table.
    let one_node = [Axis::bounded(0.0, T, 1)];
    assert_eq!(read(&one_node, &secs), Err(FormatError::AxisTooFewNodes { axis: 0, n: 1 }));
    // A periodic axis of the right node count is still refused (its nodes do not bound K
    // intervals).
    assert!(read(&[Axis::periodic(0.0, T, K)], &secs).is_err());
}

#[test]
fn occupancy_sections_in_another_kind_of_table_are_refused() {
    // Outside an occupancy table there is no interval count to shape them against.
    let secs = valid_sections();
    let mut with_value = secs.clone();
    with_value.push(sec(SectionKind::Value, &[K + 1], Data::F32(vec![0.0; K as usize + 1])));
    let e = read_kind(TableKind::ValueFunction, &time_axis(), &with_value);
    assert_eq!(e, Err(FormatError::SectionShape { section: index_of(&secs, SectionKind::PolygonOffsets) }));
}

/// `secs` with the section of `kind` replaced.
fn with(kind: SectionKind, shape: &[u64], data: Data) -> Vec<Sec> {
    valid_sections().into_iter().map(|s| if s.kind == kind { sec(kind, shape, data.clone()) } else { s }).collect()
}

#[test]
fn wrong_shapes_and_dtypes_are_refused() {
    use SectionKind::*;
    let k = K as usize;
    let cases: Vec<(&str, SectionKind, Vec<u64>, Data)> = vec![
        ("polygon offsets of K entries", PolygonOffsets, vec![K], Data::U32(vec![0, 3, 6, 12])),
        ("polygon offsets of K + 2 entries", PolygonOffsets, vec![K + 2], Data::U32(vec![0, 3, 6, 9, 12, 12])),
        ("polygon offsets of rank 2", PolygonOffsets, vec![K + 1, 1], Data::U32(vec![0, 3, 6, 9, 12])),
        ("polygon offsets as f32", PolygonOffsets, vec![K + 1], Data::F32(vec![0.0, 3.0, 6.0, 9.0, 12.0])),
        ("zonotope offsets of K entries", ZonotopeOffsets, vec![K], Data::U32(vec![0, 1, 1, 2])),
        ("zonotope offsets of K + 2 entries", ZonotopeOffsets, vec![K + 2], Data::U32(vec![0, 1, 1, 2, 2, 2])),
        ("zonotope offsets as f64", ZonotopeOffsets, vec![K + 1], Data::F64(vec![0.0, 1.0, 1.0, 2.0, 2.0])),
        ("bounds of K - 1 rows", PolygonBounds, vec![K - 1, 4], Data::F32(vec![0.0; (k - 1) * 4])),
        ("bounds of K + 1 rows", PolygonBounds, vec![K + 1, 4], Data::F32(vec![0.0; (k + 1) * 4])),
        ("bounds of 3 columns", PolygonBounds, vec![K, 3], Data::F32(vec![0.0; k * 3])),
        ("bounds of rank 1", PolygonBounds, vec![K * 4], Data::F32(vec![0.0; k * 4])),
        ("bounds as f64", PolygonBounds, vec![K, 4], Data::F64(vec![0.0; k * 4])),
        ("vertices of 3 columns", PolygonVertices, vec![8, 3], Data::F32(vec![0.0; 24])),
        ("vertices of 1 column", PolygonVertices, vec![24, 1], Data::F32(vec![0.0; 24])),
        ("vertices of rank 1", PolygonVertices, vec![24], Data::F32(vec![0.0; 24])),
        ("vertices as f64", PolygonVertices, vec![12, 2], Data::F64(vec![0.0; 24])),
        ("centers of K + 1 rows", ZonotopeCenters, vec![K + 1, 6], Data::F64(vec![0.0; (k + 1) * 6])),
        ("centers of 5 columns", ZonotopeCenters, vec![K, 5], Data::F64(vec![0.0; k * 5])),
        ("centers as f32", ZonotopeCenters, vec![K, 6], Data::F32(vec![0.0; k * 6])),
        ("generators of 7 columns", ZonotopeGenerators, vec![2, 7], Data::F64(vec![0.0; 14])),
        ("generators as f32", ZonotopeGenerators, vec![2, 6], Data::F32(vec![0.0; 12])),
        ("reference of 5 columns", Reference, vec![3, 5], Data::F64(vec![0.0; 15])),
        ("reference of rank 3", Reference, vec![3, 6, 1], Data::F64(vec![0.0; 18])),
        ("reference as f32", Reference, vec![3, 6], Data::F32(vec![0.0; 18])),
    ];
    for (name, kind, shape, data) in cases {
        let secs = with(kind, &shape, data);
        let section = index_of(&secs, kind);
        assert_eq!(read(&time_axis(), &secs), Err(FormatError::SectionShape { section }), "{name}");
    }
}

#[test]
fn non_finite_values_are_refused_by_section_and_element() {
    use SectionKind::*;
    for (kind, element, bad) in [
        (PolygonVertices, 5, f64::NAN),
        (PolygonVertices, 0, f64::INFINITY),
        (PolygonBounds, 7, f64::NEG_INFINITY),
        (Reference, 13, f64::NAN),
        (ZonotopeCenters, 23, f64::INFINITY),
        (ZonotopeGenerators, 6, f64::NAN),
    ] {
        let mut secs = valid_sections();
        let section = index_of(&secs, kind);
        match &mut secs[section].data {
            Data::F32(v) => v[element] = bad as f32,
            Data::F64(v) => v[element] = bad,
            Data::U32(_) => unreachable!(),
        }
        let want = FormatError::NonFiniteValue { section, kind: kind.name(), index: element as u64 };
        assert_eq!(read(&time_axis(), &secs), Err(want), "{kind:?}[{element}] = {bad}");
    }
    // Offsets are indices, not values: any u32 passes the reader (the runtime checks them).
    let secs = with(SectionKind::PolygonOffsets, &[K + 1], Data::U32(vec![u32::MAX, 0, 7, 1, 3]));
    assert_eq!(read(&time_axis(), &secs), Ok(()));
}
