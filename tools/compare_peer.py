"""Compares a reachtab value table with hj_reachability's values on the same grid.

    .peer-venv/bin/python ../shared/peers/hj_reachability_air3d.py 51 40 50 very_high /tmp/peer.npy
    cargo run --release -- solve specs/air3d.toml -o /tmp/air3d.rtab
    .peer-venv/bin/python tools/compare_peer.py /tmp/air3d.rtab /tmp/peer.npy

Prints sign disagreements of V and how many lie farther than one cell from the other zero
level (theta periodic). Reads the value section at the offset of directory record 0
(docs/FORMAT.md), so it needs nothing but numpy.
"""
import sys, json, numpy as np
ours_path, peer_path = sys.argv[1], sys.argv[2]
peer = np.load(peer_path)
shape = peer.shape
raw = open(ours_path, 'rb').read()
import struct
# Section 0 is the value section; its offset is at byte 1664 + 8 (docs/FORMAT.md).
off = struct.unpack_from('<Q', raw, 1664 + 8)[0]
n = int(np.prod(shape))
ours = np.frombuffer(raw, dtype='<f4', count=n, offset=off).reshape(shape)
a, b = ours <= 0, peer <= 0
dis = a != b
# A disagreeing node is "within one cell" if some node within one cell (3x3x3, theta periodic)
# has the same sign in the other solution as in ours, i.e. the other zero level passes within a cell.
ok = np.zeros_like(dis)
for di in (-1,0,1):
  for dj in (-1,0,1):
    for dk in (-1,0,1):
      sh = np.roll(b, dk, axis=2)
      sh = np.roll(np.roll(sh, di, axis=0), dj, axis=1)
      ok |= (sh == a)
far = dis & ~ok
print(json.dumps({"nodes": n, "inside_ours": float(a.mean()), "inside_peer": float(b.mean()),
  "sign_disagreements": int(dis.sum()), "beyond_one_cell": int(far.sum()),
  "max_abs_diff": float(np.abs(ours - peer).max()),
  "max_abs_diff_near_zero": float(np.abs(ours - peer)[np.abs(peer) < 1].max())}))
