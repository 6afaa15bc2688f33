# pre-commit (https://pre-commit.com) configuration: copy to the root of the
# repository that holds the specs. A commit that changes a spec runs
# `topocert verify` on the changed specs (several at once: one summary
# table) and is refused unless every one passes the gate for the policy
# class you train: exit 1 (ruled out), 2 (bad spec, with its line) or 3
# (inconclusive) stops the commit.
repos:
  - repo: local
    hooks:
      - id: topocert-verify
        name: topocert verify (gate before training)
        # mixture:2 is what `topocert train --algo mupo` trains; use
        # `--policy continuous` for a SAC or DSAC baseline
        entry: topocert verify --policy mixture:2
        language: system
        files: ^specs/.*\.toml$
        require_serial: true
