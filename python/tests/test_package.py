"""The package itself: an abi3 extension, stubs that match the module, errors as exceptions."""

from __future__ import annotations

import ast
import pathlib

import shearguard as sg
from shearguard import _shearguard as rs

PKG = pathlib.Path(sg.__file__).parent


def test_extension_is_an_abi3_module():
    assert ".abi3." in pathlib.Path(rs.__file__).name, rs.__file__


def test_stubs_match_the_extension_module():
    stub = PKG / "_shearguard.pyi"
    assert stub.is_file(), "the stubs ship with the package"
    tree = ast.parse(stub.read_text())
    names = set()
    classes = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, ast.ClassDef):
            classes[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    public = {n for n in dir(rs) if not n.startswith("_")} | {"__version__"}
    assert names == public, (names ^ public)
    for cls, members in classes.items():
        inherited = set(dir(BaseException)) if cls == "ShearguardError" else set()
        actual = {m for m in dir(getattr(rs, cls)) if not m.startswith("_")} - inherited
        assert members - {"__init__"} == actual, (cls, members ^ actual)
    assert (PKG / "py.typed").is_file()


def test_rust_errors_are_value_errors_with_the_rust_message():
    assert issubclass(sg.ShearguardError, ValueError)
    assert sg.ShearguardError.__module__ == "shearguard"
    try:
        sg.simulate("no-such-scenario")
    except sg.ShearguardError as e:
        assert "scenario `no-such-scenario` not found" in str(e)
    else:
        raise AssertionError("no error")
