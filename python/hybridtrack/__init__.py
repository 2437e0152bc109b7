"""hybridtrack: markerless multi-view 3D human motion tracking by fitting a cylinder body model
to the visual hull (Ni, Kassim and Winkler, "A Hybrid Framework for 3D Human Motion Tracking").

The compiled core is private (``hybridtrack._core``); everything public is re-exported here.
"""

from . import _core
from .body import (
    DOF_NAMES,
    JOINT_NAMES,
    PART_NAMES,
    BodyDimensions,
    JointLimits,
    forward_kinematics,
    joint_positions,
)
from .errors import (
    CalibrationError,
    HybridTrackError,
    InputDataError,
    ModelFileError,
    MocapFormatError,
    SequenceError,
)
from .geometry import LikelihoodConfig, NearestPoints, distance_term, log_likelihood, nearest_points, sample_surface
from .refine import RefineConfig, RefineResult, refine


def __getattr__(name):
    # The heavier subsystems (OpenCV, SciPy, matplotlib) load on first use, not on import.
    lazy = {
        "Rig": "cameras", "Camera": "cameras", "Sequence": "sequence", "SilhouetteConfig": "silhouettes",
        "BackgroundModel": "silhouettes", "HullConfig": "hull", "HullPoints": "hull", "visual_hull": "hull",
        "VQPCAPrior": "prior", "load_motion": "mocap", "write_bvh": "mocap", "MocapClip": "mocap",
        "Tracker": "tracker", "TrackerConfig": "tracker", "FilterConfig": "tracker", "Observation": "frames",
        "TrackResult": "frames", "FrameResult": "frames", "Weights": "weights", "track": "pipeline",
        "SynthConfig": "synth", "render_sequence": "synth", "compute_metrics": "evaluate",
        "track_sequence": "api", "run_demo": "api",
    }
    if name in lazy:
        import importlib

        return getattr(importlib.import_module(f".{lazy[name]}", __name__), name)
    raise AttributeError(f"module 'hybridtrack' has no attribute {name!r}")

__version__ = _core.__version__

__all__ = [
    "DOF_NAMES", "JOINT_NAMES", "PART_NAMES", "BodyDimensions", "JointLimits", "forward_kinematics",
    "joint_positions", "CalibrationError", "HybridTrackError", "InputDataError", "ModelFileError",
    "MocapFormatError", "SequenceError", "LikelihoodConfig", "NearestPoints", "distance_term",
    "log_likelihood", "nearest_points", "sample_surface", "RefineConfig", "RefineResult", "refine", "__version__",
    "Rig", "Camera", "Sequence", "SilhouetteConfig", "BackgroundModel", "HullConfig", "HullPoints", "visual_hull",
    "VQPCAPrior", "load_motion", "write_bvh", "MocapClip", "Tracker", "TrackerConfig", "FilterConfig", "Observation",
    "TrackResult", "FrameResult", "Weights", "track",
    "SynthConfig", "render_sequence", "compute_metrics", "track_sequence", "run_demo",
]
