"""Shared fixtures: the repository root and the release CLI the DataFrames are checked against."""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cli_binary() -> pathlib.Path:
    """``$SHEARGUARD_BIN``, else ``$CARGO_TARGET_DIR/release/shearguard``, else
    ``target/release/shearguard``; a missing binary fails the test (tests/run.sh builds it)."""
    if os.environ.get("SHEARGUARD_BIN"):
        return pathlib.Path(os.environ["SHEARGUARD_BIN"])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "release" / "shearguard"


@pytest.fixture(scope="session")
def cli():
    b = cli_binary()
    if not b.is_file():
        pytest.fail(f"no release binary at {b}: run `cargo build --release` first")

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        return subprocess.run([str(b), *args], cwd=ROOT, check=check, capture_output=True,
                              text=True)

    return run


@pytest.fixture(autouse=True)
def _in_root(monkeypatch):
    monkeypatch.chdir(ROOT)
