"""Fixtures for the mocap tests: the shared real-data folder, located from the repository root."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _mocap_root() -> Path:
    # tests/mocap/conftest.py -> parents[2] is the repository root, whose parent holds shared/.
    return (Path(__file__).resolve().parents[2] / "../shared/data/mocap").resolve()


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    """``../shared/data/mocap``: fail on CI when it is missing, skip elsewhere."""
    root = _mocap_root()
    if not (root / "walking").is_dir():
        msg = f"real mocap data not found at {root}"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return root
