"""Synthetic multi-view sequences with ground truth: a renderer driven by motion capture.

No real multi-view data set ships with the project, so this module turns a :class:`MocapClip`
into a sequence folder like the ones the tracker reads (EasyMocap / ZJU-MoCap layout)::

    SEQ/intri.yml, SEQ/extri.yml        the rig (metres inside the files)
    SEQ/images/<cam>/000000.jpg ...     one image per frame and camera
    SEQ/background/<cam>/000000.jpg ... frames of the empty scene, same sensor noise
    SEQ/masks/<cam>/000000.png ...      optional: the renderer's true silhouettes
    SEQ/ground_truth.npz                joints (T, 15, 3) mm, joint_names, fps, frames, poses (T, 25) when known
    SEQ/synth.json                      the SynthConfig, the noise profile, the clip, the seed

The body surface is deliberately **not** the tracker's cylinder model: it is built around the
clip's 15 joints (plus hand and toe landmarks) from rounded, tapered limbs ("round cones", the
convex hull of two spheres), a torso of three ellipsoids (hips, waist, chest) with shoulder caps,
a neck, a head ellipsoid, hands and feet; :mod:`hybridtrack.synth.builds` changes its build
(slim, heavy, tall, a child, a skirt, ...: skeleton and surface). Each primitive is ray-cast analytically inside its
projected bounding box, vectorised with NumPy, and a z-buffer keeps the nearest hit.

Frames: world millimetres, z up; a camera maps ``X_cam = R X_world + T``; images are rendered in
RGB and written as BGR (OpenCV's order).
"""

from .builds import BUILDS, Build, apply_build, build_clip, resolve_build, stature
from .config import NOISE_LEVELS, NoiseProfile, SynthConfig
from .figure import body_primitives, body_scale
from .primitives import MATERIAL_NAMES, Ellipsoid, Primitive, RoundCone
from .raycast import RayHits, intersect, intersect_ellipsoid, intersect_round_cone, intersect_sphere
from .renderer import RenderedFrame, Renderer
from .writer import center_clip, render_sequence, resample_clip

__all__ = [
    "NoiseProfile", "NOISE_LEVELS", "SynthConfig", "RoundCone", "Ellipsoid", "Primitive", "MATERIAL_NAMES", "RayHits",
    "RenderedFrame", "Renderer", "body_primitives", "body_scale", "intersect", "intersect_ellipsoid",
    "intersect_round_cone", "intersect_sphere", "center_clip", "render_sequence", "resample_clip",
    "Build", "BUILDS", "resolve_build", "stature", "apply_build", "build_clip",
]
