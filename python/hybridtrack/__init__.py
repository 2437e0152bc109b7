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
from .geometry import LikelihoodConfig, NearestPoints, distance_term, log_likelihood, nearest_points

__version__ = _core.__version__

__all__ = [
    "DOF_NAMES", "JOINT_NAMES", "PART_NAMES", "BodyDimensions", "JointLimits", "forward_kinematics",
    "joint_positions", "CalibrationError", "HybridTrackError", "InputDataError", "ModelFileError",
    "MocapFormatError", "SequenceError", "LikelihoodConfig", "NearestPoints", "distance_term",
    "log_likelihood", "nearest_points", "__version__",
]
