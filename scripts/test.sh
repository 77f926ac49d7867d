#!/usr/bin/env bash
# The README's test command: every set-up step the tests need on a fresh machine, then the suite.
# Reference-data tests read $STEREOTYPE_DATA (unset: they skip with one line; .ci/run sets it).
set -euo pipefail
cd "$(dirname "$0")/.."
# The learned hand models come from their registry package (PyPI), checked by sha256.
echo "+ bash scripts/fetch-models.sh"
bash scripts/fetch-models.sh
echo "+ cargo test --workspace --all-targets $*"
cargo test --workspace --all-targets "$@"
echo "+ cargo test --workspace --doc"
cargo test --workspace --doc
