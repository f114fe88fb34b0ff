//! Raw bytes -> `Table::from_bytes_with` (both checksum settings) -> every accessor, the
//! metadata decoder and every runtime entry point for the table's kind and dimension, with the
//! runtime's contract asserted (see `src/lib.rs`). Bytes past the table's declared length are
//! the probe: states, gradients, levels and thresholds, NaN and infinities among them.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    reachtab_tables_fuzz::check_input(data);
});
