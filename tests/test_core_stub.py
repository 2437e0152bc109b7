"""The stub ``_core.pyi`` against the compiled core, signatures included (mypy's stubtest;
.ci/run runs the same check on the installed package)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import hybridtrack


def test_the_stub_matches_the_compiled_core_signature_by_signature(tmp_path):
    pytest.importorskip("mypy.stubtest")
    # stubtest imports hybridtrack._core itself: give it the package this test imported.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(hybridtrack.__file__).parents[1]), os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "hybridtrack._core"], cwd=tmp_path,
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
