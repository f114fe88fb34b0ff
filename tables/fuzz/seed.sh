#!/usr/bin/env bash
# Seeds the fuzz corpus with valid tables written by the project itself (so mutations start
# deep inside the format), then runs the raw-bytes target.
#   tables/fuzz/seed.sh [SECONDS]      (default 300; needs cargo-fuzz; uses RUSTC_BOOTSTRAP)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
secs=${1:-300}
corpus="$here/corpus/from_bytes"
mkdir -p "$corpus"
cd "$root"
cargo build --release -q --bin reachtab
for spec in specs/*.toml; do
  name=$(basename "$spec" .toml)
  ./target/release/reachtab solve "$spec" -q -o "$corpus/seed_$name.rtab" || true
done
cd "$here"
RUSTC_BOOTSTRAP=1 cargo fuzz run from_bytes "$corpus" -- -max_total_time="$secs" -max_len=600000 -rss_limit_mb=4096
