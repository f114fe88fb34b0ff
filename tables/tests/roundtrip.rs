//! Writer -> reader round trips (proptest) and the atomic-write guarantees.

use proptest::prelude::*;
use reachtab_tables::*;

fn axis() -> impl Strategy<Value = Axis> {
    (-100.0f64..100.0, 0.001f64..50.0, 2u64..7, any::<bool>()).prop_map(|(lo, width, n, periodic)| Axis {
        lo,
        hi: lo + width,
        n,
        periodic,
    })
}

fn meta(text: String, steps: u64) -> Metadata {
    Metadata {
        version: METADATA_VERSION,
        solver: "reachtab-tables test".into(),
        created_unix_s: 1_700_000_000,
        spec_name: "prop".into(),
        spec_path: Some("specs/prop.toml".into()),
        spec_toml: text,
        settings: vec![("scheme".into(), "weno5".into())],
        status: SolveStatus::HorizonReached,
        steps,
        wall_time_s: 0.5,
        threads: 2,
        notes: vec!["note".into()],
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn write_then_read_gives_back_everything(
        axes in prop::collection::vec(axis(), 1..=4),
        params in prop::collection::vec(-1e6f64..1e6, 0..8),
        scalar_values in prop::collection::vec(-1e3f64..1e3, 0..6),
        seed in any::<u32>(),
        times in 1usize..4,
        text in ".{0,200}",
        steps in any::<u64>(),
    ) {
        let nodes: usize = axes.iter().map(|a| a.n as usize).product();
        let shape: Vec<u64> = axes.iter().map(|a| a.n).collect();
        let values: Vec<f32> = (0..nodes).map(|i| ((i as u32).wrapping_mul(2654435761) ^ seed) as f32 * 1e-6).collect();
        let stamps: Vec<f64> = (0..times).map(|k| -(k as f64) * 0.1).collect();
        let mut slice_shape = vec![times as u64];
        slice_shape.extend(&shape);
        let slices: Vec<f64> = (0..nodes * times).map(|i| i as f64 * 0.5 - 3.0).collect();
        let names: Vec<String> = (0..scalar_values.len()).map(|i| format!("s{i}.v")).collect();

        let mut b = TableBuilder::new(TableKind::ValueFunction, &axes)
            .model(2, &params)
            .roles(Role::Maximize, Role::Minimize)
            .section_f32(SectionKind::Value, &shape, &values)
            .section_f64(SectionKind::Times, &[times as u64], &stamps)
            .section_f64(SectionKind::ValueSlices, &slice_shape, &slices)
            .metadata(&meta(text.clone(), steps)).unwrap();
        for (n, v) in names.iter().zip(&scalar_values) {
            b = b.scalar(n, *v);
        }
        let bytes = b.build().unwrap();
        let t = Table::from_bytes(&bytes).unwrap();

        prop_assert_eq!(t.kind(), TableKind::ValueFunction);
        prop_assert_eq!(t.axes(), &axes[..]);
        prop_assert_eq!(t.nodes(), nodes as u64);
        prop_assert_eq!(t.params(), &params[..]);
        prop_assert_eq!(t.model_id(), 2);
        prop_assert_eq!(t.control_role(), Role::Maximize);
        prop_assert_eq!(t.disturbance_role(), Role::Minimize);
        for (n, v) in names.iter().zip(&scalar_values) {
            prop_assert_eq!(t.scalar(n), Some(*v));
        }
        let value = t.section(SectionKind::Value).unwrap();
        prop_assert_eq!(value.info.shape(), &shape[..]);
        prop_assert_eq!(value.info.elements(), nodes as u64);
        prop_assert_eq!(t.section(SectionKind::ValueSlices).unwrap().info.elements(), (nodes * times) as u64);
        prop_assert_eq!(value.as_f32().unwrap(), &values[..]);
        prop_assert!(value.as_f64().is_none());
        prop_assert_eq!(t.section(SectionKind::Times).unwrap().as_f64().unwrap(), &stamps[..]);
        prop_assert_eq!(t.section(SectionKind::ValueSlices).unwrap().as_f64().unwrap(), &slices[..]);
        // Alignment: every section starts at a multiple of 64 in the file and in memory.
        for s in t.sections() {
            prop_assert_eq!(s.offset % SECTION_ALIGN as u64, 0);
        }
        for kind in [SectionKind::Value, SectionKind::Times, SectionKind::ValueSlices, SectionKind::Metadata] {
            let sec = t.section(kind).unwrap();
            prop_assert_eq!(sec.bytes.as_ptr() as usize % SECTION_ALIGN, 0);
        }
        let m = Metadata::decode(t.metadata_bytes().unwrap()).unwrap();
        prop_assert_eq!(m, meta(text, steps));
        prop_assert!(t.checksum_ok());
        prop_assert_eq!(t.checksum(), checksum(&bytes));
        // A header read once rebuilds the table over the same bytes, and only over as many.
        let again = Table::from_validated(&bytes, *t.header()).unwrap();
        prop_assert_eq!(again.sections(), t.sections());
        prop_assert!(Table::from_validated(&bytes[..bytes.len() - 1], *t.header()).is_none());
    }

    #[test]
    fn any_single_flipped_byte_is_caught(pos in 0usize..100_000, bit in 0u8..8) {
        let bytes = TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 9), Axis::periodic(0.0, 1.0, 7)])
            .section_f32(SectionKind::Value, &[9, 7], &[1.5; 63])
            .build().unwrap();
        let mut b = bytes.clone();
        let p = pos % b.len();
        b[p] ^= 1 << bit;
        prop_assert!(Table::from_bytes(&b).is_err(), "flip at {} undetected", p);
    }
}

#[test]
fn metadata_decoder_refuses_garbage_and_newer_versions() {
    assert!(Metadata::decode(&[0xff; 7]).is_err());
    let mut m = meta(String::new(), 0);
    m.version = 9;
    let bytes = m.encode().unwrap();
    assert!(matches!(Metadata::decode(&bytes), Err(MetadataError::UnknownVersion(9))));
}

#[test]
fn solve_statuses_keep_their_names_and_exit_meaning() {
    // The names are the CLI's JSON; the success split decides `solve`'s exit code.
    let all = [
        (SolveStatus::Initial, "initial", true),
        (SolveStatus::HorizonReached, "horizon_reached", true),
        (SolveStatus::Converged, "converged", true),
        (SolveStatus::NotConverged, "not_converged", false),
        (SolveStatus::Interrupted, "interrupted", false),
        (SolveStatus::Diverged, "diverged", false),
    ];
    for (status, name, success) in all {
        assert_eq!(status.name(), name);
        assert_eq!(status.is_success(), success, "{name}");
    }
}

#[test]
fn metadata_errors_say_what_is_wrong() {
    let mut m = meta(String::new(), 0);
    m.version = 9;
    let newer = Metadata::decode(&m.encode().unwrap()).unwrap_err().to_string();
    assert_eq!(newer, format!("metadata version 9 is newer than this reader's {METADATA_VERSION}"));
    let long = Metadata::decode(&vec![0; MAX_METADATA_LEN + 1]).unwrap_err().to_string();
    assert_eq!(long, format!("metadata section of {} bytes exceeds {MAX_METADATA_LEN}", MAX_METADATA_LEN + 1));
    let mut bytes = meta(String::new(), 0).encode().unwrap();
    bytes.push(0);
    let trailing = Metadata::decode(&bytes).unwrap_err().to_string();
    assert!(trailing.starts_with("cannot decode metadata: ") && trailing.contains("1 trailing bytes"), "{trailing}");
}

#[test]
fn atomic_write_replaces_the_file_and_leaves_an_open_map_intact() {
    let dir = std::env::temp_dir().join(format!("reachtab-atomic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.rtab");
    let make = |v: f32| {
        TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 4)]).section_f32(
            SectionKind::Value,
            &[4],
            &[v; 4],
        )
    };
    make(1.0).write(&path).unwrap();
    let old = TableFile::open(&path).unwrap();
    make(2.0).write(&path).unwrap();
    // The old map still sees the complete old table, the new open sees the new one.
    let old_values = old.table().section(SectionKind::Value).unwrap().as_f32().unwrap().to_vec();
    assert_eq!(old_values, vec![1.0; 4]);
    assert!(Table::from_bytes(old.bytes()).is_ok());
    let new = TableFile::open(&path).unwrap();
    assert_eq!(new.table().section(SectionKind::Value).unwrap().as_f32().unwrap(), &[2.0; 4]);
    // No temporary file is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");
    // The owned reader agrees with the map.
    assert_eq!(TableFile::read(&path).unwrap().bytes(), new.bytes());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writers_of_one_path_never_share_a_temporary_and_dead_writers_leftovers_are_removed() {
    let dir = std::env::temp_dir().join(format!("reachtab-writers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.rtab");
    // What a killed writer leaves: a temporary of a process that does not exist (pids are
    // below 2^22 on Linux), and one of this live process, which must stay.
    let dead = dir.join(".t.rtab.tmp-4294967295-0");
    let alive = dir.join(format!(".t.rtab.tmp-{}-999999", std::process::id()));
    let other = dir.join(".u.rtab.tmp-4294967295-0");
    for f in [&dead, &alive, &other] {
        std::fs::write(f, b"partial").unwrap();
    }
    assert_eq!(stale_temporaries(&path), vec![dead.clone()]);
    // Eight threads write the same path 20 times each, each its own table.
    std::thread::scope(|s| {
        for k in 0..8u8 {
            let path = &path;
            s.spawn(move || {
                for i in 0..20u8 {
                    let v = f32::from(k * 20 + i);
                    TableBuilder::new(TableKind::ValueFunction, &[Axis::bounded(0.0, 1.0, 4)])
                        .section_f32(SectionKind::Value, &[4], &[v; 4])
                        .write(path)
                        .unwrap();
                }
            });
        }
    });
    // The file is one complete table of one writer.
    let t = TableFile::open(&path).unwrap();
    let v = t.table().section(SectionKind::Value).unwrap().as_f32().unwrap().to_vec();
    assert!(v.iter().all(|x| *x == v[0]) && v[0] < 160.0, "{v:?}");
    assert!(!dead.exists(), "the dead writer's temporary is removed");
    assert!(alive.exists() && other.exists(), "a live writer's and another file's temporaries stay");
    let mut left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    left.sort();
    assert_eq!(left.len(), 3, "no temporary of the 160 writes is left: {left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn opening_errors_name_the_file() {
    let missing = std::env::temp_dir().join("reachtab-definitely-missing.rtab");
    let e = TableFile::open(&missing).err().unwrap();
    assert!(matches!(e, OpenError::Io { .. }));
    assert!(e.to_string().contains("reachtab-definitely-missing.rtab"));
    let empty = std::env::temp_dir().join(format!("reachtab-empty-{}.rtab", std::process::id()));
    std::fs::write(&empty, b"").unwrap();
    let e = TableFile::open(&empty).err().unwrap();
    assert_eq!(e.format_error(), Some(FormatError::TooShort { len: 0 }));
    std::fs::remove_file(&empty).unwrap();
}

#[test]
fn aligned_buffers_know_their_length() {
    let mut b = AlignedBytes::zeroed(13);
    assert_eq!((b.len(), b.is_empty(), b.as_slice().len()), (13, false, 13));
    assert_eq!(b.as_ptr() as usize % BUFFER_ALIGN, 0);
    b.truncate(0);
    assert!(b.is_empty() && b.as_slice().is_empty());
    assert!(AlignedBytes::zeroed(0).is_empty());
}
