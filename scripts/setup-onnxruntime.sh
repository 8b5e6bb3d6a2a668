#!/usr/bin/env bash
# Installs the ONNX Runtime shared library that shearguard loads at run time for policy files
# (`onnx:PATH` controllers, `shearguard policy eval --engine ort`, the ONNX tests):
# libonnxruntime.so.1.31.1 from the pinned onnxruntime 1.31.1 wheel on PyPI, into .venv/ of the
# checkout (where shearguard looks for it), and checks the library's SHA-256 against the value
# recorded here. Idempotent: an installed, verified library is left alone.
#
# Needs python3 (3.11+) with venv/pip and access to PyPI (or a pip mirror/cache). Prints the
# library's path on success. Afterwards shearguard finds it by itself when run from the checkout;
# elsewhere pass `--ort-lib PATH` or set ORT_DYLIB_PATH=PATH.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
VERSION=1.31.1
LIBNAME="libonnxruntime.so.$VERSION"

# SHA-256 of onnxruntime/capi/libonnxruntime.so.1.31.1 inside the PyPI wheels (the library is
# the same file in the cp311, cp312 and cp313 wheels of one platform; checked 2026-12-13).
# To re-derive: pip download --no-deps onnxruntime==1.31.1, unzip, sha256sum the library.
case "$(uname -s)-$(uname -m)" in
    Linux-x86_64) WANT=fc44112fbe06d7d689c57e11d3862031f64711007e4ee020f8eed5185fd2c1d3 ;;
    Linux-aarch64) WANT=8aa3b76b28c778a2b1dd660d34161adb1d508c9ccd04ff9dc80e26eca5df8467 ;;
    *)
        echo "setup-onnxruntime: FAIL: no recorded checksum for $(uname -s)-$(uname -m); install" \
            "ONNX Runtime $VERSION yourself and pass --ort-lib or ORT_DYLIB_PATH" >&2
        exit 2
        ;;
esac

find_lib() {
    local f
    for f in "$VENV"/lib/python3*/site-packages/onnxruntime/capi/"$LIBNAME"; do
        [[ -f "$f" ]] && { echo "$f"; return 0; }
    done
    return 1
}

sha256_of() {
    if command -v sha256sum >/dev/null 2>&1; then
        sha256sum "$1" | cut -d' ' -f1
    else
        "$VENV/bin/python" -c 'import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],"rb").read()).hexdigest())' "$1"
    fi
}

if [[ ! -x "$VENV/bin/python" ]]; then
    python3 -m venv "$VENV"
fi
if ! LIB="$(find_lib)"; then
    # Only the wheel itself (its Python dependencies are the oracles' business:
    # tests/oracles/requirements.txt pins the same onnxruntime with them). A wheel install runs
    # no code; the library is checked below before anything loads it.
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
        --only-binary=:all: "onnxruntime==$VERSION"
    LIB="$(find_lib)" || {
        echo "setup-onnxruntime: FAIL: the onnxruntime $VERSION wheel has no $LIBNAME" >&2
        exit 1
    }
fi
GOT="$(sha256_of "$LIB")"
if [[ "$GOT" != "$WANT" ]]; then
    echo "setup-onnxruntime: FAIL: $LIB has SHA-256 $GOT, expected $WANT;" \
        "remove it (\"$VENV/bin/python\" -m pip uninstall -y onnxruntime) and run this again" >&2
    exit 1
fi
echo "$LIB"
