#!/usr/bin/env bash
# The README's test command: every set-up step the tests need on a fresh machine, then the suite.
# Reference-data tests read $STEREOTYPE_DATA (unset: they skip with one line; .ci/run sets it).
set -euo pipefail
cd "$(dirname "$0")/.."
echo "+ cargo test --workspace --all-targets $*"
cargo test --workspace --all-targets "$@"
echo "+ cargo test --workspace --doc"
cargo test --workspace --doc
