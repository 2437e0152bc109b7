"""The package's public surface: exports resolve, the stub matches the compiled core."""

import ast
from pathlib import Path

import hybridtrack as ht
from hybridtrack import _core


def test_every_public_name_resolves():
    for name in ht.__all__:
        assert getattr(ht, name) is not None, name


def test_the_stub_lists_exactly_what_the_core_exports():
    stub = Path(ht.__file__).with_name("_core.pyi")
    tree = ast.parse(stub.read_text())
    functions = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    names = {t.id for n in tree.body if isinstance(n, ast.AnnAssign) for t in [n.target] if not t.id.startswith("_")}
    exported = {n for n in dir(_core) if not n.startswith("_")}
    core_functions = {n for n in exported if callable(getattr(_core, n))}
    assert functions == core_functions
    assert names == exported - core_functions
    assert (Path(ht.__file__).parent / "py.typed").exists()
