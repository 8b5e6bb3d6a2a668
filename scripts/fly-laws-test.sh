#!/usr/bin/env bash
# Fly the guidance laws with the gains chosen on ops-train validation draws
# (policies/ops/campaigns/ops-train-laws/chosen-gains.json, scripts/tune-laws.sh) on the frozen
# test suites — for reporting only, never for choosing — beside the procedure and the shipped
# operational policy monitored and bare, and print the comparison (scripts/compare.py).
#
# Usage: scripts/fly-laws-test.sh [OUT_ROOT]   (default policies/ops/campaigns)
#   writes OUT_ROOT/ops-test-laws/ and OUT_ROOT/F-sensed-laws/ (campaign + compare.md)
# Env: SHEARGUARD (the CLI binary), JOBS (worker threads). Needs ONNX Runtime
# (scripts/setup-onnxruntime.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=${1:-policies/ops/campaigns}
BIN=${SHEARGUARD:-${CARGO_TARGET_DIR:-target}/release/shearguard}
LAWS=$(python3 -c 'import json; d = json.load(open("policies/ops/campaigns/ops-train-laws/chosen-gains.json")); print(",".join(v["chosen"] for v in d["laws"].values()))')
POLICY=policies/ar-ppo-ops.onnx
CONTROLLERS="procedure,onnx:$POLICY,onnx-bare:$POLICY,$LAWS"
for suite in ops-test F-sensed; do
  out="$ROOT/$suite-laws"
  "$BIN" evaluate --suite "scenarios/suites/$suite.toml" --warning detector \
    --controllers "$CONTROLLERS" --out "$out" --no-figures ${JOBS:+--jobs "$JOBS"}
  # Every law and the policies against the procedure.
  IFS=, read -r -a specs <<< "$CONTROLLERS"
  python3 scripts/compare.py "$out" "${specs[@]}" --baseline procedure --markdown > "$out/compare.md"
  # ... and against the monitored policy (what a new policy must beat).
  python3 scripts/compare.py "$out" "${specs[@]}" --baseline "onnx:$POLICY" --markdown > "$out/compare-vs-policy.md"
done
