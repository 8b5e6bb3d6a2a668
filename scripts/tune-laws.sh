#!/usr/bin/env bash
# The gain search of the expert guidance laws (docs/guidance-laws.md#gain-search), on the
# validation draws of ops-train only: the 200 draws of `policies/ops/campaigns/ops-train-val/`
# (`evaluate --suite scenarios/suites/ops-train.toml --draws 200 --warning detector`, episode
# seeds 0x0EA1_0001..), each law under the run-time assurance monitor (`rta:LAW`), beside the
# procedure. Never ops-test, F or F-sensed.
#
# The criterion, fixed before the search: per law family, (1) the most draws survived; (2) among
# the gains tied on (1), the lowest mean height lost after the warning over the draws that every
# tied candidate survives (paired; draws with a warning); (3) the first in grid order. scripts/choose-gains.py applies
# it and writes chosen-gains.json (machine-readable) and chosen-gains.md into the campaign.
#
# Usage: scripts/tune-laws.sh [OUT_DIR]   (default policies/ops/campaigns/ops-train-laws)
# Env: SHEARGUARD (the CLI binary; default target/release/shearguard, or
#      $CARGO_TARGET_DIR/release/shearguard), JOBS (worker threads).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-policies/ops/campaigns/ops-train-laws}
BIN=${SHEARGUARD:-${CARGO_TARGET_DIR:-target}/release/shearguard}

# The grid (deg, 1/s, m, m/s as each law's spec says). `guided` is constant pitch through the
# shipped guidance space's own loops (docs/guidance-laws.md#guided-the-policys-own-loops-at-a-constant-reference): the pitch, and which of the
# default policy's protections (its pitch cap at the shaker, its speed protection
# 0.9@150-450) are on; the speed protection's own settings are the default policy's, not searched.
GRID=(
  toga-pitch:6 toga-pitch:8 toga-pitch:10 toga-pitch:12 toga-pitch:14 toga-pitch:15
  alpha-hold:0 alpha-hold:1 alpha-hold:2 alpha-hold:2.5 alpha-hold:3 alpha-hold:4
  gamma:0:1 gamma:2:0.5 gamma:2:1 gamma:2:2 gamma:4:0.5 gamma:4:1 gamma:4:2 gamma:6:1 gamma:6:2
  sgg:0.5 sgg:1 sgg:2 sgg:3
  altitude:-30:0.2 altitude:0:0.1 altitude:0:0.2 altitude:0:0.4 altitude:30:0.1
  altitude:30:0.2 altitude:30:0.4 altitude:60:0.2 altitude:100:0.2
  zhao-bryson:-2:0.85 zhao-bryson:0:0.8 zhao-bryson:0:0.9 zhao-bryson:2:0.8 zhao-bryson:2:0.9
  zhao-bryson:4:0.8 zhao-bryson:4:0.9 zhao-bryson:6:0.85
  guided:4:shaker guided:6:shaker guided:8:shaker guided:10:shaker guided:12:shaker
  guided:4:speed-0.9@150-450 guided:6:speed-0.9@150-450 guided:8:speed-0.9@150-450
  guided:10:speed-0.9@150-450 guided:12:speed-0.9@150-450
  guided:4:shaker:speed-0.9@150-450 guided:6:shaker:speed-0.9@150-450
  guided:8:shaker:speed-0.9@150-450 guided:10:shaker:speed-0.9@150-450
  guided:12:shaker:speed-0.9@150-450
)
controllers="procedure"
for g in "${GRID[@]}"; do controllers+=",rta:$g"; done

"$BIN" evaluate --suite scenarios/suites/ops-train.toml --draws 200 --warning detector \
  --controllers "$controllers" --out "$OUT" --no-figures ${JOBS:+--jobs "$JOBS"}
python3 scripts/choose-gains.py "$OUT"
