"""Visual hull: points on a rendered sphere and cylinder, outward normals, bad and empty inputs.

The masks are exact: a pixel is the person's when its (distorted) viewing ray hits the shape.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridtrack.cameras import Camera, Rig
from hybridtrack.errors import InputDataError
from hybridtrack.hull import HullConfig, HullPoints, _prepare, visual_hull

SPHERE_C = np.array([100.0, -50.0, 1000.0])
SPHERE_R = 250.0
CYL_C = np.array([0.0, 0.0, 900.0])
CYL_R, CYL_H = 150.0, 1000.0


def _pixel_rays(cam: Camera) -> np.ndarray:
    w, h = cam.size
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return cam.rays(np.stack([u.ravel(), v.ravel()], axis=1))


def sphere_masks(rig: Rig, c=SPHERE_C, r=SPHERE_R) -> dict:
    out = {}
    for cam in rig:
        d = _pixel_rays(cam)
        o = cam.center - c
        b = d @ o
        hit = (b * b - (o @ o - r * r) >= 0) & (b < 0)
        out[cam.name] = hit.reshape(cam.size[1], cam.size[0]).astype(np.uint8) * 255
    return out


def cylinder_masks(rig: Rig, c=CYL_C, r=CYL_R, h=CYL_H) -> dict:
    """A vertical capped cylinder: ray hits the side (|z| <= h/2) or one of the two caps."""
    out = {}
    for cam in rig:
        d = _pixel_rays(cam)
        o = cam.center - c
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2.0 * (o[0] * d[:, 0] + o[1] * d[:, 1])
        disc = b * b - 4.0 * a * (o[0] ** 2 + o[1] ** 2 - r * r)
        sq = np.sqrt(np.maximum(disc, 0.0))
        hit = np.zeros(len(d), bool)
        for t in ((-b - sq) / (2 * a), (-b + sq) / (2 * a)):
            hit |= (disc >= 0) & (t > 0) & (np.abs(o[2] + t * d[:, 2]) <= h / 2)
        for zc in (-h / 2, h / 2):
            t = (zc - o[2]) / d[:, 2]
            hit |= (t > 0) & ((o[0] + t * d[:, 0]) ** 2 + (o[1] + t * d[:, 1]) ** 2 <= r * r)
        out[cam.name] = hit.reshape(cam.size[1], cam.size[0]).astype(np.uint8) * 255
    return out


def _distorted_rig() -> Rig:
    return Rig(tuple(Camera(c.name, c.K, [-0.2, 0.05, 5e-4, -5e-4, 0.0], c.R, c.T, c.size) for c in Rig.default()))


@pytest.fixture(scope="module")
def rig():
    return Rig.default()


@pytest.fixture(scope="module")
def sphere(rig):
    return sphere_masks(rig)


@pytest.fixture(scope="module")
def cylinder(rig):
    return cylinder_masks(rig)


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


@pytest.mark.parametrize("distorted", [False, True], ids=["pinhole", "distorted"])
def test_sphere_points_on_surface_normals_outward(distorted, rig, sphere):
    rig = _distorted_rig() if distorted else rig
    masks = sphere_masks(rig) if distorted else sphere
    n_contour = sum(len(_prepare(c, i, masks[c.name], HullConfig()).samples) for i, c in enumerate(rig))
    hp = visual_hull(masks, rig)
    assert hp.points.shape == hp.normals.shape == (len(hp), 3) and hp.view.shape == (len(hp),)
    assert len(hp) >= 0.85 * n_contour  # nearly every contour ray gives a point
    assert set(hp.view.tolist()) == set(range(7))
    radial = hp.points - SPHERE_C
    dist = np.linalg.norm(radial, axis=1) - SPHERE_R
    # Stated accuracy: median 3 mm, 90% within 6 mm, all within 30 mm (worst at frontier points,
    # where two views' contour generators cross); a pixel is ~5 mm here.
    assert np.median(np.abs(dist)) < 3.0
    assert np.percentile(np.abs(dist), 90) < 6.0
    assert np.abs(dist).max() < 30.0
    np.testing.assert_allclose(np.linalg.norm(hp.normals, axis=1), 1.0, atol=1e-12)
    ang = _angle_deg(hp.normals, radial / np.linalg.norm(radial, axis=1, keepdims=True))
    # Normals: median within 8 degrees of the true outward normal, 90% within 15, none past 35.
    assert np.median(ang) < 8.0
    assert np.percentile(ang, 90) < 15.0
    assert ang.max() < 35.0


def test_cylinder_points_on_surface_normals_outward(rig, cylinder):
    hp = visual_hull(cylinder, rig)
    assert len(hp) > 1000
    p = hp.points - CYL_C
    rad = np.linalg.norm(p[:, :2], axis=1)
    z = np.abs(p[:, 2])
    inside = (rad <= CYL_R) & (z <= CYL_H / 2)
    dist = np.where(inside, np.minimum(CYL_R - rad, CYL_H / 2 - z),
                    np.hypot(np.maximum(rad - CYL_R, 0), np.maximum(z - CYL_H / 2, 0)))
    # Stated: median 3 mm, 90% within 6 mm, 99% within 30 mm (the rims of the caps, where the
    # visual hull of 7 views is wider than the cylinder).
    assert np.median(dist) < 3.0
    assert np.percentile(dist, 90) < 6.0
    assert np.percentile(dist, 99) < 30.0
    # On the side, away from the rims, the normal is horizontal and radial.
    side = z < CYL_H / 2 - 60.0
    assert side.sum() > 500
    radial = np.c_[p[side, :2] / rad[side, None], np.zeros(side.sum())]
    ang = _angle_deg(hp.normals[side], radial)
    assert np.median(ang) < 6.0
    assert np.percentile(ang, 90) < 12.0
    # Near the caps, points above the middle have normals pointing up more than down.
    top = p[:, 2] > CYL_H / 2 - 20.0
    assert top.sum() > 20 and np.mean(hp.normals[top, 2] > -0.1) > 0.95


def test_points_per_view_controls_density(rig, cylinder):
    masks = cylinder
    few = visual_hull(masks, rig, HullConfig(points_per_view=50))
    many = visual_hull(masks, rig, HullConfig(points_per_view=300))
    assert np.bincount(few.view).max() <= 50
    assert np.bincount(many.view).max() <= 300
    assert len(many) > 4 * len(few)


def test_empty_silhouettes_are_left_out_or_give_empty_points(rig, sphere):
    masks = dict(sphere)
    masks["C3"] = np.zeros_like(masks["C3"])
    # One empty view (the person outside that camera, or its segmentation failing) does not
    # carve the hull away: the other six give it, as with min_views = 6.
    one_out = visual_hull(masks, rig)
    assert len(one_out) > 500 and 2 not in set(one_out.view.tolist())
    assert len(visual_hull(masks, rig, HullConfig(min_views=6))) > 500
    # Asking for all seven explicitly, or nobody seen in all but one view: empty, not an error.
    assert len(visual_hull(masks, rig, HullConfig(min_views=7))) == 0
    lone = {n: (m if n == "C1" else np.zeros_like(m)) for n, m in sphere.items()}
    hp = visual_hull(lone, rig)
    assert isinstance(hp, HullPoints) and len(hp) == 0
    assert hp.points.shape == (0, 3) and hp.normals.shape == (0, 3) and hp.view.shape == (0,)


def test_views_without_masks_are_left_out(rig, sphere):
    masks = dict(sphere)
    del masks["C5"]
    hp = visual_hull(masks, rig)
    assert len(hp) > 500 and 4 not in set(hp.view.tolist())


def test_bad_masks_are_errors(rig, sphere):
    masks = dict(sphere)
    with pytest.raises(InputDataError, match="'C9'"):
        visual_hull({**masks, "C9": masks["C1"]}, rig)
    with pytest.raises(InputDataError, match="'C2'.*does not match"):
        visual_hull({**masks, "C2": masks["C2"][:, :-1]}, rig)
    with pytest.raises(InputDataError, match="at least 2"):
        visual_hull({"C1": masks["C1"]}, rig)
    with pytest.raises(InputDataError, match="min_views"):
        HullConfig(min_views=0)
    with pytest.raises(InputDataError, match="min_views"):
        visual_hull(masks, rig, HullConfig(min_views=8))


def test_hole_contours_face_into_the_hole(rig):
    cam = rig[0]
    mask = np.zeros((480, 640), np.uint8)
    yy, xx = np.mgrid[:480, :640]
    rr = np.hypot(xx - 320, yy - 240)
    mask[(rr < 120) & (rr > 50)] = 255
    view = _prepare(cam, 0, mask, HullConfig(boundary_offset_px=0.0))
    r = np.hypot(*(view.samples - [320, 240]).T)
    radial = (view.samples - [320, 240]) / r[:, None]
    dot = np.sum(view.outward * radial, axis=1)
    assert np.all(dot[r > 100] > 0.9)  # outer rim: outwards
    assert np.all(dot[r < 70] < -0.9)  # hole rim: towards the hole's centre


def test_batched_crossings_match_per_view_crossings(rig, cylinder):
    from hybridtrack._reference import hull_crossings as _crossings, hull_crossings_all as _crossings_all

    cfg = HullConfig()
    views = [_prepare(c, i, cylinder[c.name], cfg) for i, c in enumerate(rig)]
    src, targets = views[2], [v for v in views if v is not views[2]]
    d = src.cam.rays(src.samples)
    ray, t, slot, start_inside = _crossings_all(src.cam.center, d, targets)
    for k, v in enumerate(targets):
        r1, t1, s1 = _crossings(src.cam.center, d, v)
        assert s1 == start_inside[k]
        mine = slot == k
        o1, o2 = np.lexsort((t1, r1)), np.lexsort((t[mine], ray[mine]))
        np.testing.assert_array_equal(r1[o1], ray[mine][o2])
        np.testing.assert_allclose(t1[o1], t[mine][o2], rtol=1e-9)
        assert len(r1) > len(d)  # most rays cross each cone twice


def _body_masks(rig: Rig, pose, body):
    """Exact silhouettes of the cylinder body model: each part's projection is convex, so the
    filled convex hull of its densely sampled surface is its silhouette."""
    import cv2

    from hybridtrack.body import PART_NAMES, forward_kinematics

    tf = forward_kinematics(pose, body).transforms
    a = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    masks = {c.name: np.zeros((c.size[1], c.size[0]), np.uint8) for c in rig}
    for part, name in enumerate(PART_NAMES):
        rx = body.radii[part]
        ry = body.torso_radius_y if part == 0 else rx
        sign = 1.0 if name in ("torso", "head") else -1.0
        ring = np.c_[rx * np.cos(a), ry * np.sin(a)]
        local = np.concatenate([np.c_[ring, np.full(len(a), z)] for z in np.linspace(0, body.surface_length(part), 12) * sign])
        world = local @ tf[part, :3, :3].T + tf[part, :3, 3]
        for c in rig:
            uv = np.round(c.project(world) * 16).astype(np.int32)
            cv2.fillConvexPoly(masks[c.name], cv2.convexHull(uv), 255, lineType=cv2.LINE_8, shift=4)
    return masks


def test_body_model_hull_lies_on_the_body(rig):
    from hybridtrack.body import BodyDimensions, rest_pose, standing_height
    from hybridtrack.geometry import nearest_points

    body = BodyDimensions()
    pose = rest_pose(standing_height(body))
    pose[[5, 6, 9, 10, 13, 14, 17, 18]] = [-1.2, 0.5, 0.6, -0.4, 0.3, -0.4, -0.5, 0.3]  # mid-stride
    hp = visual_hull(_body_masks(rig, pose, body), rig)
    assert len(hp) > 1500
    near = nearest_points(pose, hp.points, body)
    d = np.abs(near.distance)
    # Stated: median within 7 mm of the body, 90% within 25 mm (the rest: phantom volumes of the
    # 7-view hull between the limbs, which the tracker's truncated distance treats as outliers).
    assert np.median(d) < 7.0
    assert np.percentile(d, 90) < 25.0
    close = d < 5.0
    ang = _angle_deg(hp.normals[close], near.normals[close])
    assert np.median(ang) < 10.0 and np.percentile(ang, 90) < 30.0
    assert np.mean(near.inside) < 0.02  # the hull contains the body: its points are not inside it


def test_view_clipped_by_its_image_border_does_not_carve(rig, sphere):
    # C1 keeps only the left half of its image: the sphere runs off its right edge.
    full = rig["C1"]
    half_w = 320
    clipped = Camera("C1", full.K, full.dist, full.R, full.T, (half_w, 480))
    rig_c = Rig((clipped,) + tuple(rig.cameras[1:]))
    masks = dict(sphere)
    masks["C1"] = np.ascontiguousarray(sphere["C1"][:, :half_w])
    assert masks["C1"][:, -1].any()
    unseen = lambda hp: full.project(hp.points)[:, 0] > half_w + 5  # noqa: E731  (beyond C1's image)
    hp = visual_hull(masks, rig_c)
    dist = np.abs(np.linalg.norm(hp.points - SPHERE_C, axis=1) - SPHERE_R)
    assert np.percentile(dist, 90) < 6.0 and dist.max() < 30.0
    reference = visual_hull(sphere, rig)
    assert unseen(reference).mean() > 0.15
    assert unseen(hp).mean() > 0.8 * unseen(reference).mean()  # the part C1 cannot see is still there
    c1 = hp.view == 0
    assert c1.sum() > 50 and np.all(full.project(hp.points[c1])[:, 0] < half_w - 1.5)  # no rays from the border
    carved = visual_hull(masks, rig_c, HullConfig(beyond_image="carve"))
    assert unseen(carved).sum() < 0.02 * len(carved)


def test_every_hull_point_projects_inside_every_silhouette(rig, cylinder):
    import cv2

    hp = visual_hull(cylinder, rig, HullConfig(min_neighbours=0, max_interval_mm=1e6))
    assert len(hp) > 1000
    for cam in rig:
        # one pixel of slack: contours are moved half a pixel outwards (boundary_offset_px)
        grown = cv2.dilate(cylinder[cam.name], np.ones((3, 3), np.uint8))
        uv = np.round(cam.project(hp.points)).astype(int)
        inside = grown[np.clip(uv[:, 1], 0, 479), np.clip(uv[:, 0], 0, 639)] > 0
        assert inside.mean() > 0.995, (cam.name, inside.mean())


def test_interval_sweep_agrees_with_dense_sampling_along_rays(rig, cylinder):
    """For each ray, the exact first interval's ends are where dense samples of the ray change
    from outside to inside all the other silhouettes (to the sampling step)."""
    from hybridtrack._reference import hull_crossings_all as _crossings_all, hull_first_intervals as _first_intervals

    cfg = HullConfig()
    views = [_prepare(c, i, cylinder[c.name], cfg) for i, c in enumerate(rig)]
    src = views[4]
    d = src.cam.rays(src.samples)
    ray, t, slot, start_inside = _crossings_all(src.cam.center, d, views[:4] + views[5:])
    t0, t1 = _first_intervals(len(d), ray, t, slot, start_inside, 6)
    step = 2.0
    ts = np.arange(1500.0, 6000.0, step)
    inside_all = np.ones((len(d), len(ts)), bool)
    for v in views[:4] + views[5:]:
        cam = v.cam
        pts = src.cam.center + d[:, None, :] * ts[None, :, None]
        uv = cam.project(pts.reshape(-1, 3)).reshape(len(d), len(ts), 2)
        # the polygon test treats the silhouette as its contour moved out by half a pixel: test
        # the mask with its pixel area (round to the nearest pixel centre)
        u, w = np.round(uv[..., 0]).astype(int), np.round(uv[..., 1]).astype(int)
        ok = (u >= 0) & (u < 640) & (w >= 0) & (w < 480)
        m = np.zeros_like(ok)
        m[ok] = cylinder[cam.name][w[ok], u[ok]] > 0
        inside_all &= m
    any_in = inside_all.any(axis=1)
    first = np.where(any_in, ts[np.argmax(inside_all, axis=1)], np.nan)
    both = any_in & np.isfinite(t0)
    assert both.sum() > 0.8 * len(d)
    # where sampling finds the ray inside, the exact sweep finds an interval starting there
    assert np.mean(np.abs(first[both] - t0[both]) <= 2 * step + 6.0) > 0.97
    # and the exact sweep finds (almost) no interval where sampling sees none
    assert np.mean(np.isfinite(t0) & ~any_in) < 0.02


# --- The Rust kernel (the default backend) against the NumPy path ---------------------------------

def _kernel_parity(masks: dict, rig: Rig, cfg: HullConfig, need: int | None = None) -> int:
    """Per source view, the Rust intervals equal the NumPy ones (same rays with an interval, ends
    to 1e-6 mm), with the targets visual_hull builds (clipped views' image frames included).
    Returns the number of rays with an interval."""
    from hybridtrack._reference import hull_crossings_all as _crossings_all, hull_first_intervals as _first_intervals
    from hybridtrack.hull import _first_intervals_rust

    views = [v for v in (_prepare(c, i, masks[c.name], cfg) for i, c in enumerate(rig)) if v is not None]
    need = len(views) - 1 if need is None else need
    found = 0
    for vi in views:
        others = [vj for vj in views if vj is not vi]
        targets = others + [vj.frame for vj in others if vj.frame is not None]
        d = vi.cam.rays(vi.samples)
        ray, t, slot, start_inside = _crossings_all(vi.cam.center, d, targets)
        a0, a1 = _first_intervals(len(d), ray, t, slot, start_inside, need)
        b0, b1 = _first_intervals_rust(vi.cam.center, d, targets, need)
        np.testing.assert_array_equal(np.isnan(a0), np.isnan(b0))
        np.testing.assert_array_equal(np.isnan(a1), np.isnan(b1))
        np.testing.assert_allclose(b0, a0, rtol=0, atol=1e-6)
        np.testing.assert_allclose(b1, a1, rtol=0, atol=1e-6)
        found += int(np.isfinite(a0).sum())
    return found


def _backends_agree(masks: dict, rig: Rig, cfg: HullConfig = HullConfig()) -> HullPoints:
    from dataclasses import replace

    ref = visual_hull(masks, rig, replace(cfg, backend="numpy"))
    hp = visual_hull(masks, rig, replace(cfg, backend="rust"))
    assert len(hp) == len(ref)
    np.testing.assert_allclose(hp.points, ref.points, rtol=0, atol=1e-6)
    np.testing.assert_allclose(hp.normals, ref.normals, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(hp.view, ref.view)
    np.testing.assert_allclose(hp.interval_mm, ref.interval_mm, rtol=0, atol=1e-6)
    return hp


def _mid_stride():
    from hybridtrack.body import BodyDimensions, rest_pose, standing_height

    body = BodyDimensions()
    pose = rest_pose(standing_height(body))
    pose[[5, 6, 9, 10, 13, 14, 17, 18]] = [-1.2, 0.5, 0.6, -0.4, 0.3, -0.4, -0.5, 0.3]
    return pose, body


def test_rust_is_the_default_backend_and_bad_backends_are_errors():
    assert HullConfig().backend == "rust"
    with pytest.raises(InputDataError, match="backend"):
        HullConfig(backend="cuda")


@pytest.mark.parametrize("scene", ["sphere", "cylinder", "body", "clipped"])
def test_rust_kernel_matches_numpy(scene, rig, sphere, cylinder):
    if scene == "sphere":
        masks, r = sphere, rig
    elif scene == "cylinder":
        masks, r = cylinder, rig
    elif scene == "body":
        masks, r = _body_masks(rig, *_mid_stride()), rig
    else:  # C1 sees only the left half of its image: its image frame is a complement polygon
        full = rig["C1"]
        r = Rig((Camera("C1", full.K, full.dist, full.R, full.T, (320, 480)),) + tuple(rig.cameras[1:]))
        masks = {**sphere, "C1": np.ascontiguousarray(sphere["C1"][:, :320])}
    n_rays = _kernel_parity(masks, r, HullConfig())
    assert n_rays > 1000
    assert len(_backends_agree(masks, r)) > 1000
    if scene in ("body", "clipped"):
        _backends_agree(masks, r, HullConfig(min_views=5, beyond_image="carve", points_per_view=120))
        assert _kernel_parity(masks, r, HullConfig(), need=4) > n_rays  # fewer views required: more rays pass


def test_rust_kernel_matches_numpy_on_random_poses():
    from hypothesis import given
    from hypothesis import strategies as st

    rig = Rig.default()
    pose0, body = _mid_stride()
    angle = st.floats(-0.8, 0.8)

    @given(tx=st.floats(-1400.0, 1400.0), ty=st.floats(-1400.0, 1400.0), heading=st.floats(-np.pi, np.pi),
           joints=st.lists(angle, min_size=8, max_size=8), min_views=st.sampled_from([None, 5]))
    def check(tx, ty, heading, joints, min_views):
        pose = pose0.copy()
        pose[[0, 1, 5]] = [tx, ty, heading]
        pose[[6, 7, 10, 11, 14, 16, 18, 20]] = joints
        masks = _body_masks(rig, pose, body)
        cfg = HullConfig(min_views=min_views, points_per_view=150)
        hp = _backends_agree(masks, rig, cfg)
        assert len(hp) > 100

    check()


def test_the_core_rejects_malformed_polygons_with_input_errors():
    """hull_intervals bypassing hull.py: bad offsets, a successor in another view, bad shapes."""
    from hybridtrack import _core
    from hybridtrack.errors import InputDataError

    sq = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    rot = np.stack([np.eye(3)] * 2)
    tr = np.zeros((2, 3))
    verts = np.concatenate([sq, sq])
    nxt = np.array([1, 2, 3, 0, 5, 6, 7, 4], dtype=np.int64)
    off = np.array([0, 4, 8], dtype=np.int64)
    comp = np.array([False, False])
    origin, dirs = np.array([-500.0, 0.0, 1500.0]), np.array([[1.0, 0.0, 0.0]])
    t0, t1 = _core.hull_intervals(origin, dirs, rot, tr, verts, nxt, off, comp, 2)
    np.testing.assert_allclose([t0[0], t1[0]], [350.0, 650.0], atol=1e-9)
    bad = [
        dict(offsets=np.array([0, 4, 7], dtype=np.int64)),
        dict(next=np.array([1, 2, 3, 4, 5, 6, 7, 4], dtype=np.int64)),
        dict(rotations=rot[:1]),
        dict(complement=comp[:1]),
        dict(origin=np.zeros(2)),
    ]
    for b in bad:
        args = dict(origin=origin, directions=dirs, rotations=rot, translations=tr, vertices=verts, next=nxt,
                    offsets=off, complement=comp, need=2)
        args.update(b)
        with pytest.raises(InputDataError):
            _core.hull_intervals(**args)


def test_isolation_rule_in_the_core_matches_the_kd_tree():
    """_core.hull_dense (the default backend's isolation rule) against cKDTree's k-th neighbour
    within the radius: clusters, scattered points, duplicates, pairs exactly one radius apart."""
    from scipy.spatial import cKDTree

    from hybridtrack import _core

    rng = np.random.default_rng(11)
    centres = rng.uniform(-1000, 1000, size=(12, 3))
    pts = np.concatenate([c + rng.normal(0, 40, size=(60, 3)) for c in centres] + [rng.uniform(-1500, 1500, size=(300, 3))])
    pts = np.concatenate([pts, pts[:5], [[0.0, 0.0, 5000.0], [60.0, 0.0, 5000.0], [0.0, 60.0, 5000.0]]])
    for radius in (25.0, 60.0, 150.0):
        for k in (1, 2, 3, 6):
            ref = np.isfinite(cKDTree(pts).query(pts, k=k, distance_upper_bound=radius)[0].reshape(len(pts), -1)[:, -1])
            got = _core.hull_dense(pts, radius, k)
            assert got.dtype == bool and got.shape == (len(pts),)
            np.testing.assert_array_equal(got, ref)
            assert 0 < got.sum() < len(pts) or k == 1
    assert not _core.hull_dense(pts, 60.0, 2)[-3:].any()  # exactly 60 mm apart is not within 60 mm
    with pytest.raises(InputDataError, match="not finite"):
        _core.hull_dense(np.array([[0.0, np.nan, 0.0]]), 60.0, 3)
    with pytest.raises(InputDataError, match="radius"):
        _core.hull_dense(pts, 0.0, 3)
    with pytest.raises(InputDataError):
        _core.hull_dense(pts[:, :2].copy(), 60.0, 3)


@pytest.mark.parametrize("cfg", [HullConfig(), HullConfig(points_per_view=5000, tangent_step_px=7, boundary_offset_px=1.25),
                                 HullConfig(boundary_offset_px=0.0, polygon_tolerance_px=0.0)])
def test_contour_sampling_in_the_core_is_numpys_bit_for_bit(rig, sphere, cylinder, cfg):
    """_prepare's samples, tangent ends, outward directions and offset polygons, backend "rust"
    (_core.hull_contour_samples / hull_offset_polygons) against "numpy": equal, not close; on
    masks with holes, several contours and a silhouette cut by the image border."""
    from dataclasses import replace

    holed = cylinder["C2"].copy()
    holed[200:230, 300:330] = 0                    # a hole: a contour with the other sign
    holed[10:40, 10:60] = 255                      # a second blob
    cols = np.flatnonzero(sphere["C1"].any(axis=0))
    clipped = np.ascontiguousarray(sphere["C1"][:, (cols[0] + cols[-1]) // 2:])   # cut by the left border
    body = _body_masks(rig, *_mid_stride())["C3"]
    for mask in (sphere["C1"], holed, clipped, body):
        ref = _prepare(rig["C1"], 0, mask, replace(cfg, backend="numpy"))
        got = _prepare(rig["C1"], 0, mask, replace(cfg, backend="rust"))
        assert len(got.samples) > 20
        for field in ("samples", "outward", "before", "after", "W", "nxt", "edge_normals"):
            np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), err_msg=field)
        assert (got.frame is None) == (ref.frame is None)
    assert _prepare(rig["C1"], 0, clipped, cfg).frame is not None


def test_the_core_rejects_malformed_contours():
    from hybridtrack import _core

    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(InputDataError, match="add up"):
        _core.hull_contour_samples(pts, np.array([3], dtype=np.int64), np.array([1.0]), 4, 1, 0.5, 10, 10)
    with pytest.raises(InputDataError, match="signs"):
        _core.hull_offset_polygons(pts, np.array([4], dtype=np.int64), np.array([1.0, -1.0]), 0.5)
    with pytest.raises(InputDataError, match="negative"):
        _core.hull_offset_polygons(pts, np.array([-4], dtype=np.int64), np.array([1.0]), 0.5)
    with pytest.raises(InputDataError):
        _core.hull_contour_samples(pts[:, :1].copy(), np.array([4], dtype=np.int64), np.array([1.0]), 4, 1, 0.5, 10, 10)


def test_the_crossings_on_any_thread_count_and_prepared_views_give_the_same_bits(rig, sphere):
    """HullConfig.threads (the core's workers over the target views) and each view's rays and
    normals made in prepare_view (a front end's camera threads) leave the points bit for bit."""
    from dataclasses import replace

    from hybridtrack.hull import prepare_view

    full = rig["C1"]
    clipped = Rig((Camera("C1", full.K, full.dist, full.R, full.T, (320, 480)),) + tuple(rig.cameras[1:]))
    scenes = [(_body_masks(rig, *_mid_stride()), rig),
              ({**sphere, "C1": np.ascontiguousarray(sphere["C1"][:, :320])}, clipped)]
    for masks, r in scenes:
        cfg = HullConfig()
        ref = visual_hull(masks, r, cfg)
        assert len(ref) > 500
        prepared = {n: prepare_view(n, m, r, cfg) for n, m in masks.items()}
        for threads in (0, 2, 3):
            for prep in (None, prepared):
                got = visual_hull(masks, r, replace(cfg, threads=threads), prepared=prep)
                for a in ("points", "normals", "view", "interval_mm"):
                    np.testing.assert_array_equal(getattr(got, a), getattr(ref, a))
    for bad in (-1, 1.5, True, 300):
        with pytest.raises(InputDataError, match="threads"):
            HullConfig(threads=bad)


def test_all_source_views_in_one_core_call_give_each_views_own_bits(rig, sphere):
    """_core.hull_intervals_many (visual_hull's call) against hull_intervals one source view at a
    time, bit for bit, for 1 and 2 threads; its own malformed inputs are input errors."""
    from hybridtrack import _core
    from hybridtrack.hull import _first_intervals_many, _first_intervals_rust

    full = rig["C1"]
    clipped = Rig((Camera("C1", full.K, full.dist, full.R, full.T, (320, 480)),) + tuple(rig.cameras[1:]))
    for masks, r in ((_body_masks(rig, *_mid_stride()), rig),
                     ({**sphere, "C1": np.ascontiguousarray(sphere["C1"][:, :320])}, clipped)):
        views = [v for v in (_prepare(c, i, masks[c.name], HullConfig()) for i, c in enumerate(r)) if v is not None]
        cones = views + [v.frame for v in views if v.frame is not None]
        targets = [[j for j, c in enumerate(cones) if c is not vi and c is not vi.frame] for vi in views]
        assert any(v.frame is not None for v in views) == (r is clipped)
        for threads in (1, 2):
            t0, t1 = _first_intervals_many(views, cones, targets, len(views) - 1, threads)
            for vi, tg, a0, a1 in zip(views, targets, t0, t1):
                b0, b1 = _first_intervals_rust(vi.cam.center, vi.rays, [cones[j] for j in tg], len(views) - 1)
                assert np.isfinite(b0).sum() > 50
                np.testing.assert_array_equal(a0, b0)
                np.testing.assert_array_equal(a1, b1)
    sq = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    good = dict(origins=np.array([[-500.0, 0.0, 1500.0]] * 2), directions=np.array([[1.0, 0.0, 0.0]] * 3),
                ray_offsets=np.array([0, 1, 3]), targets=np.array([0, 1, 1]), target_offsets=np.array([0, 2, 3]),
                rotations=np.stack([np.eye(3)] * 2), translations=np.zeros((2, 3)), vertices=np.concatenate([sq, sq]),
                next=np.array([1, 2, 3, 0, 5, 6, 7, 4]), offsets=np.array([0, 4, 8]), complement=np.array([False, False]),
                need=1)
    t0, t1 = _core.hull_intervals_many(**good)
    np.testing.assert_allclose(np.c_[t0, t1], [[350.0, 650.0]] * 3, atol=1e-9)
    for bad in (dict(ray_offsets=np.array([0, 2, 2])), dict(ray_offsets=np.array([0, 1])), dict(targets=np.array([0, 1, 2])),
                dict(target_offsets=np.array([0, 3, 2])), dict(directions=np.array([[1.0, 0.0, np.nan]] * 3))):
        with pytest.raises(InputDataError):
            _core.hull_intervals_many(**{**good, **bad})
