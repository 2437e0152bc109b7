"""Frame sources for live tracking: each runs on its own thread and hands every frame it gets to
a sink as a :class:`Packet`.

* :class:`CaptureSource`: a camera index, a video URL (RTSP, HTTP) or a video file: whatever
  ``cv2.VideoCapture`` opens. A file plays at its own frame rate, as if it were recorded now.
* :class:`FolderSource`: a folder into which another program writes one image per frame
  (write under a temporary name such as ``.000123.jpg`` or ``000123.jpg.part``, then rename).
* :class:`PlaybackSource`: a simulated camera that plays given frames (a rendered sequence's) in
  real time, with optional timestamp jitter, a stall and a death: the tests and the bench.

Timestamps and arrivals are ``time.monotonic()`` seconds, one clock for every source. A packet's
``index`` is the source's frame number when it is comparable between cameras (a video file, a
numbered file in a folder, a played frame), else ``None`` (a camera's own frame counter is not).

Decoding is deferred where the source allows it: a folder's file is read as bytes and decoded
(:func:`decode_image`: a colour JPEG by simplejpeg when it gives OpenCV's pixels, as
:func:`hybridtrack.sequence.read_image` does, else ``cv2.imdecode``) only when its instant is tracked, and a simulated camera reads its frame only
then; an instant that is dropped is never decoded (:class:`Deferred`). A camera or video stream
is decoded as it is read (``cv2.VideoCapture.read``): its decoder needs every frame, since a
compressed stream's frames depend on the ones before.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from ..errors import InputDataError, SequenceError
from ..sequence import _JPEG_SUFFIXES, IMAGE_SUFFIXES, _decode_jpeg


class Deferred:
    """An image decoded on first use: ``decode()`` (no arguments) gives the BGR uint8 image, or
    ``None`` when it cannot be decoded; the result is kept, so it is decoded at most once (one
    thread uses it at a time: the front end's, then the overlay's)."""

    __slots__ = ("_decode", "_image", "_done")

    def __init__(self, decode: Callable[[], np.ndarray | None]) -> None:
        self._decode, self._image, self._done = decode, None, False

    def __call__(self) -> np.ndarray | None:
        if not self._done:
            self._image, self._done, self._decode = self._decode(), True, None
        return self._image


def decode_image(data: bytes, name: str = ".jpg") -> np.ndarray | None:
    """``(h, w, 3)`` BGR uint8 of an image file's bytes, ``None`` when undecodable. ``name``: the
    file's name; a colour JPEG (``.jpg``/``.jpeg``) goes to simplejpeg when it can
    (:func:`hybridtrack.sequence._decode_jpeg`: the same pixels as OpenCV's, less CPU; an EXIF
    block, CMYK or a file it refuses goes to OpenCV), every other file to ``cv2.imdecode``."""
    import cv2

    if Path(name).suffix.lower() in _JPEG_SUFFIXES:
        img = _decode_jpeg(data)
        if img is not None:
            return img
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return None if img is None or img.size == 0 else img


def resolve(image) -> np.ndarray | None:
    """The image itself, or a :class:`Deferred` image decoded (``None`` if it cannot be)."""
    return image() if isinstance(image, Deferred) else image


class Packet(NamedTuple):
    """One camera's frame: ``image`` BGR uint8 (h, w, 3), or a :class:`Deferred` one decoded when
    its instant is tracked (:func:`resolve`); ``timestamp``: when it was captured,
    ``arrival``: when it reached the program (both ``time.monotonic()`` seconds); ``index``: its
    frame number when comparable across cameras, else ``None``."""

    camera: str
    index: int | None
    timestamp: float
    arrival: float
    image: "np.ndarray | Deferred"


Sink = Callable[[Packet], None]


class Source:
    """A thread that delivers one camera's frames. Subclasses implement :meth:`_run`.

    After the thread ends, ``error`` says why when it died (``None`` when its frames simply
    ended); ``frames`` counts what it delivered."""

    def __init__(self, name: str) -> None:
        if not isinstance(name, str) or not name:
            raise InputDataError(f"a source needs a camera name, got {name!r}")
        self.name = name
        self.error: str | None = None
        self.frames = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._done = threading.Event()

    def start(self, sink: Sink, t0: float, on_done: Callable[["Source"], None] | None = None) -> None:
        """Start delivering to ``sink``; ``t0`` is the run's start on the monotonic clock (the
        simulated cameras' common clock); ``on_done(self)`` is called when the thread ends."""
        self._thread = threading.Thread(target=self._main, args=(sink, t0, on_done), daemon=True,
                                        name=f"hybridtrack-source-{self.name}")
        self._thread.start()

    def _main(self, sink, t0, on_done) -> None:
        try:
            self._run(sink, t0)
        except Exception as exc:  # a dying source must never take the others down
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self._close()
            self._done.set()
            if on_done is not None:
                on_done(self)

    def _deliver(self, sink: Sink, index, timestamp: float, image: np.ndarray) -> None:
        self.frames += 1
        sink(Packet(self.name, index, timestamp, time.monotonic(), image))

    def _run(self, sink: Sink, t0: float) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _close(self) -> None:
        pass

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def stop(self) -> None:
        self._stop.set()

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class CaptureSource(Source):
    """A camera index (``0``), a stream URL or a video file, read with ``cv2.VideoCapture``.

    Opened at construction, so that a source that cannot be opened is refused before the run.
    A file is played at its frame rate (``fps`` overrides it), its frames numbered from 0; a
    camera or stream is read as fast as it delivers, its frames unnumbered (``index=None``)."""

    def __init__(self, name: str, spec, fps: float | None = None) -> None:
        import cv2

        super().__init__(name)
        self.spec = spec
        self.is_file = isinstance(spec, (str, Path)) and Path(spec).is_file()
        target = int(spec) if isinstance(spec, int) or (isinstance(spec, str) and spec.isdigit()) else str(spec)
        self.cap = cv2.VideoCapture(target)
        if not self.cap.isOpened():
            self.cap.release()
            raise SequenceError(f"camera {name!r}: cannot open the source {spec!r} "
                                "(a camera index, a video file or a URL that OpenCV opens)")
        rate = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps or (rate if rate > 0 else 30.0)

    def _run(self, sink: Sink, t0: float) -> None:
        k = 0
        start = time.monotonic()
        while not self._stop.is_set():
            ok, img = self.cap.read()
            if not ok or img is None:
                if not self.is_file:
                    raise SequenceError(f"camera {self.name!r}: the source {self.spec!r} stopped delivering frames")
                return
            if self.is_file:
                due = start + k / self.fps
                delay = due - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
                self._deliver(sink, k, due, img)
            else:
                self._deliver(sink, None, time.monotonic(), img)
            k += 1

    def _close(self) -> None:
        self.cap.release()


class FolderSource(Source):
    """A folder another program writes frames into: every new image file is a frame, taken in
    name order (so name them in the order they are written, e.g. ``000123.jpg``). Files already
    there at the start are skipped (they are the past); names starting with ``.`` or ending in
    ``.part`` / ``.tmp`` are still being written and wait. A file stem of digits is the frame's
    index. ``stop_after``: end when no new file has come for that many seconds (``None``: wait
    for ever). ``consume``: delete each file once read, so a long run's folder stays small (the
    folder is listed every ``poll`` seconds)."""

    def __init__(self, name: str, folder, poll: float = 0.01, stop_after: float | None = None,
                 consume: bool = False) -> None:
        super().__init__(name)
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise SequenceError(f"camera {name!r}: {self.folder} is not a folder")
        self.poll, self.stop_after, self.consume = poll, stop_after, consume
        self._last = max(self._listing(), default="")  # the newest name handled

    def _listing(self) -> list[str]:
        out = []
        for entry in self.folder.iterdir():
            n = entry.name
            if n.startswith(".") or n.endswith((".part", ".tmp")):
                continue
            if Path(n).suffix.lower() in IMAGE_SUFFIXES:
                out.append(n)
        return out

    def _run(self, sink: Sink, t0: float) -> None:
        last_new = time.monotonic()
        while not self._stop.is_set():
            new = sorted(n for n in self._listing() if n > self._last)
            for n in new:
                self._last = n
                path = self.folder / n
                try:
                    data = path.read_bytes()
                except OSError:
                    continue  # gone or unreadable: skipped, the camera goes on
                if self.consume:
                    path.unlink(missing_ok=True)
                if not data:
                    continue
                stem = Path(n).stem
                # Decoded only if its instant is tracked (an undecodable file then leaves the
                # camera out of that instant).
                img = Deferred(lambda data=data, n=n: decode_image(data, n))
                self._deliver(sink, int(stem) if stem.isdigit() else None, time.monotonic(), img)
            now = time.monotonic()
            if new:
                last_new = now
            elif self.stop_after is not None and now - last_new > self.stop_after:
                return
            self._stop.wait(self.poll)


class PlaybackSource(Source):
    """A simulated camera: ``read(k)`` gives take frame ``k`` of ``n_frames`` (BGR uint8), played
    at ``fps * speed`` frames per second of real time from the run's start.

    ``lead_in``: frames of the empty scene (a list of images, cycled) played for ``lead_in_seconds``
    before the take, as when the person steps in after the background is learnt. Every played
    frame ``j`` (lead-in first) has index ``j`` and the capture timestamp
    ``t0 + j / (fps * speed) + jitter_j``, ``jitter_j ~ N(0, jitter)`` seeded by ``(seed, camera)``;
    it arrives at that time (or later, on a busy machine); a take frame is read (``read(k)``) only
    when its instant is tracked (:class:`Deferred`). ``stall = (j, seconds)``: at frame
    ``j`` the camera stops for ``seconds`` and the frames it would have captured are lost.
    ``die_at``: the camera fails at frame ``j``. ``loop``: play the take back and forth until
    ``duration`` seconds (the bench)."""

    def __init__(self, name: str, read: Callable[[int], np.ndarray], n_frames: int, fps: float,
                 speed: float = 1.0, jitter: float = 0.0, seed: int = 0, lead_in: list | None = None,
                 lead_in_seconds: float = 0.0, stall: tuple[int, float] | None = None,
                 die_at: int | None = None, loop: bool = False, duration: float | None = None) -> None:
        super().__init__(name)
        if n_frames < 1 or not (fps > 0 and speed > 0) or jitter < 0:
            raise InputDataError(f"camera {name!r}: playback needs n_frames >= 1, fps > 0, speed > 0, jitter >= 0")
        self.read, self.n_frames, self.fps, self.speed = read, int(n_frames), float(fps), float(speed)
        self.jitter, self.seed = float(jitter), int(seed)
        self.lead_in = list(lead_in or [])
        self.n_lead = int(round(lead_in_seconds * fps * speed)) if self.lead_in else 0
        self.stall, self.die_at, self.loop, self.duration = stall, die_at, loop, duration

    @classmethod
    def from_sequence(cls, sequence, name: str, preload: int | None = None, **kwargs) -> "PlaybackSource":
        """Play camera ``name`` of a :class:`hybridtrack.sequence.Sequence` at its frame rate
        (``fps=`` overrides), the lead-in from its background frames when ``lead_in_seconds``
        is given. ``preload``: decode the first ``preload`` frames once and play those (the
        bench: the simulated camera then costs no decoding)."""
        kwargs.setdefault("fps", sequence.fps)
        if kwargs.get("lead_in_seconds"):
            kwargs.setdefault("lead_in", sequence.background(name))
        if preload:
            frames = [sequence.read_camera(i, name)[0] for i in range(min(preload, sequence.n_frames))]
            return cls(name, frames.__getitem__, len(frames), **kwargs)
        return cls(name, lambda k: sequence.read_camera(k, name)[0], sequence.n_frames, **kwargs)

    def take_frame(self, j: int) -> int | None:
        """The take's frame played as frame ``j`` (``None`` for the lead-in)."""
        k = j - self.n_lead
        if k < 0:
            return None
        if not self.loop:
            return k
        period = 2 * (self.n_frames - 1) if self.n_frames > 1 else 1
        k %= period
        return k if k < self.n_frames else period - k

    def _run(self, sink: Sink, t0: float) -> None:
        rng = np.random.default_rng([self.seed, sum(self.name.encode())])
        dt = 1.0 / (self.fps * self.speed)
        j = 0
        while not self._stop.is_set():
            if self.duration is not None and j * dt >= self.duration:
                return
            k = self.take_frame(j)
            if k is not None and k >= self.n_frames:
                return
            if self.die_at is not None and j >= self.die_at:
                raise SequenceError(f"camera {self.name!r}: simulated failure at frame {j}")
            if self.stall is not None and j == self.stall[0]:
                if self._stop.wait(self.stall[1]):
                    return
                # The frames the camera would have captured meanwhile are lost.
                j = max(j + 1, int(np.ceil((time.monotonic() - t0) / dt)))
                self.stall = None
                continue
            img = self.lead_in[j % len(self.lead_in)] if k is None else Deferred(lambda k=k: self.read(k))
            stamp = t0 + j * dt + (float(rng.normal(0.0, self.jitter)) if self.jitter else 0.0)
            delay = stamp - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            self._deliver(sink, j, stamp, img)
            j += 1


__all__ = ["Deferred", "decode_image", "resolve", "Packet", "Source", "CaptureSource", "FolderSource", "PlaybackSource"]
