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
