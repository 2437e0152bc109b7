"""Every reader, fed mutated real files, gives the project's own error or a correct result.

A few hundred inputs of ``bench/fuzz.py``'s harness (20 per target, Hypothesis derandomised:
the same inputs every run); the bench runs many more (``python bench/fuzz.py``). Each input has
a time limit, so a hang fails the test instead of stalling the suite.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from hybridtrack.errors import HybridTrackError

_spec = importlib.util.spec_from_file_location("hybridtrack_bench_fuzz", Path(__file__).resolve().parents[1] / "bench" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = fuzz   # dataclasses look their module up there
_spec.loader.exec_module(fuzz)

PER_TARGET = 20
NAMES = ["bvh", "bvh-written", "asf", "asf-hdm05", "amc", "easymocap-yml", "pose2sim-toml", "model-npz", "model-as-text", "body-json",
         "ground-truth-npz", "track-npz", "evaluate-track-npz", "summary-json", "frames-jsonl", "trc", "rust-fk", "rust-nearest",
         "rust-distance", "rust-refine", "core-fk", "core-nearest", "core-distance", "core-refine", "core-hull"]


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    work = tmp_path_factory.mktemp("fuzz")
    seeds = fuzz.Seeds(work)
    return work, seeds, {t.name: t for t in fuzz.targets(seeds)}


def test_every_target_is_listed(harness):
    assert sorted(harness[2]) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_reader_gives_own_error_or_correct_result(harness, name):
    work, seeds, targets = harness
    target = targets[name]
    if target.needs_mocap and not seeds.have_mocap:
        msg = f"real mocap data not found at {fuzz.MOCAP}"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    fuzz.check_seed(target, work)        # the seed itself reads: the errors below are the mutations'
    outcome = fuzz.Outcome()
    fuzz.fuzz(target, PER_TARGET, work, outcome, limit=5.0)
    assert outcome.total >= PER_TARGET // 2          # Hypothesis may merge a few duplicates
    assert outcome.bad() == 0, fuzz.report(outcome)


def test_harness_catches_what_it_must(harness, tmp_path):
    """The oracle itself: a foreign exception, a wrong result, a hang and an unnamed file are
    findings; the project's error naming the file is not."""
    work = harness[0]

    def write(d, ops):
        p = d / "x.txt"
        p.write_text("x")
        return p

    def outcome_of(read, check=lambda r: None):
        return fuzz.run_one(fuzz.Target("t", None, write, read, check), work, [], 0.5)[0]

    def hang(p):
        while True:
            pass

    def named(p):
        raise HybridTrackError(f"{p}: bad")

    assert outcome_of(lambda p: 1) == "ok"
    assert outcome_of(named) == "error"
    assert outcome_of(lambda p: (_ for _ in ()).throw(HybridTrackError("bad"))) == "unnamed"
    assert outcome_of(lambda p: {}["k"]) == "crash"
    assert outcome_of(lambda p: np.float64(1e308) * 10) == "crash"   # a RuntimeWarning is a finding too
    assert outcome_of(lambda p: np.nan, lambda r: fuzz._finite(r)) == "wrong"
    assert outcome_of(hang) == "timeout"

    def leaky(p):   # np.load of a path leaves the file open when the archive is damaged
        p.write_bytes(b"PK\x03\x04 damaged")
        try:
            np.load(p, allow_pickle=False)
        except Exception as exc:
            raise HybridTrackError(f"{p}: damaged") from exc

    assert outcome_of(leaky) == "leak"


def test_mutations_do_mutate():
    data = b"Frames: 6\nFrame Time: 0.033\n1.0 2.0 3.0\n"
    assert fuzz.apply_text_ops(data, [("truncate", 0.5)]) == data[:len(data) // 2]
    assert b"nan" in fuzz.apply_text_ops(data, [("number", 0.0, "nan")])
    assert fuzz.apply_text_ops(data, [("encode", "utf-16")]).startswith(b"\xff\xfe")
    assert fuzz.apply_text_ops(data, [("empty",)]) == b""
    a = fuzz.mutate_array(np.ones((3, 2)), "nan")
    assert np.isnan(a).sum() == 1 and fuzz.mutate_array(np.ones((3, 2)), "object").dtype == object
