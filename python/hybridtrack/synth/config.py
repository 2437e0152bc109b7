"""What decides a synthetic sequence besides the motion and the rig: the noise levels and
:class:`SynthConfig`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputDataError


@dataclass(frozen=True)
class NoiseProfile:
    """What makes a synthetic sequence hard to segment, for one noise level.

    ``sensor_sigma``: Gaussian sensor noise, standard deviation in 8-bit grey levels.
    ``shadow``: darkness of the soft shadow under the person (0 = none, 1 = black).
    ``camouflage``: how far the trousers' colour is moved towards the floor's (0 = not, 1 = same).
    ``n_holes``, ``hole_radius``: patches on the clothing (radius in mm) coloured like whatever
    lies behind the person, which punch small holes into a background-subtracted silhouette.
    ``flicker``: per-frame, per-camera illumination gain jitter (standard deviation, relative).
    """

    sensor_sigma: float = 0.0
    shadow: float = 0.0
    camouflage: float = 0.0
    n_holes: int = 0
    hole_radius: float = 25.0
    flicker: float = 0.0


#: The levels ``--noise`` accepts. ``default`` includes realistic segmentation trouble; ``high``
#: more of it.
NOISE_LEVELS: dict[str, NoiseProfile] = {
    "none": NoiseProfile(),
    "low": NoiseProfile(sensor_sigma=2.0, shadow=0.2, camouflage=0.2),
    "default": NoiseProfile(sensor_sigma=4.0, shadow=0.4, camouflage=0.3, n_holes=3, hole_radius=25.0),
    "high": NoiseProfile(sensor_sigma=8.0, shadow=0.5, camouflage=0.45, n_holes=6, hole_radius=35.0, flicker=0.02),
}


@dataclass(frozen=True)
class SynthConfig:
    """Everything that decides a synthetic sequence, besides the motion and the rig.

    ``size``: (width, height) of the default rig's images; ``n_cameras``: cameras of the default
    rig (both ignored when a rig is given). ``noise``: a key of :data:`NOISE_LEVELS`. ``seed``:
    scene textures, clothing patches and sensor noise all derive from it. ``n_background``:
    frames of the empty scene per camera. ``jpeg_quality``: 1-100. ``write_masks``: also write
    the true silhouettes. ``antialias``: soften the person's outline by one pixel.
    """

    size: tuple[int, int] = (640, 480)
    n_cameras: int = 7
    noise: str = "default"
    seed: int = 0
    n_background: int = 20
    jpeg_quality: int = 95
    write_masks: bool = False
    antialias: bool = True

    def __post_init__(self) -> None:
        try:
            w, h = (int(v) for v in self.size)
        except (TypeError, ValueError):
            raise InputDataError(f"SynthConfig.size must be (width, height), got {self.size!r}") from None
        if w < 16 or h < 16:
            raise InputDataError(f"SynthConfig.size must be at least 16 x 16 pixels, got {w} x {h}")
        object.__setattr__(self, "size", (w, h))
        if self.noise not in NOISE_LEVELS:
            raise InputDataError(f"SynthConfig.noise must be one of {', '.join(NOISE_LEVELS)}, got {self.noise!r}")
        for name, lo in (("n_cameras", 1), ("n_background", 0), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise InputDataError(f"SynthConfig.{name} must be a whole number >= {lo}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if not (1 <= int(self.jpeg_quality) <= 100):
            raise InputDataError(f"SynthConfig.jpeg_quality must lie in 1..100, got {self.jpeg_quality}")

    @property
    def profile(self) -> NoiseProfile:
        return NOISE_LEVELS[self.noise]
