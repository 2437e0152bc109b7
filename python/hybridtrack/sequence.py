"""The sequence folder, the project's input (the EasyMocap / ZJU-MoCap layout)::

    SEQ/intri.yml  SEQ/extri.yml (or SEQ/Calib.toml,    calibration, metres (see cameras.py)
                  or a Qualisys SEQ/*.qca.txt)
    SEQ/images/<name>/000000.jpg (or .png) ...          synchronized: same file name = same instant
    SEQ/videos/<name>.mp4                               instead of images/<name>/
    SEQ/background/<name>/*.jpg (or <name>.mp4)         frames of the empty scene (optional: without
                                                        them the background is estimated from the
                                                        take itself, hybridtrack.background)
    SEQ/masks/<name>/000000.png                         optional silhouettes, non-zero = person
    SEQ/ground_truth.npz                                optional: joints (T, 15, 3) mm, joint_names, fps, frames

:meth:`Sequence.open` checks the layout and the calibration against the images once;
:meth:`Sequence.read_frame` then reads one instant at a time (memory stays flat over a long
sequence) and re-checks what it reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from .body import JOINT_NAMES
from .cameras import Rig, calibration_source
from .errors import CalibrationError, SequenceError

try:  # libjpeg-turbo without OpenCV's layers: the same pixels as cv2.imread, ~18 % less CPU (README, "Speed")
    import simplejpeg as _simplejpeg
except ImportError:  # pragma: no cover - a declared dependency; OpenCV decodes JPEGs without it
    _simplejpeg = None

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
DEFAULT_FPS = 60.0


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """``joints (T, 15, 3)`` world mm in :data:`~hybridtrack.body.JOINT_NAMES` order,
    ``joint_names``, ``fps``, ``frames (T,)``: the sequence frame (name or index) of each row;
    ``poses (T, 25)`` when known (the motion retargeted to the body model)."""

    joints: np.ndarray
    joint_names: tuple[str, ...]
    fps: float
    frames: np.ndarray
    #: ``(T, 25)`` the motion retargeted to the body model, when the file has it (joint angles).
    poses: np.ndarray | None = None

    @classmethod
    def load(cls, path) -> "GroundTruth":
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                if fh.read(4) != b"PK\x03\x04":
                    raise SequenceError(f"{path}: not an .npz archive (ground truth is joints (T, 15, 3) mm in an .npz)")
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:   # closed even if damaged
                data = {k: z[k] for k in z.files}
        except SequenceError:
            raise
        except Exception as exc:  # OSError, BadZipFile, EOFError, zlib.error, a pickle: never unpickled
            raise SequenceError(f"{path}: cannot read ground truth ({type(exc).__name__}: {exc})") from None
        if "joints" not in data:
            raise SequenceError(f"{path}: no 'joints' array (expected joints (T, 15, 3) in mm)")
        for key in ("joints", "fps", "frames", "poses"):
            if key in data and data[key].dtype.kind not in "iuf":
                raise SequenceError(f"{path}: {key} has dtype {data[key].dtype}, expected numbers")
        if "fps" in data and data["fps"].size != 1:
            raise SequenceError(f"{path}: fps must be one number, got shape {data['fps'].shape}")
        if "joint_names" in data and data["joint_names"].ndim != 1:
            raise SequenceError(f"{path}: joint_names must be a list of {len(JOINT_NAMES)} names")
        joints = np.asarray(data["joints"], dtype=np.float64)
        if joints.ndim != 3 or joints.shape[1:] != (len(JOINT_NAMES), 3):
            raise SequenceError(f"{path}: joints has shape {joints.shape}, expected (T, {len(JOINT_NAMES)}, 3)")
        if not np.all(np.isfinite(joints)):
            raise SequenceError(f"{path}: joints contains non-finite values")
        names = tuple(str(n) for n in data.get("joint_names", JOINT_NAMES))
        if names != JOINT_NAMES:
            raise SequenceError(f"{path}: joint_names {list(names)} differ from the project's {list(JOINT_NAMES)}")
        fps = float(data["fps"].reshape(-1)[0]) if "fps" in data else DEFAULT_FPS
        if not (np.isfinite(fps) and fps > 0):
            raise SequenceError(f"{path}: fps must be a positive number, got {fps}")
        frames = np.asarray(data["frames"]) if "frames" in data else np.arange(len(joints))
        if frames.shape != (len(joints),):
            raise SequenceError(f"{path}: frames has shape {frames.shape}, expected ({len(joints)},)")
        joints.setflags(write=False)
        poses = None
        if "poses" in data:
            poses = np.asarray(data["poses"], dtype=np.float64)
            if poses.shape != (len(joints), 25) or not np.all(np.isfinite(poses)):
                raise SequenceError(f"{path}: poses has shape {poses.shape} (or non-finite values), expected ({len(joints)}, 25)")
        return cls(joints, names, fps, frames, poses)


@dataclass
class Frame:
    """One instant: ``images`` camera name -> BGR uint8 (h, w, 3); ``masks`` camera name -> uint8
    0/255 when the sequence has precomputed masks, else ``None``; ``problems``: what went wrong
    with cameras that were dropped (``on_error="skip"``)."""

    index: int
    name: str
    images: dict[str, np.ndarray]
    masks: dict[str, np.ndarray] | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(self.images)


def _list_images(folder: Path) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for p in folder.iterdir():
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES:
            if p.stem in out:
                raise SequenceError(f"{folder}: frame {p.stem!r} exists twice ({out[p.stem].name} and {p.name})")
            out[p.stem] = p
    return out


def _find_video(folder: Path, name: str) -> Path | None:
    for suf in VIDEO_SUFFIXES:
        p = folder / f"{name}{suf}"
        if p.is_file():
            return p
    return None


_JPEG_SUFFIXES = (".jpg", ".jpeg")


def _decode_jpeg(data: bytes) -> np.ndarray | None:
    """``(h, w, 3)`` BGR uint8 of a colour JPEG's bytes by simplejpeg, or ``None`` when OpenCV
    must decode it: simplejpeg missing, an EXIF block (``cv2.imread`` turns the image by its
    orientation tag; simplejpeg does not), or a JPEG simplejpeg does not read (CMYK, corrupt).
    Both run libjpeg-turbo's default (accurate integer) IDCT and fancy upsampling, so the pixels
    are the same (tests/test_sequence.py)."""
    if _simplejpeg is None or data.find(b"Exif\x00\x00", 0, 65536) >= 0:
        return None
    try:
        return _simplejpeg.decode_jpeg(data, colorspace="BGR")
    except ValueError:
        return None


def read_image(path: Path, flags: int = cv2.IMREAD_COLOR) -> np.ndarray:
    """Read an image or raise :class:`SequenceError` naming the file. Colour JPEGs are
    decoded by simplejpeg when it can (:func:`_decode_jpeg`), everything else by OpenCV."""
    if not path.is_file():
        raise SequenceError(f"{path}: image file missing")
    if flags == cv2.IMREAD_COLOR and path.suffix.lower() in _JPEG_SUFFIXES:
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SequenceError(f"{path}: unreadable image ({exc})") from exc
        img = _decode_jpeg(data)
        if img is not None:
            return img
    img = cv2.imread(str(path), flags)
    if img is None or img.size == 0:
        raise SequenceError(f"{path}: unreadable or corrupt image")
    return img


class _Video:
    """Sequential reader of one camera's video that seeks only when asked for another frame."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.cap = cv2.VideoCapture(str(path))
        if not self.cap.isOpened():
            raise SequenceError(f"{path}: cannot open the video")
        self.next = 0
        self.n_frames = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.size = (int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))

    #: A forward jump up to this many frames decodes its way there instead of seeking (a seek
    #: decodes from the last key frame, often further back).
    MAX_SKIP = 60

    def read(self, i: int) -> np.ndarray:
        if self.next <= i <= self.next + self.MAX_SKIP and self.next >= 0:
            while self.next < i:
                if not self.cap.grab():
                    break
                self.next += 1
        if i != self.next:
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, i)
        ok, img = self.cap.read()
        if not ok or img is None:
            self.next = -1
            raise SequenceError(f"{self.path}: cannot decode frame {i}")
        self.next = i + 1
        return img

    def close(self) -> None:
        self.cap.release()


class Sequence:
    """A sequence folder opened for reading. Build with :meth:`open`."""

    def __init__(self, folder: Path, rig: Rig, frame_names: tuple[str, ...], images: dict, videos: dict,
                 masks: dict | None, ground_truth: GroundTruth | None, fps: float) -> None:
        self.folder = folder
        self.rig = rig
        self.frame_names = frame_names
        self._images = images  # name -> {stem: Path}
        self._videos = videos  # name -> _Video
        self._masks = masks  # name -> {stem: Path} or None
        self._ground_truth = ground_truth
        self.fps = fps

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def open(cls, folder, cameras=None) -> "Sequence":
        """Open ``folder``: read the calibration (``cameras`` picks a subset, in that order),
        find every camera's frames, check the image sizes against the calibration (filling in
        sizes it lacks) and list the frames all cameras have."""
        folder = Path(folder)
        if not folder.is_dir():
            raise SequenceError(f"{folder}: sequence folder not found")
        rig = Rig.load(folder, list(cameras) if cameras is not None else None)
        images: dict[str, dict[str, Path]] = {}
        videos: dict[str, _Video] = {}
        stems: dict[str, set[str]] = {}
        for name in rig.names:
            img_dir = folder / "images" / name
            if img_dir.is_dir():
                listing = _list_images(img_dir)
                if not listing:
                    raise SequenceError(f"{img_dir}: no images (expected {', '.join(IMAGE_SUFFIXES)} files)")
                images[name] = listing
                stems[name] = set(listing)
                continue
            video = _find_video(folder / "videos", name)
            if video is None:
                raise SequenceError(
                    f"camera {name!r} is calibrated but has no frames: neither {img_dir} nor {folder / 'videos' / name}.mp4 exists"
                )
            videos[name] = _Video(video)
            stems[name] = {f"{i:06d}" for i in range(videos[name].n_frames)}
        common = set.intersection(*stems.values())
        if not common:
            raise SequenceError(f"{folder}: the cameras have no frame in common (file names must match across cameras)")
        # Every instant any camera has is a frame; a camera missing one instant is dropped from
        # that frame only (read_frame reports it), so one lost image does not lose the frame.
        frame_names = tuple(sorted(set.union(*stems.values())))

        # Sizes: the first frame of each camera against the calibration.
        cams = []
        for cam in rig:
            if cam.name in images:
                p = images[cam.name][min(images[cam.name])]
                h, w = read_image(p).shape[:2]
                where = str(p)
            else:
                w, h = videos[cam.name].size
                where = str(videos[cam.name].path)
            if cam.size is None:
                cam = cam.with_size((w, h))
            elif cam.size != (w, h):
                raise CalibrationError(
                    f"camera {cam.name!r}: {where} is {w}x{h} but the calibration says {cam.size[0]}x{cam.size[1]}"
                )
            cams.append(cam)
        rig = Rig(tuple(cams))
        if all(c.size is not None for c in rig.cameras) and calibration_source(folder)[0] == "qca":
            # A Qualisys file gives K on its sensor window; a video may be that window scaled
            # and letterboxed (Pose2Sim's demo: 1088 x 1920 -> 1080 x 1920), so K is mapped
            # to each camera's frames (load_qca's frame_sizes).
            sizes = {c.name: c.size for c in rig.cameras}
            rig = Rig.load(folder, list(rig.names), frame_sizes=sizes)

        masks = None
        mask_root = folder / "masks"
        if mask_root.is_dir():
            masks = {}
            for name in rig.names:
                mdir = mask_root / name
                if not mdir.is_dir():
                    raise SequenceError(f"{mask_root}: masks are given but {mdir} is missing")
                masks[name] = _list_images(mdir)

        gt_path = folder / "ground_truth.npz"
        gt = GroundTruth.load(gt_path) if gt_path.is_file() else None
        if gt is not None:
            fps, source = gt.fps, "ground_truth"
        elif videos and all(v.fps > 0 for v in videos.values()):
            fps, source = min(v.fps for v in videos.values()), "videos"
        else:
            fps, source = DEFAULT_FPS, "default"
        seq = cls(folder, rig, frame_names, images, videos, masks, gt, fps)
        # Where fps came from: "default" is a guess (track then does not adapt the prior to it).
        seq.fps_source = source
        return seq

    # --- properties -----------------------------------------------------------------------
    @property
    def camera_names(self) -> tuple[str, ...]:
        return self.rig.names

    @property
    def n_frames(self) -> int:
        return len(self.frame_names)

    def __len__(self) -> int:
        return self.n_frames

    @property
    def ground_truth(self) -> GroundTruth | None:
        return self._ground_truth

    @property
    def has_masks(self) -> bool:
        return self._masks is not None

    @property
    def has_background(self) -> bool:
        """Whether ``background/`` holds frames of the empty scene for every camera (images in
        ``background/<name>/`` or a video ``background/<name>.mp4``); empty folders do not count."""
        root = self.folder / "background"

        def has(name: str) -> bool:
            d = root / name
            return (d.is_dir() and any(p.suffix.lower() in IMAGE_SUFFIXES for p in d.iterdir())) or _find_video(root, name) is not None

        return root.is_dir() and all(has(n) for n in self.camera_names)

    def background(self, name: str) -> list[np.ndarray]:
        """The frames of the empty scene seen by camera ``name`` (BGR uint8)."""
        cam = self.rig[name]
        bdir = self.folder / "background" / name
        frames: list[np.ndarray] = []
        if bdir.is_dir():
            for stem, p in sorted(_list_images(bdir).items()):
                frames.append(read_image(p))
        else:
            video = _find_video(self.folder / "background", name)
            if video is None:
                raise SequenceError(f"camera {name!r}: no background frames ({bdir} or {bdir}.mp4)")
            v = _Video(video)
            try:
                for i in range(v.n_frames):
                    frames.append(v.read(i))
            finally:
                v.close()
        if not frames:
            raise SequenceError(f"camera {name!r}: the background folder {bdir} holds no images")
        for k, f in enumerate(frames):
            if (f.shape[1], f.shape[0]) != cam.size:
                raise SequenceError(f"camera {name!r}: background frame {k} is {f.shape[1]}x{f.shape[0]}, the images {cam.size[0]}x{cam.size[1]}")
        return frames

    def backgrounds(self) -> dict[str, list[np.ndarray]]:
        return {n: self.background(n) for n in self.camera_names}

    # --- frames ---------------------------------------------------------------------------
    def _read_camera(self, name: str, i: int, stem: str) -> tuple[np.ndarray, np.ndarray | None]:
        cam = self.rig[name]
        if name in self._images:
            p = self._images[name].get(stem)
            if p is None:
                raise SequenceError(f"{self.folder / 'images' / name}: no image {stem} (the other cameras have one)")
            img = read_image(p)
            where = str(p)
        else:
            img = self._videos[name].read(i)
            where = f"{self._videos[name].path} frame {i}"
        if (img.shape[1], img.shape[0]) != cam.size:
            raise SequenceError(f"{where}: frame is {img.shape[1]}x{img.shape[0]}, camera {name!r} is {cam.size[0]}x{cam.size[1]}")
        mask = None
        if self._masks is not None:
            mp = self._masks[name].get(stem, self.folder / "masks" / name / f"{stem}.png")
            m = read_image(mp, cv2.IMREAD_GRAYSCALE)
            if (m.shape[1], m.shape[0]) != cam.size:
                raise SequenceError(f"{mp}: mask is {m.shape[1]}x{m.shape[0]}, camera {name!r} is {cam.size[0]}x{cam.size[1]}")
            mask = np.where(m != 0, np.uint8(255), np.uint8(0))
        return img, mask

    def read_camera(self, i: int, name: str) -> tuple[np.ndarray, np.ndarray | None]:
        """Frame ``i`` of one camera: ``(image BGR uint8, mask or None)``; raises
        :class:`SequenceError` naming the file when it is missing, unreadable or mis-sized."""
        if not (0 <= i < self.n_frames):
            raise IndexError(f"frame {i} out of range: the sequence has {self.n_frames} frames")
        return self._read_camera(name, i, self.frame_names[i])

    def read_frame(self, i: int, on_error: str = "raise") -> Frame:
        """Read frame ``i`` (0-based) of every camera.

        ``on_error="raise"``: a missing, unreadable or wrongly sized image raises
        :class:`SequenceError` naming the file. ``"skip"``: that camera is left out of the frame
        and the reason is appended to ``frame.problems``.
        """
        if on_error not in ("raise", "skip"):
            raise ValueError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
        if not (0 <= i < self.n_frames):
            raise IndexError(f"frame {i} out of range: the sequence has {self.n_frames} frames")
        stem = self.frame_names[i]
        images: dict[str, np.ndarray] = {}
        masks: dict[str, np.ndarray] | None = {} if self._masks is not None else None
        problems: list[str] = []
        for name in self.camera_names:
            try:
                img, mask = self._read_camera(name, i, stem)
            except SequenceError as exc:
                if on_error == "raise":
                    raise
                problems.append(f"camera {name!r} dropped: {exc}")
                continue
            images[name] = img
            if masks is not None:
                masks[name] = mask
        return Frame(i, stem, images, masks, problems)

    def frames(self, start: int = 0, stop: int | None = None, on_error: str = "raise") -> Iterator[Frame]:
        """Frames ``start`` to ``stop`` (exclusive), one at a time."""
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        for i in range(start, stop):
            yield self.read_frame(i, on_error=on_error)

    def close(self) -> None:
        for v in self._videos.values():
            v.close()

    def __enter__(self) -> "Sequence":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Sequence({str(self.folder)!r}, cameras={list(self.camera_names)}, frames={self.n_frames}, fps={self.fps})"


__all__ = ["Sequence", "Frame", "GroundTruth", "read_image", "IMAGE_SUFFIXES", "VIDEO_SUFFIXES"]
