# topocert as a CI gate before RL training (GitHub Actions).
#
# Copy to .github/workflows/topocert.yml. The `verify` job verifies every
# spec in specs/ against the policy class the `train` job trains; `train`
# runs only when the gate passes. Adapt POLICY, ALGO and the specs to train.
#
#   exit 0  every spec verified, the policy class not ruled out  -> train
#   exit 1  some spec certifies the policy class must fail       -> no training
#   exit 2  a spec does not load or is invalid-spec (annotated at its line)
#   exit 3  inconclusive at this resolution (try the --cell the reason names)
#
# With several specs the exit code is the most severe: 2 > 1 > 3 > 0.
name: topocert gate

on:
  pull_request:
    paths: ["specs/**", ".github/workflows/topocert.yml"]
  push:
    branches: [main]
    paths: ["specs/**", ".github/workflows/topocert.yml"]

env:
  # what `train` trains: MUPO with 2 components is `mixture:2`; a SAC or
  # DSAC baseline is `continuous`
  POLICY: mixture:2
  ALGO: mupo

jobs:
  verify:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - name: Build topocert
        # in another repository: cargo install --locked --git <topocert's repository>
        run: |
          cargo build --release --locked --bin topocert
          echo "$PWD/target/release" >> "$GITHUB_PATH"
      - name: Verify every spec
        # ::error / ::warning / ::notice annotations on the specs (errors at
        # their line), a JUnit report, JSON Lines and one certificate per spec.
        # To let an inconclusive spec pass: append `|| test $? -eq 3`.
        run: |
          mkdir -p build/certs
          topocert verify specs/ --policy "$POLICY" --format github \
            --junit build/topocert.xml --json build/verdicts.jsonl --cert build/certs
      - name: Re-check the certificates without the grid
        run: for c in build/certs/*.cert.json; do topocert check "$c"; done
      - name: Summary
        if: always()
        run: |
          test -s build/verdicts.jsonl || exit 0
          {
            echo "| spec file | name | verdict | policy modes | reasons |"
            echo "|---|---|---|---|---|"
            jq -r '"| \(.file) | \(.spec) | \(.verdict) | \(.required_modes // "-") | \([.reasons[].kind] | unique | join(", ")) |"' build/verdicts.jsonl
          } >> "$GITHUB_STEP_SUMMARY"
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: topocert-verdicts
          path: build/
          if-no-files-found: ignore

  train:
    needs: verify
    runs-on: ubuntu-latest
    strategy:
      matrix:
        spec: [specs/ring.toml]
    steps:
      - uses: actions/checkout@v4
      - name: Build topocert
        run: |
          cargo build --release --locked --bin topocert
          echo "$PWD/target/release" >> "$GITHUB_PATH"
      - name: Train
        # `train` checks the verdict itself too (exit 1 when the verifier
        # rules the algorithm out); never pass --force in a gate
        run: topocert train "${{ matrix.spec }}" --algo "$ALGO" --preset quick --quiet --out runs/train
      - uses: actions/upload-artifact@v4
        with:
          name: run-${{ strategy.job-index }}
          path: runs/train/
