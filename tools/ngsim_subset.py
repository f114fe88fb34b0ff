#!/usr/bin/env python3
"""Cut the shipped NGSIM US-101 lead-vehicle subset from the two full subset files.

Usage: python3 tools/ngsim_subset.py DIR_WITH_THE_TWO_CSV_FILES OUT.csv

From each file, the 10 vehicles (by Vehicle_ID, not already taken) with at least 400 frames
whose recorded speed v_Vel spans the widest range (most braking and accelerating); a vehicle in
both files is taken from the file where it has more rows. Columns Vehicle_ID, Frame_ID,
Local_Y, v_Vel, v_Acc are copied as text, unchanged (NGSIM units: feet, ft/s, ft/s^2).
Standard library only; deterministic.
"""
import csv
import sys
from pathlib import Path

FILES = [
    "us101_0750am-0805am_first65535rows.csv",
    "us101_0750am-0805am_lead_trajectories_290veh.csv",
]
KEEP = ["Vehicle_ID", "Frame_ID", "Local_Y", "v_Vel", "v_Acc"]
PER_FILE = 10
MIN_FRAMES = 400


def vehicles(path):
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out.setdefault(int(row["Vehicle_ID"]), []).append([row[k] for k in KEEP])
    return out


def main():
    src, dst = Path(sys.argv[1]), Path(sys.argv[2])
    tables = [vehicles(src / name) for name in FILES]
    taken = {}
    for i, t in enumerate(tables):
        other = tables[1 - i]
        ranked = []
        for vid, rows in t.items():
            if len(rows) < MIN_FRAMES or len(other.get(vid, [])) > len(rows):
                continue
            speeds = [float(r[3]) for r in rows]
            ranked.append((-(max(speeds) - min(speeds)), vid))
        ranked.sort()
        n = 0
        for _, vid in ranked:
            if vid in taken:
                continue
            taken[vid] = t[vid]
            n += 1
            if n == PER_FILE:
                break
    with open(dst, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(KEEP)
        for vid in sorted(taken):
            w.writerows(taken[vid])
    print(f"{len(taken)} vehicles, {sum(len(r) for r in taken.values())} rows -> {dst}")


if __name__ == "__main__":
    main()
