"""The one error hierarchy of hybridtrack.

Every error the library raises on bad input is a :class:`HybridTrackError`; the subclasses that
concern values are also :class:`ValueError`, so ``except ValueError`` keeps working. Messages say
what is wrong, where (the file, line, camera or argument), and what to do.
"""

from __future__ import annotations


class HybridTrackError(Exception):
    """Base class of all hybridtrack errors."""


class InputDataError(HybridTrackError, ValueError):
    """An array, image or value that cannot be used: wrong shape or dtype, NaN, empty, ..."""


class CalibrationError(InputDataError):
    """A calibration file that is missing, malformed or inconsistent with the images."""


class SequenceError(InputDataError):
    """A sequence folder with missing cameras, unreadable or mismatched frames."""


class MocapFormatError(InputDataError):
    """A BVH or ASF/AMC file that cannot be parsed; the message names the file and line."""


class ModelFileError(InputDataError):
    """A motion-prior model or body file that is missing, corrupt or of another version."""


class MissingDependencyError(HybridTrackError, ImportError):
    """An optional dependency that a feature needs is not installed; the message says what to install."""


class ClusterError(HybridTrackError):
    """A Ray cluster that cannot be joined, or whose workers cannot run hybridtrack."""


__all__ = [
    "HybridTrackError",
    "InputDataError",
    "CalibrationError",
    "SequenceError",
    "MocapFormatError",
    "ModelFileError",
    "MissingDependencyError",
    "ClusterError",
]
