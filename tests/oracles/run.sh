#!/usr/bin/env bash
# The independent Python oracles: each tests/oracles/*_oracle.py checks the release binary
# (target/release/shearguard, or $SHEARGUARD_BIN: `cargo build --release` first; nothing is
# built here) against a reference that shares no code with it. Every run starts with the list,
# one line per oracle (set, then its docstring's first line: what it checks against what);
# `--list` prints only that. Shared code: tests/oracles/oracle_common.py.
#
# Usage: tests/oracles/run.sh [--list] [all|core] [NAME...]  (default: $SHEARGUARD_ORACLES, else all)
#   all   install requirements-core.txt + requirements-interop.txt, run every oracle (CI)
#   core  install and run only the core set; the oracles marked `ORACLE_SET = "interop: ..."`
#         (MAVSDK, MAVProxy and its heavy dependencies) are skipped, each named with why
#   NAME  run only these oracles (alert_forwarding, alert_forwarding_oracle or its .py name)
# Each oracle sees the set as $SHEARGUARD_ORACLE_SET (all or core).
# Needs python3 (3.11+) with venv/pip and access to PyPI; installs into .venv/, again only when
# the pins change (a stamp file per requirements file). Runs every oracle even after a failure;
# exits with the first failing oracle's status (1 a check failed, 2 a setup error).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
ORACLES="$ROOT/tests/oracles"
cd "$ROOT"

list_only=0
only=()
set_name="${SHEARGUARD_ORACLES:-all}"
for arg in "$@"; do
    case "$arg" in
        --list) list_only=1 ;;
        all|core) set_name="$arg" ;;
        -h|--help) sed -n '2,16p' "$ORACLES/run.sh" | sed 's/^# \{0,1\}//'; exit 0 ;;
        -*) echo "tests/oracles/run.sh: unknown option '$arg' (want --list, all, core or oracle names)" >&2; exit 2 ;;
        *) arg="${arg%.py}"; only+=("${arg%_oracle}_oracle") ;;
    esac
done
if [[ "$set_name" != all && "$set_name" != core ]]; then
    echo "tests/oracles/run.sh: SHEARGUARD_ORACLES must be 'all' or 'core', not '$set_name'" >&2
    exit 2
fi

# path<TAB>set<TAB>why<TAB>summary per oracle, read from the sources (ast: nothing imported).
# Python 3.11+ stdlib only, so python3 serves before .venv exists.
plan_out="$(python3 "$ORACLES/oracle_common.py" plan "$ORACLES")"
mapfile -t PLAN <<<"$plan_out"
if [[ ${#only[@]} -gt 0 ]]; then
    chosen=()
    for want in "${only[@]}"; do
        found=0
        for entry in "${PLAN[@]}"; do
            if [[ "$(basename "${entry%%$'\t'*}" .py)" == "$want" ]]; then
                chosen+=("$entry")
                found=1
            fi
        done
        if [[ $found -eq 0 ]]; then
            echo "tests/oracles/run.sh: no oracle '$want' in $ORACLES (see --list)" >&2
            exit 2
        fi
    done
    PLAN=("${chosen[@]}")
fi
if [[ -z "$plan_out" || ${#PLAN[@]} -eq 0 ]]; then
    echo "tests/oracles/run.sh: FAIL: no oracles found in $ORACLES" >&2
    exit 2
fi
echo "oracles (tests/oracles/*_oracle.py; set '$set_name'):"
for entry in "${PLAN[@]}"; do
    IFS=$'\t' read -r path set why summary <<<"$entry"
    printf '  %-26s %-8s %s\n' "$(basename "$path" .py)" "$set" "$summary"
done
[[ $list_only -eq 0 ]] || exit 0

BIN="${SHEARGUARD_BIN:-$ROOT/target/release/shearguard}"
if [[ ! -x "$BIN" ]]; then
    echo "tests/oracles/run.sh: FAIL: no release binary at $BIN; run \`cargo build --release\` first" >&2
    exit 2
fi

VENV="$ROOT/.venv"
PY="$VENV/bin/python"
if [[ ! -x "$PY" ]]; then
    python3 -m venv "$VENV"
fi
REQS=("$ORACLES/requirements-core.txt")
if [[ "$set_name" == all ]]; then
    REQS+=("$ORACLES/requirements-interop.txt")
fi
# Reinstall only when the pins changed: a stamp file per requirements file holds a copy of it.
# The selected files go to pip together, so that one resolution sees every pin.
stale=0
for req in "${REQS[@]}"; do
    cmp -s "$req" "$VENV/.oracle-$(basename "$req")" 2>/dev/null || stale=1
done
if [[ $stale -eq 1 ]]; then
    echo "installing the oracles' packages ($(for r in "${REQS[@]}"; do basename "$r"; done | paste -sd ' '))"
    args=()
    for req in "${REQS[@]}"; do args+=(-r "$req"); done
    "$PY" -m pip install --quiet --disable-pip-version-check "${args[@]}"
    for req in "${REQS[@]}"; do cp "$req" "$VENV/.oracle-$(basename "$req")"; done
    rm -f "$VENV/.oracle-requirements"  # the stamp of the single requirements.txt of before
fi

export PYTHONDONTWRITEBYTECODE=1
status=0
passed=() skipped=() failed=()
t_all=$EPOCHREALTIME
for entry in "${PLAN[@]}"; do
    IFS=$'\t' read -r script set why summary <<<"$entry"
    name="$(basename "$script" .py)"
    if [[ "$set" != core && "$set_name" == core ]]; then
        echo "== $name: SKIP (SHEARGUARD_ORACLES=core: needs requirements-$set.txt: $why)"
        skipped+=("$name")
        continue
    fi
    echo "== $name.py"
    t0=$EPOCHREALTIME
    rc=0
    SHEARGUARD_BIN="$BIN" SHEARGUARD_ORACLE_SET="$set_name" "$PY" "$script" || rc=$?
    dt=$(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }')
    if [[ $rc -eq 0 ]]; then
        passed+=("$name ${dt} s")
    else
        failed+=("$name (exit $rc, ${dt} s)")
        [[ $status -ne 0 ]] || status=$rc
    fi
    echo "== $name: $([[ $rc -eq 0 ]] && echo OK || echo "FAIL (exit $rc)") in $dt s"
done
dt=$(awk -v a="$t_all" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.0f", b - a }')
echo "oracles: ${#passed[@]} passed, ${#failed[@]} failed, ${#skipped[@]} skipped in $dt s"
[[ ${#passed[@]} -eq 0 ]] || echo "  passed: $(printf '%s, ' "${passed[@]}" | sed 's/, $//')"
if [[ ${#skipped[@]} -gt 0 ]]; then
    echo "  skipped (SHEARGUARD_ORACLES=core; the interop set was not installed or run): ${skipped[*]}"
fi
if [[ $status -eq 0 ]]; then
    echo "oracles: OK"
else
    echo "oracles: FAIL: ${failed[*]}" >&2
fi
exit $status
