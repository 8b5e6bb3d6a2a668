#!/usr/bin/env bash
# Fly the guidance laws with the gains chosen on ops-train validation draws
# (policies/ops/campaigns/ops-train-laws/chosen-gains.json, scripts/tune-laws.sh) on the frozen
# test suites — for reporting only, never for choosing — beside the procedure and the shipped
# operational policies monitored and bare (the default, policies/guidance-ops.onnx, and the one
# before it, policies/ar-ppo-ops.onnx) and the SOPs distilled from them (flown as written, no
# monitor), and print the comparison (scripts/compare.py).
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
# The best law: the most ops-train validation draws survived (ties: the first family listed).
BEST=$(python3 -c 'import json; d = json.load(open("policies/ops/campaigns/ops-train-laws/chosen-gains.json")); print(max(d["laws"].values(), key=lambda v: v["survived"])["chosen"])')
# Constant pitch through the default policy's own loops (the `guided` family): the policy
# against its loops at a constant reference, i.e. what the network adds.
GUIDED=$(python3 -c 'import json; d = json.load(open("policies/ops/campaigns/ops-train-laws/chosen-gains.json")); print(d["laws"]["guided"]["chosen"])')
POLICY=policies/guidance-ops.onnx
BEFORE=policies/ar-ppo-ops.onnx
SOPS=sop:policies/sop-guidance-ops.toml,sop:policies/sop-ops.toml
CONTROLLERS="procedure,onnx:$POLICY,onnx-bare:$POLICY,onnx:$BEFORE,onnx-bare:$BEFORE,$LAWS,$SOPS"
for suite in ops-test F-sensed; do
  out="$ROOT/$suite-laws"
  "$BIN" evaluate --suite "scenarios/suites/$suite.toml" --warning detector \
    --controllers "$CONTROLLERS" --out "$out" --no-figures ${JOBS:+--jobs "$JOBS"}
  # Every law and the policies against the procedure.
  IFS=, read -r -a specs <<< "$CONTROLLERS"
  python3 scripts/compare.py "$out" "${specs[@]}" --baseline procedure --markdown > "$out/compare.md"
  # ... and against the monitored policy (what a new policy must beat).
  python3 scripts/compare.py "$out" "${specs[@]}" --baseline "onnx:$POLICY" --markdown > "$out/compare-vs-policy.md"
  # ... and against the best law (what the policy is asked to beat, monitored and bare).
  python3 scripts/compare.py "$out" "${specs[@]}" --baseline "$BEST" --markdown > "$out/compare-vs-best-law.md"
  # ... and against the policy's own loops at a constant reference.
  python3 scripts/compare.py "$out" "${specs[@]}" --baseline "$GUIDED" --markdown > "$out/compare-vs-guided.md"
done
