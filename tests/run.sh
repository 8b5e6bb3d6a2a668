#!/usr/bin/env bash
# The test command of the README: the Rust test suite, then the Python oracles (SciPy) against
# the release binary. Installs the oracles' Python packages into .venv/ itself.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --all-targets
cargo build --release
bash tests/oracles/run.sh
