"""The body estimate on a sparse rig's loose hull (issue 11): four views leave ghost volume that
no camera carves away, and the body must not come out fatter than on seven."""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.body import BodyDimensions
from hybridtrack.calibrate import CalibrateConfig, estimate_body
from hybridtrack.cameras import Rig
from hybridtrack.hull import HullConfig, visual_hull
from hybridtrack.mocap import MocapClip
from hybridtrack.synth import Renderer, SynthConfig, body_scale

from test_synth import walk_poses

STUDIO = {"radius": (5000.0, 6500.0), "fill": 0.4}


@pytest.fixture(scope="module")
def hulls():
    """Six frames of a walk over two seconds, rendered by the synth renderer (its surface is not
    the tracker's model) and carved from the true masks of 7 and of 4 cameras."""
    poses = walk_poses(120)[::20]
    clip = MocapClip.from_poses(poses, BodyDimensions(), 60.0, name="views")
    out = {}
    for n in (7, 4):
        rig = Rig.default(n, (640, 480), **STUDIO)
        renderer = Renderer(rig, SynthConfig(noise="none", seed=0), scale=body_scale(clip.joints))
        obs = []
        for t in range(clip.n_frames):
            frame = renderer.render_frame(clip.joints[t], {k: v[t] for k, v in clip.extras.items()}, t)
            hull = visual_hull(frame.masks, rig, HullConfig(points_per_view=150))
            obs.append((hull.points, hull.normals))
        out[n] = obs
    return poses, out


def test_four_views_do_not_inflate_the_girth(hulls):
    poses, obs = hulls
    girth = {}
    for name, config in (("contact", CalibrateConfig()), ("d", CalibrateConfig(contact_quantile=None))):
        for n in (7, 4):
            est = estimate_body(obs[n], poses, BodyDimensions(), config=config)
            print(name, n, est.message)
            assert est.accepted
            girth[name, n] = est.factors["girth"]
    print(girth)
    # D alone makes the four-view body fatter than the seven-view one (the test can fail) ...
    assert girth["d", 4] > 1.15 * girth["d", 7]
    # ... the contact points do not, and the girth stays near the renderer's (the reference's).
    assert girth["contact", 4] < 1.12 * girth["contact", 7]
    assert girth["contact", 4] < girth["d", 4]


@pytest.mark.parametrize("kwargs", [{"contact_quantile": 0.0}, {"contact_quantile": 1.5}, {"accept_on": "girth"}])
def test_bad_settings_get_a_clear_error(kwargs):
    from hybridtrack.errors import InputDataError

    with pytest.raises(InputDataError, match="CalibrateConfig"):
        CalibrateConfig(**kwargs)


def test_the_contact_girth_of_a_tight_hull_is_the_bodys(hulls):
    """On the model's own surface (a hull with no ghost volume) the contact points are the
    surface: the girth stays what D found, within a few per cent."""
    from hybridtrack.geometry import sample_surface

    poses, _ = hulls
    body = BodyDimensions()
    obs = []
    for t, x in enumerate(poses):
        s = sample_surface(x, 1200, body, rng=np.random.default_rng([7, t]))
        obs.append((s.points, s.normals))
    est = estimate_body(obs, poses, body)
    assert est.accepted
    assert est.contact == pytest.approx(1.0, abs=0.04)
    assert est.factors["girth"] == pytest.approx(1.0, abs=0.05)
