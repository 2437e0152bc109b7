"""The hybrid filter's choice among its particles by the masks (``mask_refine.choose_by_masks``,
``MaskChoiceConfig``, ``TrackerConfig.mask_choice``): where the hull's D cannot tell poses apart
(ghost volume with few cameras), the projected model's IoU against the masks picks."""

import numpy as np
import pytest

from hybridtrack.body import JOINT_NAMES, BodyDimensions, JointLimits, forward_kinematics
from hybridtrack.cameras import Camera, Rig
from hybridtrack.errors import InputDataError
from hybridtrack.mask_refine import FrameMasks, MaskChoiceConfig, choose_by_masks
from hybridtrack.overlay import model_silhouette

#: test_three_camera_walk_the_masks_choose_better: measured 28.3 -> 26.1 mm (worst 46.8 -> 43.1).
MARGIN_MM = 1.5


def _rig(n=3):
    K = [[300.0, 0, 120], [0, 300.0, 160], [0, 0, 1]]
    cams = []
    for k in range(n):
        a = 2 * np.pi * k / n
        cams.append(Camera.look_at(f"c{k}", (4000.0 * np.sin(a), -4000.0 * np.cos(a), 1100.0), (0.0, 0.0, 900.0), K,
                                   size=(240, 320)))
    return Rig(tuple(cams))


def _truth():
    x = np.zeros(25)
    x[2] = 950.0
    x[6] = -1.2   # the right arm raised forward
    return x


def _masks(rig, pose, body):
    return FrameMasks(rig, {c.name: model_silhouette(pose, c, body, 1.0) for c in rig}, {c.name: 1.0 for c in rig})


def _particles():
    truth = _truth()
    wrong = truth.copy()
    wrong[6], wrong[10] = 0.0, -1.2     # the other arm raised: a pose the masks do not show
    near = truth.copy()
    near[7] = 0.25
    return np.stack([wrong, truth, near])


def test_the_masks_pick_among_equal_d():
    rig, body = _rig(), BodyDimensions()
    fm = _masks(rig, _truth(), body)
    X = _particles()
    d = np.array([500.0, 520.0, 510.0])   # the wrong pose fits the hull best, the truth within 10 %
    x, k, info = choose_by_masks(X, d, fm, body, MaskChoiceConfig(tolerance=0.1))
    assert k == 1 and np.array_equal(x, X[1])
    assert info["candidates"] == 3 and info["iou"][1] > 0.97 > info["iou"][0]
    # Outside the tolerance D decides: with 0.03 only the wrong pose and the near one are candidates.
    _, k, info = choose_by_masks(X, d, fm, body, MaskChoiceConfig(tolerance=0.03))
    assert k == 2 and info["candidates"] == 2
    _, k, _ = choose_by_masks(X, d, fm, body, MaskChoiceConfig(tolerance=0.0))
    assert k == 0


def test_refined_choice_reaches_the_masks():
    rig, body = _rig(), BodyDimensions()
    fm = _masks(rig, _truth(), body)
    X = _particles()[[0, 2]]
    x, k, info = choose_by_masks(X, np.array([500.0, 510.0]), fm, body, MaskChoiceConfig(refine=1), JointLimits())
    assert k == -1 and info["iou_after"] > info["iou"].max()
    wrist = JOINT_NAMES.index("r_wrist")
    got, want = (forward_kinematics(p, body).joints[wrist] for p in (x, _truth()))
    assert info["iou_after"] > 0.9 and np.linalg.norm(got - want) < 25.0   # the start: 50 mm off


def test_when_it_applies_and_bad_settings():
    body = BodyDimensions()
    three, seven = _masks(_rig(3), _truth(), body), _masks(_rig(7), _truth(), body)
    auto = MaskChoiceConfig()
    assert auto.applies(three) and not auto.applies(seven)
    assert MaskChoiceConfig(mode="on").applies(seven) and not MaskChoiceConfig(mode="off").applies(three)
    assert auto.refines(three) and not MaskChoiceConfig(each_frame=False).refines(three)
    for bad in ({"mode": "always"}, {"tolerance": -0.1}, {"refine": -1}, {"max_views": 0}):
        with pytest.raises(InputDataError, match="MaskChoiceConfig"):
            MaskChoiceConfig(**bad)


class _Stub:
    """A stand-in for the motion prior (nothing is sampled here)."""


def test_the_tracker_takes_the_masks_choice_with_its_d():
    from hybridtrack.tracker import Tracker, TrackerConfig

    rig, body = _rig(), BodyDimensions()
    tracker = Tracker(TrackerConfig(), prior=_Stub(), body=body)
    tracker.particles = _particles()
    d = np.array([500.0, 520.0, 510.0])
    est, d_est = tracker._choose_by_masks(tracker.particles[0], 500.0, d, None, _masks(rig, _truth(), body))
    np.testing.assert_array_equal(est, tracker.particles[1])
    assert d_est == 520.0


def test_three_camera_walk_the_masks_choose_better():
    """The 3-camera walk of test_tracker_robust (30 Hz, 320 x 240, procedural, its true masks),
    hybrid with and without the masks given (MaskChoiceConfig's defaults: on with 3 views).
    Measured: 28.3 mm mean joint error without, 26.1 with (worst frame 46.8 / 43.1); held to
    MARGIN_MM (1.5 mm) better."""
    from hybridtrack.api import make_tracker
    from hybridtrack.cameras import Rig
    from hybridtrack.frames import Observation
    from hybridtrack.hull import HullConfig, visual_hull
    from hybridtrack.mocap import procedural
    from hybridtrack.pipeline import track
    from hybridtrack.prior import VQPCAPrior
    from hybridtrack.synth import Renderer, SynthConfig, body_scale

    body, size, n = BodyDimensions(), (320, 240), 20
    train = procedural.generate("walk", 200, fps=30.0, seed=21, body=body)
    test = procedural.generate("walk", n, fps=30.0, seed=22, body=body)
    prior = VQPCAPrior(n_regions=12, n_dims=3, random_state=0).fit(train.poses)
    prior.body = body
    rig = Rig.default(3, size)
    renderer = Renderer(rig, SynthConfig(noise="none", seed=0, size=size), scale=body_scale(test.joints))
    obs, fms = [], []
    for t in range(n):
        masks = renderer.render_frame(test.joints[t], {k: v[t] for k, v in test.extras.items()}, t).masks
        hull = visual_hull(masks, rig, HullConfig(points_per_view=150))
        obs.append(Observation(hull.points, hull.normals))
        fms.append(FrameMasks(rig, {k: m.astype(np.uint8) for k, m in masks.items()}))
    err = {}
    for label, source in (("without", None), ("with", lambda k: fms[k])):
        tracker = make_tracker(prior, "hybrid", threads=2, seed=0)
        result, _ = track(list(enumerate(obs)), tracker, masks=source)
        err[label] = np.linalg.norm(result.joints - test.joints, axis=2).mean(axis=1)
    print(f"3-camera walk: hybrid {err['without'].mean():.1f} mm without the masks, {err['with'].mean():.1f} with "
          f"(worst {err['without'].max():.1f} / {err['with'].max():.1f})")
    assert err["without"].mean() - err["with"].mean() >= MARGIN_MM
