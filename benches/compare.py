#!/usr/bin/env python3
"""Rasterize + topology: topocert against scipy.ndimage.label and GUDHI's cubical
complex on the same deterministic occupancy maps, side by side in one run.

usage: python3 benches/compare.py [SIZE ...] [--gudhi-max N] [--reps R]
  (default sizes 1024 2048 4096; add 8192 explicitly; GUDHI runs up to --gudhi-max, default 4096)

Creates benches/.venv (numpy, scipy, gudhi) on first use, writes the maps with
../shared/bench/make_maps.py into target/bench-maps, builds the bench binary, and
prints one table: median seconds, peak resident memory, b0/b1 and the ratios.
Each measurement runs in its own process so that peak memory is its own.
"""
import json
import os
import subprocess
import sys
import venv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, "benches", ".venv")
SHARED = os.path.join(os.path.dirname(ROOT), "shared", "bench")
MAPS = os.path.join(ROOT, "target", "bench-maps")
PY = os.path.join(VENV, "bin", "python")

WRAP = """
import resource, runpy, sys, io, contextlib
sys.argv = sys.argv[1:]
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    runpy.run_path(sys.argv[0], run_name="__main__")
out = json.loads(buf.getvalue().strip().splitlines()[-1])
out["peak_rss_kib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps(out))
"""


def ensure_venv():
    if not os.path.exists(PY):
        print("creating benches/.venv (numpy, scipy, gudhi) ...", file=sys.stderr)
        venv.create(VENV, with_pip=True)
        subprocess.check_call([PY, "-m", "pip", "install", "-q", "numpy", "scipy", "gudhi"])


def run_json(cmd, env=None):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def anchor(tool, n, reps):
    pgm = os.path.join(MAPS, f"grid_{n}.pgm")
    return run_json([PY, "-c", "import json\n" + WRAP, os.path.join(SHARED, "anchors.py"), tool, pgm, str(reps)])


def topocert(n, reps, threads):
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    exe = subprocess.run(["cargo", "bench", "--bench", "topology", "--no-run", "--message-format=json"],
                         check=True, capture_output=True, text=True, cwd=ROOT).stdout
    path = [json.loads(l)["executable"] for l in exe.splitlines()
            if l.startswith("{") and json.loads(l).get("executable") and "topology" in json.loads(l)["executable"]][-1]
    return run_json([path, MAPS, str(n), str(reps)], env=env)


def main():
    args = sys.argv[1:]
    gudhi_max, reps = 4096, 5
    sizes = []
    i = 0
    while i < len(args):
        if args[i] == "--gudhi-max":
            gudhi_max = int(args[i + 1]); i += 2
        elif args[i] == "--reps":
            reps = int(args[i + 1]); i += 2
        else:
            sizes.append(int(args[i])); i += 1
    sizes = sizes or [1024, 2048, 4096]
    ensure_venv()
    missing = [n for n in sizes if not os.path.exists(os.path.join(MAPS, f"grid_{n}.pgm"))]
    if missing:
        subprocess.check_call([PY, os.path.join(SHARED, "make_maps.py"), MAPS] + [str(n) for n in missing])
    rows = []
    for n in sizes:
        t2 = topocert(n, reps, 2)
        t1 = topocert(n, reps, 1)
        sc = anchor("scipy", n, reps)
        gu = anchor("gudhi", n, 1) if n <= gudhi_max else None
        rows.append((n, t1, t2, sc, gu))
    print(f"{'cells':>10} | {'topocert 1 thr':>15} | {'topocert 2 thr':>15} | {'scipy 2x label':>15} | {'GUDHI cubical':>14} | "
          f"{'tc2/scipy':>9} | {'GUDHI/tc2':>9} | {'peak MiB tc2/scipy/GUDHI':>24} | b0,b1 tc | b0,b1 scipy")
    for n, t1, t2, sc, gu in rows:
        g = f"{gu['median_s']:.3f} s" if gu else "-"
        gr = f"{gu['median_s'] / t2['median_s']:.1f}x" if gu else "-"
        gm = f"{gu['peak_rss_kib'] / 1024:.0f}" if gu else "-"
        print(f"{n}^2".rjust(10) + f" | {t1['median_s']:>13.3f} s | {t2['median_s']:>13.3f} s | {sc['median_s']:>13.3f} s | {g:>14} | "
              f"{t2['median_s'] / sc['median_s']:>8.2f}x | {gr:>9} | "
              f"{t2['peak_rss_kib'] / 1024:>7.0f} /{sc['peak_rss_kib'] / 1024:>6.0f} /{gm:>6} | {t2['b0']},{t2['b1']} | {sc['b0']},{sc['b1']}")


if __name__ == "__main__":
    main()
