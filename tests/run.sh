#!/usr/bin/env bash
# The test command of the README: the Rust test suite, the Python package's tests, then the Python oracles (SciPy, pymavlink,
# MAVSDK, MAVProxy, onnxruntime, PyWavelets/scikit-learn, ArduPlane SITL) against the release
# binary. Installs the oracles' Python packages into .venv/ itself; SHEARGUARD_ORACLES=core
# installs and runs only the core set (no MAVSDK/MAVProxy; see tests/oracles/run.sh --help).
set -euo pipefail
cd "$(dirname "$0")/.."
# ONNX Runtime 1.31.1 for the policy-file tests (pinned wheel into .venv/, SHA-256 checked).
bash scripts/setup-onnxruntime.sh
cargo test --release --workspace --all-targets
cargo build --release
# The Python package (python/): pinned dependencies, a maturin build into .venv/, pytest.
bash python/run-tests.sh
bash tests/oracles/run.sh
