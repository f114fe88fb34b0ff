#!/usr/bin/env bash
# Seeds the fuzz corpus with small valid tables solved by the project itself (so mutations
# start deep inside the format), then fuzzes both targets.
#
#   tables/fuzz/seed.sh [FROM_BYTES_SECONDS] [BUILT_TABLES_SECONDS]    (defaults 300 and 100)
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`) and a nightly toolchain (`rustup toolchain
# install nightly`; without one, RUSTC_BOOTSTRAP=1 on stable). Extra libFuzzer flags go in
# FUZZ_ARGS, e.g. FUZZ_ARGS="-jobs=1 -workers=1". Every seed is solved from tables/fuzz/seeds/
# (a second or less each), saved as is and with 64 probe bytes (states) appended, and must be
# shorter than MAXLEN, so libFuzzer never sees one truncated.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
secs=${1:-300}
built_secs=${2:-100}
maxlen=${MAXLEN:-131072}
corpus="$here/corpus/from_bytes"

fail() {
  echo "seed.sh: $*" >&2
  exit 1
}

if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  fuzz=(cargo +nightly fuzz)
else
  echo "seed.sh: no nightly toolchain; using RUSTC_BOOTSTRAP=1 on the default one" >&2
  export RUSTC_BOOTSTRAP=1
  fuzz=(cargo fuzz)
fi
"${fuzz[@]}" --version >/dev/null 2>&1 || fail "cargo-fuzz is missing: cargo install cargo-fuzz"

cd "$root"
cargo build --release -q --bin reachtab || fail "cannot build the reachtab CLI"
mkdir -p "$corpus"
# f32 little-endian: 0.5 -0.3 NaN inf 1e38 0.25 0.05 0 -1 2 f32::MAX 1e-45 0.75 0.1 -0.5 3
probe='\x00\x00\x00\x3f\x9a\x99\x99\xbe\x00\x00\xc0\x7f\x00\x00\x80\x7f\x99\x76\x96\x7e\x00\x00\x80\x3e\xcd\xcc\x4c\x3d\x00\x00\x00\x00\x00\x00\x80\xbf\x00\x00\x00\x40\xff\xff\x7f\x7f\x01\x00\x00\x00\x00\x00\x40\x3f\xcd\xcc\xcc\x3d\x00\x00\x00\xbf\x00\x00\x40\x40'
count=0
for spec in "$here"/seeds/*.toml; do
  name=$(basename "$spec" .toml)
  out="$corpus/seed_$name.rtab"
  ./target/release/reachtab solve "$spec" -q -o "$out" || fail "seed spec $spec does not solve"
  printf '%b' "$probe" | cat "$out" - >"$corpus/seed_${name}_probe.rtab" || fail "cannot append the probe to $out"
  for f in "$out" "$corpus/seed_${name}_probe.rtab"; do
    len=$(wc -c <"$f")
    ((len < maxlen)) || fail "seed $f is $len bytes, not under -max_len=$maxlen: shrink its grid in $spec"
  done
  count=$((count + 1))
done
((count > 0)) || fail "no seed specs in $here/seeds"
echo "seed.sh: $count seed tables (and their probe variants) in $corpus" >&2

cd "$here"
read -r -a extra <<<"${FUZZ_ARGS:-}"
# Debug assertions and overflow checks on; no sanitizer (the crates are safe Rust: the
# assertions are the oracle, and the run is about twice as fast without ASan).
"${fuzz[@]}" run -a -s none from_bytes "$corpus" -- \
  -max_total_time="$secs" -max_len="$maxlen" -timeout=10 -rss_limit_mb=4096 "${extra[@]}" ||
  fail "from_bytes found a crash (see tables/fuzz/artifacts/from_bytes)"
if ((built_secs > 0)); then
  mkdir -p "$here/corpus/built_tables"
  "${fuzz[@]}" run -a -s none built_tables "$here/corpus/built_tables" -- \
    -max_total_time="$built_secs" -max_len=16384 -timeout=10 -rss_limit_mb=4096 "${extra[@]}" ||
    fail "built_tables found a crash (see tables/fuzz/artifacts/built_tables)"
fi
