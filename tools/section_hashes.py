"""SHA-256 of the numbers in .rtab tables: the header's axes, parameters and scalars (bytes
128 to 1664), and every section except the metadata (which records times).

    python3 tools/section_hashes.py out/*.rtab

One line per table for the header, then one per section: file, what, dtype, shape, hash. Two solves of the same
spec that agree bit for bit print the same lines; used to check that a change to the code
leaves every shipped table's numbers as they were. Reads the section directory at byte 1664,
104-byte records (docs/FORMAT.md); standard library only.
"""
import hashlib
import struct
import sys

KINDS = {1: "metadata", 2: "value", 3: "times", 4: "value_slices", 5: "time_to_reach", 6: "window_start"}
DTYPES = {1: "u8", 2: "f32", 3: "f64", 4: "u32"}

for path in sys.argv[1:]:
    raw = open(path, "rb").read()
    nsections = struct.unpack_from("<I", raw, 36)[0]
    print(path, "header", "-", "-", hashlib.sha256(raw[128:1664]).hexdigest())
    for i in range(nsections):
        rec = 1664 + 104 * i
        kind, dtype, offset, length, rank = struct.unpack_from("<IIQQI", raw, rec)
        if kind == 1:
            continue
        shape = struct.unpack_from("<%dQ" % rank, raw, rec + 32)
        digest = hashlib.sha256(raw[offset : offset + length]).hexdigest()
        print(path, KINDS.get(kind, kind), DTYPES.get(dtype, dtype), "x".join(map(str, shape)), digest)
