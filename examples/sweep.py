#!/usr/bin/env python3
"""Sweep verify, train, confirm and prove over a grid of specs x seeds as Ray tasks.

Each task is one call of the topocert CLI with --threads 1, on a local Ray
instance (`ray.init()`) or on an existing cluster (--address). Each finished
task leaves one JSON file in OUT/reports/ with everything needed to
reproduce it: the spec's sha256 and text, the seed, topocert's version, the
command and the machine, with the CLI's own report inside. The tables
OUT/table.csv and OUT/table.md are rebuilt from every file in OUT/reports/
(and in each --merge folder), so sweeps run at different times or on
different clusters merge into one table.

    pip install ./python "ray[default]"            # once; and cargo build --release
    python examples/sweep.py --specs specs/pillar-point.toml specs/ring.toml \\
        --seeds 0 1 2 --jobs verify confirm --preset quick --out sweeps/quick
    python examples/sweep.py --address ray://head:10001 --cli /opt/topocert ...
    python examples/sweep.py --merge sweeps/a sweeps/b --out sweeps/all   # tables only
    python examples/sweep.py --specs specs/pillar-point.toml --jobs prove \\
        --policy proofs/experiments/pillar-point-default/mupo --parts 8 --out sweeps/proof

A prove job spreads the N parts of X_init (`prove --pieces K/N`) over Ray
tasks, one per part; the driver keeps each part's certificate in
OUT/proofs/<spec>/, joins them with `topocert merge-proofs` into
OUT/proofs/<spec>/proof.cert.json and re-verifies that with `topocert
check`. The policy's run directory must be at the same path on every
worker.

A spec travels to the worker as text, so a worker needs only the CLI (on its
PATH, or --cli). A spec with a `[map] image` needs that image at the same
path on every worker.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOBS = ("verify", "train", "confirm", "prove")
COLUMNS = (
    "job", "spec", "seed", "algo", "preset", "iterations", "outcome", "detail",
    "exit_code", "wall_s", "tool_version", "spec_sha256", "host", "report",
)


def default_cli() -> str | None:
    found = shutil.which("topocert")
    if found:
        return found
    built = ROOT / "target" / "release" / "topocert"
    return str(built) if built.is_file() else None


def run_task(task: dict) -> dict:
    """One CLI call in a fresh folder on whichever machine Ray picked.
    Returns the report document (never raises: a failed call is a row)."""
    cli, job, seed = task["cli"], task["job"], task["seed"]
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="topocert-sweep-") as tmp:
        spec = Path(tmp) / Path(task["spec"]).name
        spec.write_text(task["spec_text"])
        out = Path(tmp) / "out"
        if job == "verify":
            cmd = [cli, "verify", str(spec), "--json", "-"]
        elif job == "train":
            cmd = [cli, "train", str(spec), "--algo", task["algo"], "--seed", str(seed),
                   "--preset", task["preset"], "--threads", "1", "--quiet", "--out", str(out)]
            if task["algo"] != "mupo":
                cmd.append("--force")
        elif job == "prove":
            part_cert = Path(tmp) / "part.cert.json"
            cmd = [cli, "prove", str(spec), "--policy", task["policy"], "--pieces",
                   f"{seed}/{task['parts']}", "--max-depth", str(task["max_depth"]),
                   "--cert", str(part_cert), "--json", "-"]
        else:
            cmd = [cli, "confirm", str(spec), "--seed", str(seed), "--preset", task["preset"],
                   "--threads", "1", "--out", str(out)]
        if job in ("train", "confirm") and task["iterations"]:
            cmd += ["--iterations", str(task["iterations"])]
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        doc = {"stdout_tail": p.stdout[-2000:], "stderr_tail": p.stderr[-2000:]}
        try:
            if job == "verify":
                doc["report"] = json.loads(p.stdout)
            elif job == "prove":
                doc["report"] = json.loads(p.stdout)  # prove --json -: the document alone
                doc["cert"] = json.loads(part_cert.read_text())
            elif job == "train":
                doc["report"] = train_summary(out)
            else:
                doc["report"] = json.loads((out / "report.json").read_text())
        except (OSError, ValueError) as e:
            doc["report"] = None
            doc["error"] = f"no report: {e}"
    shown = [task["spec"] if c == str(spec) else c for c in cmd]
    doc.update(
        job=job, spec=task["spec"], spec_text=task["spec_text"], seed=seed,
        spec_sha256=hashlib.sha256(task["spec_text"].encode()).hexdigest(),
        algo=task["algo"] if job == "train" else ("mupo+sac" if job == "confirm" else ""),
        preset=task["preset"] if job in ("train", "confirm") else "",
        iterations=task["iterations"] if job in ("train", "confirm") else "",
        part=f"{seed}/{task['parts']}" if job == "prove" else "",
        command=" ".join(shown).replace(tmp + "/out", "OUT"),
        exit_code=p.returncode, wall_s=round(time.time() - t0, 3),
        tool_version=task["tool_version"], host=platform.node(),
        python=platform.python_version(), machine=platform.machine(),
    )
    return doc


def keep_part(out: Path, task: dict, cert: dict) -> None:
    """A part's certificate in OUT/proofs/<spec>/, beside a copy of its spec,
    its paths made relative to that folder (the worker wrote them relative
    to its own temporary folder)."""
    folder = out / "proofs" / Path(task["spec"]).stem
    folder.mkdir(parents=True, exist_ok=True)
    spec = folder / Path(task["spec"]).name
    spec.write_text(task["spec_text"])
    cert["spec"]["path"] = spec.name
    ck = Path(task["policy"])
    ck = ck if (ck / "run.json").is_file() else ck / "checkpoint"
    for key, name in (("tensors", "policy.safetensors"), ("run", "run.json")):
        cert["policy"][key]["path"] = os.path.relpath(ck / name, folder.resolve())
    part = folder / f"part-{task['seed']}-of-{task['parts']}.cert.json"
    (part.with_suffix(".tmp")).write_text(json.dumps(cert, indent=1))
    os.replace(part.with_suffix(".tmp"), part)


def join_parts(cli: str, folder: Path) -> None:
    """merge-proofs of the parts in `folder`, then check of the result."""
    parts = sorted(str(p) for p in folder.glob("part-*.cert.json"))
    merged = folder / "proof.cert.json"
    m = subprocess.run([cli, "merge-proofs", *parts, "-o", str(merged)], capture_output=True, text=True)
    print(m.stdout.strip() or m.stderr.strip(), flush=True)
    if m.returncode == 0:
        c = subprocess.run([cli, "check", str(merged)], capture_output=True, text=True)
        print(c.stdout.strip() or c.stderr.strip(), flush=True)


def train_summary(run: Path) -> dict:
    """The last evaluation of a run (eval.csv) and its run.json progress."""
    with open(run / "eval.csv") as f:
        evals = list(csv.DictReader(f))
    progress = json.loads((run / "checkpoint" / "run.json").read_text())["progress"]
    return {"last_eval": evals[-1] if evals else None, "evaluations": len(evals),
            "iteration": progress["iteration"]}


def outcome(doc: dict) -> tuple[str, str]:
    """(outcome, detail) of one report for the table."""
    r = doc.get("report")
    if r is None:
        return "error", doc.get("error", "") + " " + doc.get("stderr_tail", "")[-200:].strip()
    if doc["job"] == "verify":
        kinds = ",".join(sorted({x.get("kind", "") for x in r.get("reasons", [])}))
        return r["verdict"], f"required_modes={r.get('required_modes')} reasons={kinds}"
    if doc["job"] == "prove":
        fails = sum(1 for x in r["pieces"] if x["status"] == "fails")
        undecided = sum(1 for x in r["pieces"] if x["status"] == "undecided")
        return (f"proved {100 * r['fraction']:.4f}% of X_init",
                f"part {doc.get('part')}; {fails} failing, {undecided} undecided pieces")
    if doc["job"] == "train":
        e = r.get("last_eval") or {}
        return (f"return {float(e.get('mean_return', 'nan')):.2f}",
                f"iteration {r['iteration']}; goal {e.get('goal_rate')} safe {e.get('safe_rate')}")
    finding = r.get("finding") or {}
    return ("confirmed" if r.get("confirmed") else "not confirmed"), finding.get("kind", "")


def table(folders: list[Path], out: Path) -> list[dict]:
    """Merges every report in the folders' reports/ (one row per job, spec
    hash, seed, algo, preset, iterations and version: the newest wins) and
    writes out/table.csv and out/table.md."""
    rows = {}
    for folder in folders:
        for f in sorted((folder / "reports").glob("*.json")):
            doc = json.loads(f.read_text())
            key = tuple(str(doc.get(k)) for k in
                        ("job", "spec_sha256", "seed", "algo", "preset", "iterations", "tool_version"))
            oc, detail = outcome(doc)
            row = {c: doc.get(c, "") for c in COLUMNS}
            row.update(outcome=oc, detail=detail, report=str(f))
            if key not in rows or f.stat().st_mtime >= Path(rows[key]["report"]).stat().st_mtime:
                rows[key] = row
    ordered = sorted(rows.values(), key=lambda r: (r["job"], r["spec"], str(r["seed"])))
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "table.csv.tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(ordered)
    os.replace(out / "table.csv.tmp", out / "table.csv")
    shown = ("job", "spec", "seed", "algo", "outcome", "detail", "exit_code", "wall_s", "tool_version", "spec_sha256")
    lines = ["| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    for r in ordered:
        cells = [str(r[c])[:12] if c == "spec_sha256" else str(r[c]).replace("|", "/") for c in shown]
        lines.append("| " + " | ".join(cells) + " |")
    (out / "table.md.tmp").write_text("\n".join(lines) + "\n")
    os.replace(out / "table.md.tmp", out / "table.md")
    return ordered


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description="verify / train / confirm / prove over specs x seeds as Ray tasks",
        epilog=__doc__.split("\n\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--specs", nargs="+", type=Path, default=[])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--jobs", nargs="+", choices=JOBS, default=["verify"])
    ap.add_argument("--algo", default="mupo", choices=("mupo", "sac", "dsac"), help="for train jobs")
    ap.add_argument("--preset", default="quick", choices=("quick", "paper"))
    ap.add_argument("--iterations", type=int, help="budget of train and confirm jobs [CLI default]")
    ap.add_argument("--out", type=Path, required=True, help="folder of reports/ and the tables")
    ap.add_argument("--merge", nargs="*", type=Path, default=[], help="also merge these sweeps' reports")
    ap.add_argument("--address", help="an existing Ray cluster (default: a local ray.init())")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance [all]")
    ap.add_argument("--cli", default=default_cli(), help="the topocert binary on the workers")
    ap.add_argument("--policy", type=Path, help="for prove jobs: the run directory to prove")
    ap.add_argument("--parts", type=int, default=4, help="for prove jobs: parts of X_init (a power of two)")
    ap.add_argument("--max-depth", type=int, default=18, help="for prove jobs: prove's --max-depth")
    a = ap.parse_args(argv)
    if "prove" in a.jobs:
        if a.policy is None:
            ap.error("prove jobs need --policy RUN")
        if a.parts < 1 or a.parts & (a.parts - 1):
            ap.error(f"--parts must be a power of two, got {a.parts}")

    tasks = []
    for spec in a.specs:
        try:
            text = spec.read_text()
        except OSError as e:
            ap.error(f"{spec}: {e}")
        for job in a.jobs:
            # a prove job's tasks are its parts (in the seed column)
            seeds = [0] if job == "verify" else range(a.parts) if job == "prove" else a.seeds
            for seed in seeds:
                tasks.append(dict(job=job, spec=str(spec), spec_text=text, seed=seed, algo=a.algo,
                                  preset=a.preset, iterations=a.iterations, cli=a.cli,
                                  policy=str(a.policy.resolve()) if a.policy else "",
                                  parts=a.parts, max_depth=a.max_depth))
    if tasks:
        if not a.cli:
            ap.error("no topocert binary: put it on PATH, build it (cargo build --release) or pass --cli")
        version = subprocess.run([a.cli, "--version"], capture_output=True, text=True, check=True).stdout.split()[-1]
        import ray

        ray.init(address=a.address, num_cpus=None if a.address else a.num_cpus,
                 include_dashboard=False, log_to_driver=False)
        remote = ray.remote(num_cpus=1)(run_task)
        pending = {remote.remote(dict(t, tool_version=version)): t for t in tasks}
        reports = a.out / "reports"
        reports.mkdir(parents=True, exist_ok=True)
        done = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            t = pending.pop(ready[0])
            doc = ray.get(ready[0])
            name = f"{t['job']}-{Path(t['spec']).stem}-s{t['seed']}-{doc['spec_sha256'][:12]}.json"
            (reports / (name + ".tmp")).write_text(json.dumps(doc, indent=1, sort_keys=True))
            os.replace(reports / (name + ".tmp"), reports / name)
            done += 1
            if t["job"] == "prove" and doc.get("cert"):
                keep_part(a.out, t, doc["cert"])
            print(f"[{done}/{len(tasks)}] {t['job']} {t['spec']} seed {t['seed']}: "
                  f"{outcome(doc)[0]} (exit {doc['exit_code']}, {doc['wall_s']:.1f} s)", flush=True)
        ray.shutdown()
        for spec in {t["spec"] for t in tasks if t["job"] == "prove"}:
            join_parts(a.cli, a.out / "proofs" / Path(spec).stem)
    rows = table([a.out, *a.merge], a.out)
    print(f"{len(rows)} rows in {a.out / 'table.csv'} and {a.out / 'table.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
