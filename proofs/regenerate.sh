#!/usr/bin/env bash
# Regenerates proofs/certs/<name>.cert.json for every spec in specs/ and re-checks each.
# usage: proofs/regenerate.sh   (from the repository root; builds the release binary)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/topocert
mkdir -p proofs/certs
for spec in specs/*.toml; do
  name=$(basename "$spec" .toml)
  # exit 3 (inconclusive) still writes a certificate of what was proved
  "$bin" verify "$spec" --cert "proofs/certs/$name.cert.json" >/dev/null || [ $? -eq 3 ]
  "$bin" check "proofs/certs/$name.cert.json"
done

# Policy certificates (prove) of committed runs; exit 1 (a failing start
# found) and 3 (undecided pieces) still write a partial certificate.
policy() {
  local spec=$1 run=$2 name=$3
  shift 3
  local rc=0
  "$bin" prove "$spec" --policy "$run" --cert "proofs/certs/$name.policy.cert.json" "$@" >/dev/null || rc=$?
  if [ "$rc" -eq 2 ] || [ "$rc" -gt 3 ]; then exit "$rc"; fi
  "$bin" check "proofs/certs/$name.policy.cert.json"
}
policy specs/pillar-point.toml proofs/experiments/pillar-point-default/mupo pillar-point-mupo
policy specs/pillar-point.toml proofs/experiments/pillar-point-default/sac pillar-point-sac --max-depth 20
policy specs/bypass.toml proofs/experiments/bypass-quick/mupo bypass-quick-mupo
# an ONNX MLP exported by PyTorch (examples/export_onnx.py): a continuous
# policy, proven where it is safe, its failing band left out
policy specs/pillar-point.toml tests/data/pillar-point-mlp.onnx pillar-point-mlp-onnx
# a rectangle X_init (boxes, area): the continuous baseline, partial
policy specs/pillar-region.toml proofs/experiments/pillar-region/sac pillar-region-sac --max-depth 12
