#!/usr/bin/env bash
# The Python package's tests (part of tests/run.sh): install the pinned dependencies
# (python/requirements.txt, python/requirements-sb3.txt) into .venv/, build and install the package from this checkout with
# maturin (`pip install ./python`, an abi3 wheel), then run pytest on python/tests against the
# release CLI (target/release/shearguard or $SHEARGUARD_BIN: `cargo build --release` first).
# pytest's exit code 5 (no tests collected) is a failure here, not a pass.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
[[ -x "$VENV/bin/python" ]] || python3 -m venv "$VENV"
PY="$VENV/bin/python"
STAMP="$VENV/.python-requirements.sha256"
WANT="$(cat python/requirements.txt python/requirements-sb3.txt | sha256sum | cut -d' ' -f1)"
if [[ ! -f "$STAMP" || "$(cat "$STAMP")" != "$WANT" ]]; then
    # requirements-sb3.txt: Stable-Baselines3 and torch (with CUDA libraries from PyPI: a
    # multi-GB download the first time) for python/tests/test_sb3.py.
    "$PY" -m pip install --quiet --disable-pip-version-check -r python/requirements.txt \
        -r python/requirements-sb3.txt
    echo "$WANT" >"$STAMP"
fi
# The policy-file tests fly onnx:… controllers through ONNX Runtime (pinned, checksummed).
bash scripts/setup-onnxruntime.sh >/dev/null
"$PY" -m pip install --quiet --disable-pip-version-check --no-deps --force-reinstall ./python
set +e
"$PY" -m pytest -q python/tests "$@"
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
    echo "python/run-tests.sh: FAIL: pytest collected no tests in python/tests" >&2
    exit 1
fi
exit $rc
