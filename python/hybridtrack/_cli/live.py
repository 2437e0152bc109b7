"""``hybridtrack live SOURCES --calibration FILE --model MODEL``: track from cameras as they record."""

from __future__ import annotations

import sys
from pathlib import Path

from .common import non_negative_int, positive_float, positive_int


def add_parser(sub):
    from ..proposals import PROPOSALS

    p = sub.add_parser(
        "live", help="track live from cameras, streams or folders being written, with bounded latency",
        description="Track the person live from SOURCES (one per calibrated camera: a camera index, a video file "
                    "or URL that OpenCV opens, or a folder another program writes frames into; NAME=SOURCE names "
                    "the camera). The empty scene is learnt first for --background seconds; then the newest "
                    "complete instant is always the next one tracked, older ones are dropped and counted. Poses "
                    "stream to OUT/frames.jsonl and to http://HOST:PORT/poses (JSON lines); on Ctrl-C or when the "
                    "sources end, OUT/track.npz, track.bvh and summary.json are written.")
    p.add_argument("sources", nargs="+", metavar="SOURCE", help="camera index, video file/URL, or folder; NAME=SOURCE")
    p.add_argument("--calibration", required=True, metavar="FILE",
                   help="intri.yml + extri.yml folder (or either file), or a Calib.toml")
    p.add_argument("--model", required=True, metavar="MODEL", help="motion prior from 'hybridtrack train'")
    p.add_argument("--out", default="live_out", metavar="OUT", help="output folder (default live_out)")
    p.add_argument("--overwrite", action="store_true", help="replace the run an existing OUT holds")
    p.add_argument("--background", type=float, default=2.0, metavar="SECONDS",
                   help="seconds of empty scene to learn before the person steps in (default 2)")
    p.add_argument("--max-latency", type=positive_float, default=67.0, metavar="MS",
                   help="how long an instant waits for a late camera before going on without it (default 67 ms)")
    p.add_argument("--fps", type=positive_float, default=30.0, help="the cameras' nominal frame rate (default 30)")
    p.add_argument("--group-by", choices=("timestamp", "index"), default="timestamp",
                   help="group frames into instants by arrival timestamp (default) or by frame number")
    p.add_argument("--tolerance", type=positive_float, metavar="MS",
                   help="timestamps of one instant may differ by this much (default half a frame period)")
    p.add_argument("--host", default="127.0.0.1", help="address of the pose endpoint (default loopback only)")
    p.add_argument("--port", type=non_negative_int, default=8765, help="port of the pose endpoint (0: any free one)")
    p.add_argument("--no-serve", action="store_true", help="no HTTP endpoint")
    p.add_argument("--preview", action="store_true", help="show the overlay in a window (skipped without a display)")
    p.add_argument("--duration", type=positive_float, metavar="SECONDS", help="stop after this long")
    p.add_argument("--folder-timeout", type=positive_float, metavar="SECONDS",
                   help="a folder source ends after this long without a new frame (default: it waits)")
    p.add_argument("--consume", action="store_true", help="delete each frame file of a folder source once read")
    p.add_argument("--budget", choices=("off", "auto"), default="auto",
                   help="auto (default): when tracking cannot keep up, use fewer particles, hull points and cameras "
                        "on the instants where it is behind (fewer drops, less accuracy), restored when it catches "
                        "up; off: every tracked instant gets offline track's work and pose (more drops)")
    p.add_argument("--method", choices=tuple(PROPOSALS), default="hybrid")
    p.add_argument("--particles", type=positive_int, default=None, help="particles (default 40 hybrid)")
    p.add_argument("--threads", type=non_negative_int, default=0, help="worker threads (0 = one per core)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--body", metavar="FILE", help="body dimensions JSON overriding the model's")
    p.add_argument("--quiet", action="store_true", help="no live figures on stderr")
    return p


def _load_rig(path: str):
    from ..cameras import Rig
    from ..errors import CalibrationError

    p = Path(path)
    if p.is_file() and p.suffix.lower() in (".yml", ".yaml"):
        p = p.parent
    if not p.exists():
        raise CalibrationError(f"{path}: calibration not found")
    return Rig.load(p)


def run(args) -> int:
    from ..api import load_prior, make_tracker
    from ..errors import InputDataError
    from ..live import BudgetConfig, LiveConfig, PoseServer, has_display, hello_record, open_sources, run_live

    from ..rundir import prepare_out_dir

    if args.background < 0:
        raise InputDataError(f"--background must be >= 0 seconds, got {args.background}")
    prepare_out_dir(args.out, overwrite=args.overwrite)
    rig = _load_rig(args.calibration)
    from ..smoothing import SmootherConfig
    from ..tracker import TrackerConfig

    # Live output is smoothed causally (no delay): the Kalman filter alone, issue 18.
    tracker = make_tracker(load_prior(args.model), args.method, args.particles, args.threads, args.seed, args.body,
                           config=TrackerConfig(smoother=SmootherConfig.causal()))
    config = LiveConfig(fps=args.fps, group_by=args.group_by, max_latency=args.max_latency / 1e3,
                        tolerance=None if args.tolerance is None else args.tolerance / 1e3,
                        background_seconds=args.background,
                        budget=BudgetConfig() if args.budget == "auto" else None)
    echo = None if args.quiet else (lambda text: print(f"[live] {text}", file=sys.stderr, flush=True))
    preview = args.preview and has_display()
    if args.preview and not preview and echo:
        echo("no display: no preview window (the overlay is on /overlay.mjpg)")
    sources = open_sources(args.sources, rig, folder_timeout=args.folder_timeout, consume=args.consume)
    server = None
    try:
        if not args.no_serve:
            server = PoseServer(args.host, args.port, hello_record(args.fps))
            if echo:
                echo(f"poses on {server.url}/poses (JSON lines), overlay on {server.url}/overlay.mjpg")
        summary = run_live(sources, rig, tracker, out_dir=args.out, config=config, server=server, echo=echo,
                           preview=preview, duration=args.duration, calibration=str(Path(args.calibration)))
    finally:
        if server is not None:
            server.close()
    live = summary["live"]
    print(f"tracked {live['instants_tracked']} of {live['instants_formed']} instants ({live['ended']}): "
          f"{live['fps_in']:.1f}/s in, {live['fps_out']:.1f}/s out, latency median {live['latency_ms_median']:.0f} ms, "
          f"p95 {live['latency_ms_p95']:.0f} ms, dropped {live['dropped']} ({100 * live['drop_rate']:.0f}%)"
          + (f", budget levels {live['budget']['frames_at_level']}" if "budget" in live else ""))
    print(f"outputs in {Path(args.out).resolve()}")
    return 0
