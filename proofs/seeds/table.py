"""The "confirmed k/5" table of a seeds folder (proofs/seeds/ unless named):
one row per spec, from every <spec>-s<seed>/report.json (the finding kinds
of `topocert confirm`).

usage: python3 proofs/seeds/table.py [DIR] > DIR/table.md"""
import collections
import json
import pathlib
import sys

here = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parent)
rows = collections.defaultdict(list)
for rep in sorted(here.glob("*-s*/report.json")):
    spec, seed = rep.parent.name.rsplit("-s", 1)
    d = json.loads(rep.read_text())
    rows[spec].append((int(seed), d["finding"]["kind"], d["wall_s"]))
print("| spec | confirmed | seeds | findings (seed: kind) | wall s (median) |")
print("|---|---:|---:|---|---:|")
for spec, runs in sorted(rows.items()):
    runs.sort()
    ok = sum(1 for _, k, _ in runs if k == "confirmed")
    walls = sorted(w for _, _, w in runs)
    med = walls[len(walls) // 2]
    kinds = ", ".join(f"{s}: {k}" for s, k, _ in runs)
    print(f"| {spec} | {ok}/{len(runs)} | {len(runs)} | {kinds} | {med:.0f} |")
