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


PACKAGE = Path(ht.__file__).parent


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name (``hybridtrack.mocap`` for its ``__init__``)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ("hybridtrack",) + path.relative_to(PACKAGE).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports anywhere in its text, function-level imports
    included (a lazy import that goes upward is a cycle all the same). Importing ``a.b.c`` from
    outside ``a.b`` also runs ``a.b``'s ``__init__``; the root package's is left out, since
    every submodule runs it."""
    modules = _modules()
    known = set(modules) | {"hybridtrack._core"}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = package.split(".")
                base = base[: len(base) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                subs = {f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known}
                # ``from . import _core`` imports the submodule; ``from .x import f`` the module x.
                targets |= subs if node.module is None and len(subs) == len(node.names) else subs | {mod}
        edges = set()
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if not t.startswith("hybridtrack"):
                continue
            edges.add(t)
            # The packages above the target that the importer is not itself inside.
            parent = t.rpartition(".")[0]
            while parent.count(".") >= 1 and not name.startswith(parent):
                edges.add(parent)
                parent = parent.rpartition(".")[0]
        graph[name] = edges - {name}
    return graph


def test_the_import_graph_has_no_cycle():
    graph = _import_graph()
    assert "hybridtrack.frames" in graph["hybridtrack.pipeline"]  # the parser sees imports
    assert "hybridtrack.sequence" in graph["hybridtrack.api"]     # function-level ones too
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(n):] + [n]))
            if n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_the_filter_sits_below_the_pipeline():
    """The value types and the filter never reach up to the files (pipeline, api, cli)."""
    graph = _import_graph()

    def reach(m, seen=None):
        seen = set() if seen is None else seen
        for n in graph.get(m, ()):
            if n not in seen:
                seen.add(n)
                reach(n, seen)
        return seen

    upper = {"hybridtrack.pipeline", "hybridtrack.api", "hybridtrack.cli", "hybridtrack.sequence"}
    for low in ("frames", "weights", "model", "proposals", "tracker", "prior", "init"):
        assert not reach(f"hybridtrack.{low}") & upper, low


def test_the_filter_modules_import_alone_in_a_fresh_interpreter():
    """Each of the filter's modules, first in a new interpreter (the graph test above covers the
    rest of the package without the cost of a process per module)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PACKAGE.parent), os.environ.get("PYTHONPATH", "")]))
    names = [f"hybridtrack.{m}" for m in ("frames", "weights", "model", "proposals", "tracker", "pipeline", "api")]
    failed = {}
    # A few at a time: the machine may have two cores.
    for i in range(0, len(names), 4):
        procs = {n: subprocess.Popen([sys.executable, "-W", "error", "-c", f"import {n}"], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for n in names[i:i + 4]}
        for n, p in procs.items():
            err = p.communicate()[1].decode()
            if p.returncode != 0:
                failed[n] = err[-400:]
    assert not failed, failed
