#!/usr/bin/env bash
# Runs `topocert confirm SPEC --preset P --seed S` (P is $PRESET, quick by
# default; the defaults
# otherwise: 101 evaluation starts, early stop after 10 clean evaluations,
# best checkpoint, a 60,000-iteration budget) for each spec and seed, one
# training thread, into proofs/seeds/<spec>-s<S>/, skipping those already
# done, then writes proofs/seeds/table.md from every report.json there.
# Two runners may share the list (one per core, in different orders): each
# run is claimed with a lock folder first. A run left without report.json
# (an interrupted session) is started again from scratch.
# usage: proofs/seeds/run.sh [BIN] [SPEC...]   (seeds: SEEDS="0 1 2 3 4";
# the folder: OUT=proofs/seeds by default; the preset: PRESET=quick)
set -uo pipefail
cd "$(dirname "$0")/../.."
bin=${1:-target/release/topocert}
shift || true
[ -x "$bin" ] || { echo "error: $bin is not an executable topocert" >&2; exit 2; }
specs=${*:-pillar-point ring pillar-region pillar-slanted bypass-point encounter bypass}
for spec in $specs; do
  for s in ${SEEDS:-0 1 2 3 4}; do
    root=${OUT:-proofs/seeds}
    out=$root/$spec-s$s
    [ -f "$out/report.json" ] && continue
    mkdir "$out.lock" 2>/dev/null || continue
    rm -rf "$out"
    "$bin" confirm "specs/$spec.toml" --preset "${PRESET:-quick}" --seed "$s" --threads 1 \
      --out "$out" > "$root/$spec-s$s.log" 2>&1
    # keep the swept (best) policies, each repair round's policy, the curves
    # and the report; drop the replay buffers and optimizer states
    # (state.safetensors), ~14 MB a run, and the trained runs' last
    # checkpoints (their best/ is what was swept)
    find "$out" -name state.safetensors -delete 2>/dev/null
    rm -rf "$out"/mupo/checkpoint "$out"/sac/checkpoint "$out"/dsac/checkpoint
    rmdir "$out.lock"
  done
done
python3 proofs/seeds/table.py "${OUT:-proofs/seeds}" > "${OUT:-proofs/seeds}/table.md"
