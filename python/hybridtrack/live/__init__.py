"""Live tracking from cameras as they record, with bounded latency (``hybridtrack live``).

* :mod:`.sources`: cameras, streams, video files, watched folders, and simulated cameras, each
  on its own thread.
* :mod:`.grouping`: packets into instants by timestamp (or index) with a tolerance; the newest
  ready instant is the next one tracked, older ones are dropped and counted.
* :mod:`.run`: the run (background learning, front end, tracker, outputs, live figures).
* :mod:`.budget`: graceful degradation when the run cannot keep up (``--budget auto``).
* :mod:`.server`: the poses as JSON lines on a local HTTP endpoint, and an MJPEG overlay.

From Python::

    from hybridtrack.live import open_sources, run_live
    summary = run_live(open_sources(["0", "1", "rtsp://cam3/stream"], rig), rig, tracker, out_dir="OUT")
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputDataError
from .budget import Budget, BudgetConfig, BudgetController, BudgetLevel, camera_order, scaled_backgrounds
from .grouping import GroupCounts, Instant, InstantGrouper
from .run import LiveConfig, LiveFrontEnd, LiveRun, LiveStats, has_display, hello_record, pose_record
from .server import PoseServer
from .sources import CaptureSource, Deferred, FolderSource, Packet, PlaybackSource, Source, resolve


def open_source(spec: str, name: str, fps: float | None = None, folder_timeout: float | None = None,
                consume: bool = False) -> Source:
    """A source for ``spec``: an existing folder -> :class:`FolderSource` (ending after
    ``folder_timeout`` seconds without a new frame, if given; deleting what it read with
    ``consume``); anything else (a camera index such as ``0``, a video file, a URL) ->
    :class:`CaptureSource` (``fps``: a file's rate)."""
    if isinstance(spec, str) and Path(spec).is_dir():
        return FolderSource(name, spec, stop_after=folder_timeout, consume=consume)
    return CaptureSource(name, spec, fps=fps)


def open_sources(specs, rig, fps: float | None = None, folder_timeout: float | None = None,
                 consume: bool = False) -> list[Source]:
    """One source per ``spec``: ``NAME=SPEC`` names the camera of the calibration ``rig``, a bare
    ``SPEC`` is the rig's next camera in order. Refuses a rig too small for the sources."""
    sources: list[Source] = []
    try:
        for i, spec in enumerate(specs):
            name, sep, rest = str(spec).partition("=")
            if sep and name in rig:
                spec = rest
            else:
                if i >= len(rig):
                    raise InputDataError(f"source {i + 1} ({spec!r}): the calibration has only {len(rig)} cameras "
                                         f"({list(rig.names)}); name it as NAME=SOURCE")
                name = rig.names[i]
            sources.append(open_source(spec, name, fps, folder_timeout, consume))
    except BaseException:
        for s in sources:
            s._close()
        raise
    return sources


def run_live(sources, rig, tracker, out_dir=None, config: LiveConfig | None = None, background=None,
             server=None, echo=None, preview: bool = False, duration: float | None = None, stop=None,
             calibration: str = "", ground_truth=None) -> dict:
    """Track from ``sources`` until they end, ``duration`` seconds pass, ``stop`` (an Event) is
    set, or Ctrl-C; returns the summary (see :class:`LiveRun`)."""
    run = LiveRun(sources, rig, tracker, config, background, out_dir, server, echo, preview, calibration, ground_truth)
    return run.run(duration=duration, stop=stop)


__all__ = ["Budget", "BudgetConfig", "BudgetController", "BudgetLevel", "camera_order", "scaled_backgrounds", "Deferred", "resolve",
           "Packet", "Source", "CaptureSource", "FolderSource", "PlaybackSource", "Instant", "GroupCounts",
           "InstantGrouper", "LiveConfig", "LiveFrontEnd", "LiveRun", "LiveStats", "PoseServer", "open_source",
           "open_sources", "run_live", "has_display", "hello_record", "pose_record"]
