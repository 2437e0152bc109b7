"""The population skeleton (hybridtrack.population) from the real mocap: deterministic, the
held-out actors left out when asked, and the shipped table what the data gives."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack import _population_table as table
from hybridtrack.errors import InputDataError
from hybridtrack.population import (
    ACTORS, EXCLUDED, HELD_OUT, actor_skeleton, normalised, population_statistics, symmetric,
)

#: Few frames per take keep the test fast (the skeleton is a median over frames: the same to
#: well under a mm for rigid bone chains).
FAST = 120


def test_statistics_are_deterministic_and_leave_out_the_held_out_actors(mocap_dir):
    a = population_statistics(mocap_dir, max_frames=FAST)
    b = population_statistics(mocap_dir, max_frames=FAST)
    assert a == b
    assert not set(a.actors) & (set(HELD_OUT) | set(EXCLUDED))
    assert set(a.actors) == set(ACTORS) - set(HELD_OUT) - set(EXCLUDED)
    # Asking for them brings them in, and changes the mean.
    c = population_statistics(mocap_dir, exclude=(), max_frames=FAST)
    assert set(HELD_OUT) <= set(c.actors) and set(c.per_actor) == set(ACTORS)
    assert not np.allclose(a.mean, c.mean)
    # The mean is the mean of the actors' normalised arrays, each of stature 1.
    np.testing.assert_allclose(np.mean(list(a.per_actor.values()), axis=0), a.mean, atol=1e-12)


def test_the_shipped_table_is_what_the_data_gives(mocap_dir):
    # bench/make_population.py wrote it (every frame up to MAX_FRAMES): the same actors, and
    # the same numbers to the table's precision.
    stats = population_statistics(mocap_dir)
    assert tuple(stats.actors) == tuple(table.ACTORS)
    np.testing.assert_allclose(stats.mean, table.MEAN, atol=1.5e-6)
    assert stats.stature_mm == pytest.approx(table.STATURE_MM, abs=0.06)
    for k, v in table.SD.items():
        assert stats.sd[k] == pytest.approx(v, abs=6e-5)


def test_bandai_namco_sets_share_one_skeleton(mocap_dir):
    # Why "Bandai Namco" is one actor: sets 1 and 2 give the same skeleton.
    one = normalised(symmetric(actor_skeleton(mocap_dir, ACTORS["Bandai Namco"][:1], FAST)))
    two = normalised(symmetric(actor_skeleton(mocap_dir, ACTORS["Bandai Namco"][2:3], FAST)))
    lengths = slice(0, 10)
    np.testing.assert_allclose(one[lengths], two[lengths], atol=2e-3)


def test_bad_actor_lists_get_a_clear_error(mocap_dir):
    with pytest.raises(InputDataError, match="unknown actors"):
        population_statistics(mocap_dir, exclude=("CMU 99",))
    with pytest.raises(InputDataError, match="at least two actors"):
        population_statistics(mocap_dir, actors={"CMU 09": ACTORS["CMU 09"]}, exclude=())
    with pytest.raises(InputDataError, match="not found"):
        population_statistics(mocap_dir, actors={"a": ("walking/nope.amc",), "b": ("walking/nope2.amc",)}, exclude=())


def test_bandai_namco_places_the_pelvis_and_shoulders_elsewhere_than_acclaim(mocap_dir):
    # Why population.EXCLUDED leaves it out: measured, normalised by stature. If the BVH mapping
    # is changed to put its pelvis where the Acclaim root is, this fails and the exclusion must
    # be revisited.
    from hybridtrack.population import factor_coordinates, stature

    def placement(actor):
        b = symmetric(actor_skeleton(mocap_dir, ACTORS[actor], FAST))
        c = factor_coordinates(b)
        return c["hip_height"] / stature(b), c["hip_forward"] / stature(b), np.exp(c["shoulders"])

    acclaim = [placement(a) for a in ACTORS if a != "Bandai Namco"]
    depth, forward, width = placement("Bandai Namco")
    assert all(0.045 < d < 0.07 and 0.015 < f < 0.05 and 0.2 < w < 0.3 for d, f, w in acclaim)
    assert depth < 0.02 and abs(forward) < 0.005 and width < 0.14
