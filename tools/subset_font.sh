#!/bin/sh
# Makes assets/fonts/DejaVuSans-subset.ttf, the one font the CLI draws text with (embedded in
# the binary, so no system font library is needed), from Debian's fonts-dejavu-core 2.37:
# printable ASCII, Latin-1, Greek and the few mathematical signs the figures write.
#
#   python3 -m venv /tmp/fontvenv && /tmp/fontvenv/bin/pip install fonttools
#   PYFTSUBSET=/tmp/fontvenv/bin/pyftsubset sh tools/subset_font.sh
set -eu
src=${DEJAVU:-/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf}
"${PYFTSUBSET:-pyftsubset}" "$src" \
  --unicodes="U+0020-007E,U+00A0-00FF,U+0391-03C9,U+2010-2027,U+2032-2033,U+2070-209C,U+2190-2193,U+2202,U+2206,U+2207,U+2208,U+2212,U+221A,U+221E,U+2227-222A,U+2248,U+2260,U+2264,U+2265,U+22C5" \
  --layout-features='kern' --no-hinting --desubroutinize \
  --output-file=assets/fonts/DejaVuSans-subset.ttf
