//! Raw bytes -> `Table::from_bytes` must never panic, and a table it accepts must be usable:
//! every accessor, the metadata decoder and a runtime view work without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachtab_runtime::{DomainPolicy, ValueTable};
use reachtab_tables::{AlignedBytes, Metadata, ReadOptions, SectionKind, Table};

fuzz_target!(|data: &[u8]| {
    // Aligned copy, so alignment is not the only thing ever rejected.
    let bytes = AlignedBytes::copy_from(data);
    for verify_checksum in [true, false] {
        let Ok(t) = Table::from_bytes_with(&bytes, ReadOptions { verify_checksum }) else { continue };
        let _ = (t.kind(), t.version(), t.axes(), t.params(), t.nodes(), t.checksum_ok());
        for s in t.scalars() {
            let _ = (s.name(), t.scalar(s.name()));
        }
        for kind in [SectionKind::Metadata, SectionKind::Value, SectionKind::Times, SectionKind::ValueSlices] {
            if let Some(s) = t.section(kind) {
                let _ = (s.as_f32(), s.as_f64(), s.as_u32(), s.info.shape());
            }
        }
        if let Some(m) = t.metadata_bytes() {
            let _ = Metadata::decode(m);
        }
        match t.axes().len() {
            3 => {
                if let Ok(v) = ValueTable::<3>::new(&t) {
                    let v = v.with_policy(DomainPolicy::Conservative);
                    let _ = v.value_and_gradient(&[0.0, 0.0, 0.0]);
                    let _ = v.optimal_control(&[1e30, -1e30, 3.0]);
                }
            }
            2 => {
                if let Ok(v) = ValueTable::<2>::new(&t) {
                    let _ = v.value_and_gradient(&[0.5, -0.5]);
                }
            }
            _ => {}
        }
    }
});
