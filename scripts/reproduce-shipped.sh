#!/usr/bin/env bash
# Re-make the shipped policies and SOPs (policies/*.onnx, policies/sop*.toml) from this tree,
# which must be clean and committed, and check that every network is bit-identical to the
# shipped one. With --install the shipped files are replaced by the re-made ones: the same
# weights, provenance naming this clean revision, and the run-time assurance envelope derived
# from training draws (control::rta::Envelope::derive). Then the two SOPs are distilled again
# from the installed policies, as they were made (three SOPs).
#
#   bash scripts/reproduce-shipped.sh [--install]      (about 6 min of training on 2 cores)
#
# Needs the oracles' .venv (bash tests/oracles/run.sh, or pip install -r
# tests/oracles/requirements-core.txt) for the `onnx` package that compares the weights.
set -euo pipefail
cd "$(dirname "$0")/.."
install=false
[[ "${1:-}" == "--install" ]] && install=true
if [[ -n "$(git status --porcelain --untracked-files=no)" ]]; then
    echo "reproduce-shipped: the tree has uncommitted changes; commit first" >&2
    exit 2
fi
cargo build --release
B=target/release/shearguard
O=out/reproduce
mkdir -p "$O"
train() { # NAME ARGS...
    local name=$1; shift
    echo "== training $name"
    "$B" train "$@" --no-resume --out "$O/$name.onnx" | tail -1
}
train ar-ppo --algo ar-ppo --scenario paper-nominal --seed 1 --steps 2000000 --activation libm-tanh
train mr-ppo --algo mr-ppo --scenario paper-nominal --seed 1 --steps 2000000 --activation libm-tanh
train ar-ppo-detector --algo ar-ppo --scenario paper-nominal --seed 1 --steps 2000000 \
    --warning-jitter 4 --activation libm-tanh
train ar-ppo-ops --algo ar-ppo --suite scenarios/suites/ops-train.toml --env operational \
    --layout operational --critic privileged --seed 1 --steps 2000000 \
    --zero-shot scenarios/ops/approach-ring.toml
# The daemon's default: the guidance-space policy with the shaker cap and the speed protection
# above 150-450 m, trained on ops-train plus the paper's trim-held encounters
# (policies/ops/LEARNING-20.md, run l25-gpapsh-sp90f-mr-s1), one thread.
train guidance-ops --algo mr-ppo --suite scenarios/suites/ops-train-paper.toml --env operational \
    --layout operational --critic privileged --seed 1 --steps 2000000 \
    --zero-shot scenarios/ops/approach-ring.toml --thrust-rule off \
    --action-space guidance:6:shaker:speed-0.9@150-450 --speed-floor 1.0 --threads 1
# Its run-time assurance recovery function: TOGA + 6° pitch, chosen over the procedure on ops-train
# validation draws (policies/ops/campaigns/val24-recovery-ops-train, policies/ops/LEARNING-20.md).
"$B" policy recovery --policy "$O/guidance-ops.onnx" --recovery toga-pitch:6 --out "$O/guidance-ops.onnx"
echo "== comparing the networks with the shipped files"
.venv/bin/python - "$O" <<'PY'
import sys, onnx
from onnx import numpy_helper
out = sys.argv[1]
bad = 0
for name in ["ar-ppo", "mr-ppo", "ar-ppo-detector", "ar-ppo-ops", "guidance-ops"]:
    a = {i.name: numpy_helper.to_array(i) for i in onnx.load(f"policies/{name}.onnx").graph.initializer}
    b = {i.name: numpy_helper.to_array(i) for i in onnx.load(f"{out}/{name}.onnx").graph.initializer}
    same = sorted(a) == sorted(b) and all(a[k].shape == b[k].shape and (a[k] == b[k]).all() for k in a)
    print(f"{name}: {'bit-identical' if same else 'DIFFERENT'} ({len(a)} tensors)")
    bad += not same
sys.exit(1 if bad else 0)
PY
if $install; then
    for name in ar-ppo mr-ppo ar-ppo-detector ar-ppo-ops guidance-ops; do
        cp "$O/$name.onnx" "policies/$name.onnx"
    done
    echo "== distilling the SOPs again from the installed policies"
    "$B" distill --policy onnx-bare:policies/ar-ppo.onnx --suite F --episodes 100 --dagger-iters 3 \
        --out policies/sop.toml --report policies/distill | tail -2
    "$B" distill --policy policies/ar-ppo-ops.onnx --suite scenarios/suites/ops-distill.toml \
        --dagger-iters 2 --out policies/sop-ops.toml --report policies/distill-ops | tail -2
    "$B" distill --policy policies/guidance-ops.onnx --suite scenarios/suites/ops-distill.toml \
        --dagger-iters 2 --out policies/sop-guidance-ops.toml --report policies/distill-guidance-ops | tail -2
    git status --short policies
fi
