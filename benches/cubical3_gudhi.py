#!/usr/bin/env python3
"""Betti numbers of the bitmaps written by `cargo bench --bench cubical3`,
computed by GUDHI's cubical complex, timed, and checked against topocert's.

usage: benches/.venv-gudhi/bin/python benches/cubical3_gudhi.py OUTDIR SIZE [REPS] [--topocert JSONL] [--maps NAME...]
(create the venv: python3 -m venv benches/.venv-gudhi && benches/.venv-gudhi/bin/pip install gudhi numpy)

GUDHI's CubicalComplex takes the bitmap as top-dimensional cells with
filtration value 0 (in the set) or 1; a lower cell gets the least value of
the cubes around it, so the sublevel set at 0 is the union of the closed
voxels, topocert's convention. The timed part builds the complex, computes
persistence and reads the Betti numbers at level 0; loading the file is
not timed. With --topocert (the bench's JSON lines) it compares b0, b1, b2
and prints the speed ratio per bitmap.
"""

import argparse
import json
import time
from pathlib import Path

import gudhi
import numpy as np


def betti_gudhi(bits):
    cc = gudhi.CubicalComplex(top_dimensional_cells=np.where(bits, 0.0, 1.0))
    cc.compute_persistence(homology_coeff_field=2, min_persistence=-1)
    b = cc.persistent_betti_numbers(0.0, 0.0)
    return (list(b) + [0, 0, 0])[:3]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("outdir", type=Path)
    ap.add_argument("size", type=int)
    ap.add_argument("reps", type=int, nargs="?", default=3)
    ap.add_argument("--topocert", type=Path, help="the JSON lines of cargo bench --bench cubical3")
    ap.add_argument("--maps", nargs="+", default=["rooms", "foam", "noise"], help="which bitmaps")
    a = ap.parse_args()
    ours = {}
    if a.topocert:
        for line in a.topocert.read_text().splitlines():
            if line.startswith("{"):
                d = json.loads(line)
                ours[d["map"]] = d
    n = a.size
    for name in a.maps:
        raw = np.fromfile(a.outdir / f"{name}_{n}.u8", dtype=np.uint8)
        # x fastest in the file: numpy's C order puts the last index fastest
        bits = raw.reshape(n, n, n).astype(bool)
        times, b = [], None
        for _ in range(a.reps):
            t = time.perf_counter()
            b = betti_gudhi(bits)
            times.append(time.perf_counter() - t)
        times.sort()
        row = {"tool": "gudhi", "version": gudhi.__version__, "map": name, "voxels": n ** 3,
               "min_s": round(times[0], 6), "median_s": round(times[len(times) // 2], 6),
               "b0": int(b[0]), "b1": int(b[1]), "b2": int(b[2])}
        if name in ours:
            o = ours[name]
            row["same_betti"] = [o["b0"], o["b1"], o["b2"]] == [row["b0"], row["b1"], row["b2"]]
            row["gudhi_over_topocert"] = round(row["median_s"] / o["median_s"], 1)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
