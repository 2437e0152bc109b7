"""Motion capture in and out: BVH and ASF/AMC readers, retargeting to the body model, a BVH
writer and procedural motion."""

from .clip import EXTRA_NAMES, MocapClip

__all__ = ["EXTRA_NAMES", "MocapClip"]
