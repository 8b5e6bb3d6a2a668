#!/usr/bin/env bash
# The README's main job: ONNX Runtime (pinned wheel into .venv/, SHA-256 checked; a no-op when
# present), then `shearguard demo` — the simulator endpoint and the advisory daemon in one process
# over loopback MAVLink through approach-low-severe (the demo's default scenario: a low ILS
# approach on the autopilot into a microburst; `--scenario paper-severe` for the paper's
# encounter), with the shipped policy and SOP, command mode.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-onnxruntime.sh
cargo run --release -- demo "$@"
