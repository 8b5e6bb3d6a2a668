#!/usr/bin/env bash
# Independent Python/SciPy oracles for the shearguard wind field and ISA.
# Needs only python3 (3.11+) with venv/pip and access to PyPI; builds nothing: it checks the
# release binary that `cargo build --release` left at target/release/shearguard (or $SHEARGUARD_BIN).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"

BIN="${SHEARGUARD_BIN:-$ROOT/target/release/shearguard}"
if [[ ! -x "$BIN" ]]; then
    echo "tests/oracles/run.sh: FAIL: no release binary at $BIN; run \`cargo build --release\` first" >&2
    exit 2
fi

VENV="$ROOT/.venv"
REQ="$ROOT/tests/oracles/requirements.txt"
if [[ ! -x "$VENV/bin/python" ]]; then
    python3 -m venv "$VENV"
fi
# Reinstall only when the pins changed (a stamp file holds a copy of the requirements).
STAMP="$VENV/.oracle-requirements"
if ! cmp -s "$REQ" "$STAMP" 2>/dev/null; then
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$REQ"
    cp "$REQ" "$STAMP"
fi

export PYTHONDONTWRITEBYTECODE=1
status=0
for script in "$ROOT"/tests/oracles/*_oracle.py; do
    echo "== $(basename "$script")"
    SHEARGUARD_BIN="$BIN" "$VENV/bin/python" "$script" || status=$?
    [[ $status -eq 0 ]] || break
done
if [[ $status -eq 0 ]]; then
    echo "oracles: OK"
else
    echo "oracles: FAIL (exit $status)" >&2
fi
exit $status
