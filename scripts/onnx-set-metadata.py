#!/usr/bin/env python3
"""Copy a policy file with metadata keys set (ablations only: the network is unchanged).

Usage: onnx-set-metadata.py IN.onnx OUT.onnx KEY=VALUE [KEY=VALUE ...]

For what no `shearguard policy` subcommand sets: e.g. flying a trained network in other loops
(`action_space=guidance-shaker:speed-0.9@150-450`), as the speed-protection ablation of
policies/ops/LEARNING-20.md did. Shipped files are written by `shearguard` from a clean tree,
never by this script. Needs the `onnx` package (the oracles' .venv).
"""
import sys

import onnx


def main(argv):
    if len(argv) < 4 or any("=" not in a for a in argv[3:]):
        sys.exit(__doc__)
    src, dst = argv[1], argv[2]
    kv = dict(a.split("=", 1) for a in argv[3:])
    m = onnx.load(src)
    keep = [p for p in m.metadata_props if p.key not in kv]
    del m.metadata_props[:]
    m.metadata_props.extend(keep)
    for k, v in kv.items():
        e = m.metadata_props.add()
        e.key, e.value = k, v
    onnx.save(m, dst)


if __name__ == "__main__":
    main(sys.argv)
