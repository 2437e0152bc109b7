"""Many takes at once: ``hybridtrack batch`` on a Ray cluster, a local one by default.

Each take is one Ray task that calls the function ``hybridtrack track`` calls
(:func:`hybridtrack.api.track_sequence`) with the take's arguments, into a scratch folder on the
worker, and hands the folder's files back to the driver as bytes. The driver writes them into
``OUT/<take>/`` and renames the folder into place, so a take's folder is either absent, an
earlier run's, or whole: its outputs are the very bytes ``track`` writes, and a take counts as
done only when its ``summary.json`` says ``"complete": true`` (what ``--resume`` checks).

Faults: a take whose input is bad fails alone, its message in ``OUT/batch.csv``; a worker
process that dies mid-take (killed, out of memory, a lost node) is retried by Ray up to
``max_retries`` times (the tracking is deterministic, so a retried take gives the same bytes);
an interrupted batch keeps every take that finished.

Ray workers are fresh processes started by Ray's raylet, not forks of the driver, so the Rust
core's thread pool (which must not be forked once started) is safe in them; each take runs with
``threads_per_take`` threads and asks Ray for as many CPUs.

Inputs (sequences, models, body files) are read by path on the worker: on a cluster the paths
must be the same on every node (a shared file system); the driver turns them absolute.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import math
import os
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from .errors import ClusterError, HybridTrackError, InputDataError, MissingDependencyError

#: What to type when Ray is missing.
INSTALL_HINT = "pip install 'hybridtrack[cluster]'  (or: pip install 'ray[client]>=2.61')"

#: Columns a manifest may have; ``sequence`` is required, an empty cell takes the default.
MANIFEST_COLUMNS = ("sequence", "name", "model", "body", "frames", "method", "particles", "seed")

#: The per-take columns of ``batch.csv`` and ``batch.md``.
TABLE_COLUMNS = ("take", "status", "frames", "seconds", "frames_per_s", "mean_D", "reinitialisations",
                 "attempts", "mpjpe_mm", "rmse_mm", "angle_rmse_deg", "frames_over_100mm", "error")

#: How often a worker reports its take's frames to the driver, seconds.
REPORT_SECONDS = 0.25


@dataclass(frozen=True)
class Take:
    """One sequence folder to track and the ``hybridtrack track`` arguments for it."""

    name: str
    sequence: str
    model: str
    method: str = "hybrid"
    particles: int | None = None
    seed: int = 0
    frames: tuple[int, int | None] = (0, None)
    body: str | None = None
    overlays: int | None = None
    plots: bool = False

    def track_arguments(self, threads: int) -> dict:
        """The keyword arguments of :func:`hybridtrack.api.track_sequence` for this take."""
        start, stop = self.frames
        return dict(method=self.method, particles=self.particles, threads=threads, seed=self.seed, start=start,
                    stop=stop, body=self.body, overlays=self.overlays, plots=self.plots, progress=False)


@dataclass(frozen=True)
class BatchConfig:
    """How a batch runs.

    ``address``: ``None`` starts a local Ray with ``cpus`` CPUs (default: the machine's cores);
    ``"auto"``, ``HOST:PORT`` or ``ray://HOST:PORT`` joins that cluster. ``threads_per_take``:
    threads (and Ray CPUs) per take. ``max_retries``: how often a take whose worker died is
    started again. ``resume``: skip takes whose ``summary.json`` says complete.
    ``poll_seconds``: how often the driver collects finished takes and progress.
    """

    threads_per_take: int = 1
    address: str | None = None
    cpus: int | None = None
    resume: bool = False
    max_retries: int = 3
    poll_seconds: float = 0.5

    def __post_init__(self) -> None:
        if self.threads_per_take < 1:
            raise InputDataError(f"threads per take must be >= 1, got {self.threads_per_take}")
        if self.max_retries < 0:
            raise InputDataError(f"max retries must be >= 0, got {self.max_retries}")
        if self.cpus is not None and self.cpus < 1:
            raise InputDataError(f"the local Ray's CPUs must be >= 1, got {self.cpus}")
        if not self.poll_seconds > 0:
            raise InputDataError(f"poll_seconds must be positive, got {self.poll_seconds}")


@dataclass
class TakeRow:
    """One take's line in the batch table. ``status``: pending, running, done, skipped (done by an
    earlier run, ``--resume``), failed or interrupted; ``seconds`` is the take's wall clock."""

    take: Take
    status: str = "pending"
    frames: int = 0
    seconds: float = math.nan
    mean_distance: float = math.nan
    reinitialisations: int | None = None
    attempts: int = 0
    metrics: dict = field(default_factory=dict)
    error: str = ""

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds and self.seconds > 0 else math.nan

    def to_dict(self) -> dict:
        m = self.metrics
        return {"take": self.take.name, "status": self.status, "frames": self.frames,
                "seconds": _num(self.seconds, 3), "frames_per_s": _num(self.frames_per_second, 2),
                "mean_D": _num(self.mean_distance, 3),
                "reinitialisations": "" if self.reinitialisations is None else self.reinitialisations,
                "attempts": self.attempts, "mpjpe_mm": _num(m.get("mpjpe_mm"), 2), "rmse_mm": _num(m.get("rmse_mm"), 2),
                "angle_rmse_deg": _num(m.get("angle_rmse_deg"), 2),
                "frames_over_100mm": "" if m.get("frames_over_100mm") is None else m["frames_over_100mm"],
                "error": " ".join(self.error.split())}


@dataclass(frozen=True)
class RunningTake:
    """What a worker last reported of the take it runs."""

    name: str
    attempt: int
    pid: int
    node: str
    frames_done: int
    frames_total: int | None
    elapsed: float

    @property
    def frames_per_second(self) -> float:
        return self.frames_done / self.elapsed if self.elapsed > 0 else 0.0


@dataclass(frozen=True)
class BatchProgress:
    """The batch at one moment: counts of takes, the running takes' summed frames/s and the
    time left at that rate (``None`` before any rate is known)."""

    total: int
    done: int
    failed: int
    running: tuple[RunningTake, ...]
    frames_per_second: float
    eta_seconds: float | None
    elapsed: float

    @property
    def pending(self) -> int:
        return self.total - self.done - self.failed - len(self.running)

    def line(self) -> str:
        eta = "?" if self.eta_seconds is None else _clock(self.eta_seconds)
        return (f"takes {self.done}/{self.total} done, {len(self.running)} running, {self.failed} failed, "
                f"{self.pending} waiting | {self.frames_per_second:.1f} frames/s | ETA {eta} | {_clock(self.elapsed)}")


@dataclass
class BatchReport:
    """A finished (or interrupted) batch: its rows and its wall clock."""

    out: Path
    rows: list[TakeRow]
    wall_seconds: float

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.rows)

    @property
    def frames(self) -> int:
        return sum(r.frames for r in self.rows if r.status == "done")

    @property
    def takes_per_hour(self) -> float:
        n = self.count("done")
        return 3600.0 * n / self.wall_seconds if self.wall_seconds > 0 else math.nan


def _num(v, digits: int):
    if v is None or not np.isfinite(v):
        return ""
    return round(float(v), digits)


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


# -- which takes ------------------------------------------------------------------------------
def _parse_frames(text: str, where: str) -> tuple[int, int | None]:
    import argparse

    from ._cli.common import parse_frames

    try:
        return parse_frames(text)
    except argparse.ArgumentTypeError as exc:
        raise InputDataError(f"{where}: frames: {exc}") from None


def read_manifest(path, defaults: Take) -> list[Take]:
    """The takes of a manifest: a CSV file with a header row naming some of
    :data:`MANIFEST_COLUMNS` (``sequence`` required), one take per row; an empty cell takes
    ``defaults``' value, relative paths are relative to the manifest's folder, lines starting
    with ``#`` are comments. ``frames`` is ``A:B`` as for ``track --frames``."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputDataError(f"{path}: cannot read the manifest ({exc})") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputDataError(f"{path}: the manifest is empty (expected a header row such as 'sequence,model,frames')")
    reader = csv.reader([line for _, line in lines])
    header = [h.strip().lower() for h in next(reader)]
    unknown = [h for h in header if h not in MANIFEST_COLUMNS]
    if unknown or "sequence" not in header or len(set(header)) != len(header):
        raise InputDataError(f"{path}: line {lines[0][0]}: the header must name 'sequence' and any of "
                             f"{', '.join(MANIFEST_COLUMNS[1:])} once each; got {', '.join(header)}")
    base = path.resolve().parent

    def resolve(p: str) -> str:
        return str((base / p).resolve()) if p else p

    takes = []
    for (lineno, _), cells in zip(lines[1:], reader):
        where = f"{path}: line {lineno}"
        if len(cells) != len(header):
            raise InputDataError(f"{where}: {len(cells)} cells, but the header has {len(header)}")
        row = {h: c.strip() for h, c in zip(header, cells)}
        if not row["sequence"]:
            raise InputDataError(f"{where}: no sequence folder")
        take = replace(defaults, sequence=resolve(row["sequence"]), name=row.get("name") or Path(row["sequence"]).name)
        if row.get("model"):
            take = replace(take, model=resolve(row["model"]))
        if row.get("body"):
            take = replace(take, body=resolve(row["body"]))
        if row.get("frames"):
            take = replace(take, frames=_parse_frames(row["frames"], where))
        if row.get("method"):
            from .proposals import PROPOSALS

            if row["method"] not in PROPOSALS:
                raise InputDataError(f"{where}: method {row['method']!r} is not one of {', '.join(PROPOSALS)}")
            take = replace(take, method=row["method"])
        for key in ("particles", "seed"):
            if row.get(key):
                try:
                    value = int(row[key])
                except ValueError:
                    raise InputDataError(f"{where}: {key} must be a whole number, got {row[key]!r}") from None
                if key == "particles" and value < 1:
                    raise InputDataError(f"{where}: particles must be >= 1, got {value}")
                take = replace(take, **{key: value})
        takes.append(take)
    if not takes:
        raise InputDataError(f"{path}: the manifest has a header but no takes")
    return takes


def collect_takes(specs, model=None, method: str = "hybrid", particles: int | None = None, seed: int = 0,
                  frames: tuple[int, int | None] = (0, None), body=None, overlays: int | None = None,
                  plots: bool = False) -> list[Take]:
    """The takes named by ``specs``: sequence folders, globs matching folders (``'takes/*'``),
    or manifest files (:func:`read_manifest`). The other arguments are every take's defaults
    (a manifest row overrides them). Each take is named after its folder; names must differ."""
    if isinstance(specs, (str, os.PathLike)):
        specs = [specs]
    defaults = Take(name="", sequence="", model=str(Path(model).resolve()) if model else "", method=method,
                    particles=particles, seed=seed, frames=frames, body=str(Path(body).resolve()) if body else None,
                    overlays=overlays, plots=plots)
    takes: list[Take] = []
    for spec in specs:
        spec = str(spec)
        p = Path(spec)
        if p.is_dir():
            takes.append(replace(defaults, name=p.resolve().name, sequence=str(p.resolve())))
        elif p.is_file():
            takes.extend(read_manifest(p, defaults))
        elif any(c in spec for c in "*?["):
            matches = sorted(m for m in glob.glob(spec) if Path(m).is_dir())
            if not matches:
                raise InputDataError(f"{spec}: the pattern matches no sequence folder")
            takes.extend(replace(defaults, name=Path(m).resolve().name, sequence=str(Path(m).resolve())) for m in matches)
        else:
            raise InputDataError(f"{spec}: no such sequence folder, manifest file or pattern")
    if not takes:
        raise InputDataError("no takes given: name sequence folders, a glob such as 'takes/*', or a manifest file")
    seen: dict[str, str] = {}
    for t in takes:
        if not t.model:
            raise InputDataError(f"take {t.name!r} ({t.sequence}) has no model: give --model, or a 'model' column in the manifest")
        if not t.name or t.name in (".", "..") or "/" in t.name or os.sep in t.name or t.name.startswith("."):
            raise InputDataError(f"take {t.sequence}: {t.name!r} cannot be an output folder name; give it a 'name' in a manifest")
        if t.name in seen:
            raise InputDataError(f"two takes are named {t.name!r} ({seen[t.name]} and {t.sequence}); their outputs would "
                                 "collide in OUT/: give them a 'name' column in a manifest")
        seen[t.name] = t.sequence
    return takes


# -- one take, on a worker --------------------------------------------------------------------
def take_is_complete(folder) -> bool:
    """Whether ``folder/summary.json`` exists and says the run completed."""
    try:
        return json.loads((Path(folder) / "summary.json").read_text()).get("complete") is True
    except (OSError, ValueError, AttributeError):
        return False


def _read_tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _remove_stale_scratch(root: Path) -> None:
    """Scratch folders of workers that died mid-take (their pid is gone) on this node."""
    for d in root.glob("hybridtrack-batch-*-*"):
        try:
            pid = int(d.name.split("-")[2])
            os.kill(pid, 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (ValueError, IndexError, PermissionError, OSError):
            continue


def track_take(take: Take, threads: int = 1, report: Callable[..., None] | None = None) -> dict:
    """Track one take into a scratch folder, as ``hybridtrack track`` would, and return
    ``{"files": {relative path: bytes}, "error": message or "", "pid": int}``. Bad input is
    returned as the error (with the files the failed run left, as ``track`` leaves them).

    ``report(event, **values)`` hears ``("started", pid=)``, then ``("frames", frames_done=,
    elapsed=, frames_total=)`` once the sequence is open and every :data:`REPORT_SECONDS` while
    the take runs."""
    from .api import track_sequence
    from .sequence import Sequence

    report = report or (lambda event, **values: None)
    pid = os.getpid()
    root = Path(tempfile.gettempdir())
    _remove_stale_scratch(root)
    scratch = Path(tempfile.mkdtemp(prefix=f"hybridtrack-batch-{pid}-", dir=root))
    out = scratch / take.name
    t0 = time.perf_counter()
    stop_watch = threading.Event()
    total = None

    def watch() -> None:
        # frames.jsonl gets one line per finished frame (TrackWriter flushes each): count the
        # new lines since the last look.
        done = offset = 0
        while not stop_watch.wait(REPORT_SECONDS):
            try:
                with open(out / "frames.jsonl", "rb") as f:
                    f.seek(offset)
                    chunk = f.read()
            except OSError:
                chunk = b""
            done, offset = done + chunk.count(b"\n"), offset + len(chunk)
            report("frames", frames_done=done, elapsed=time.perf_counter() - t0, frames_total=total)

    watcher = threading.Thread(target=watch, name="hybridtrack-batch-report", daemon=True)
    error = ""
    try:
        try:
            report("started", pid=pid)
            seq = Sequence.open(take.sequence)
            start, stop = take.frames
            stop = seq.n_frames if stop is None else min(stop, seq.n_frames)
            total = max(stop - start, 0)
            report("frames", frames_done=0, elapsed=time.perf_counter() - t0, frames_total=total)
            watcher.start()
            track_sequence(seq, take.model, out, **take.track_arguments(threads))
        except HybridTrackError as exc:
            error = str(exc)
        except Exception as exc:  # a bug must not stop the other takes: record it with the take
            error = f"{type(exc).__name__}: {exc}"
        finally:
            stop_watch.set()
            if watcher.is_alive():
                watcher.join()
        files = _read_tree(out) if out.is_dir() else {}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {"files": files, "error": error, "pid": pid}


class _Board:
    """A Ray actor the workers report to and the driver reads: per take, its attempts, worker
    pid and node, frames done and total, seconds since it started."""

    def __init__(self):
        import hybridtrack

        self.takes: dict[str, dict] = {}
        self.version = hybridtrack.__version__

    def hybridtrack_version(self) -> str:
        return self.version

    def started(self, name: str, pid: int, node: str) -> None:
        attempt = self.takes.get(name, {}).get("attempt", 0) + 1
        self.takes[name] = {"attempt": attempt, "pid": pid, "node": node, "frames_done": 0,
                            "frames_total": None, "elapsed": 0.0}

    def frames(self, name: str, frames_done: int, elapsed: float, frames_total: int | None) -> None:
        if name in self.takes:
            self.takes[name].update(frames_done=frames_done, elapsed=elapsed, frames_total=frames_total)

    def snapshot(self) -> dict:
        return self.takes


def _ray_task(take: Take, threads: int, board) -> dict:
    """The body of the Ray task: :func:`track_take` reporting to ``board``."""
    import ray

    node = ray.util.get_node_ip_address()

    def report(event, **values):
        if event == "started":
            board.started.remote(take.name, values["pid"], node)
        else:
            board.frames.remote(take.name, values["frames_done"], values["elapsed"], values["frames_total"])

    return track_take(take, threads, report)


# -- the driver -------------------------------------------------------------------------------
def import_ray():
    """The ``ray`` module, or a :class:`MissingDependencyError` that says how to install it."""
    try:
        import ray
    except ImportError:
        raise MissingDependencyError(f"batch runs on Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def _first_line(exc: BaseException) -> str:
    """What went wrong, in one line: a wrapped Python error's last line if there is one (Ray
    puts the remote traceback in its message), else the first."""
    import re

    lines = [ln.strip() for ln in re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).splitlines() if ln.strip()]
    if not lines:
        return type(exc).__name__
    errors = [ln for ln in lines if re.match(r"^[A-Za-z_][\w.]*(Error|Exception|Interrupt)\b", ln)]
    return errors[-1] if errors else lines[0]


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast, with a clear message, when nothing listens at ``HOST:PORT`` (Ray itself would
    keep retrying for minutes)."""
    import socket

    hostport = address.split("://", 1)[-1]
    if address == "auto" or ":" not in hostport:
        return
    host, _, port = hostport.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except ValueError:
        raise ClusterError(f"--address {address}: expected auto, HOST:PORT or ray://HOST:PORT") from None
    except OSError as exc:
        raise ClusterError(f"cannot join the Ray cluster at {address}: nothing answers there ({exc}); start one with "
                           "'ray start --head' on that machine") from None


def _version() -> str:
    import hybridtrack

    return hybridtrack.__version__


def _row_from_outputs(row: TakeRow, files: Mapping[str, bytes]) -> None:
    """Fill ``row`` from a take's ``summary.json`` and ``track.npz``."""
    summary = json.loads(files["summary.json"]) if "summary.json" in files else {}
    row.frames = int(summary.get("frames_done", 0))
    row.seconds = float(summary.get("timing", {}).get("wall_seconds", math.nan))
    row.reinitialisations = summary.get("reinitialisations")
    row.metrics = summary.get("metrics", {}) or {}
    if "track.npz" in files:
        with np.load(io.BytesIO(files["track.npz"]), allow_pickle=False) as z:
            d = np.asarray(z["distance"], dtype=float)
        row.mean_distance = float(np.mean(d[np.isfinite(d)])) if np.isfinite(d).any() else math.nan


def _install(out: Path, name: str, files: Mapping[str, bytes]) -> None:
    """Write a take's files to ``out/name`` whole: into a hidden folder, then renamed into place."""
    final, incoming, old = out / name, out / f".{name}.incoming", out / f".{name}.old"
    shutil.rmtree(incoming, ignore_errors=True)
    for rel, data in files.items():
        p = incoming / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    incoming.mkdir(parents=True, exist_ok=True)
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
        incoming.rename(final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        incoming.rename(final)


def write_tables(out, rows: list[TakeRow], wall_seconds: float | None = None) -> tuple[Path, Path]:
    """``out/batch.csv`` and ``out/batch.md``: one row per take (:data:`TABLE_COLUMNS`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records = [r.to_dict() for r in rows]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(records)
    csv_path, md_path = out / "batch.csv", out / "batch.md"
    tmp = out / ".batch.csv.tmp"
    tmp.write_text(buf.getvalue())
    tmp.replace(csv_path)
    counts = {s: sum(r.status == s for r in rows) for s in ("done", "skipped", "failed", "interrupted", "running", "pending")}
    frames = sum(r.frames for r in rows if r.status in ("done", "skipped"))
    lines = ["# Batch", "", f"{len(rows)} takes: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n)
             + f"; {frames} frames tracked" + (f" in {_clock(wall_seconds)} wall clock" if wall_seconds else "") + ".", "",
             "seconds: the take's wall clock; mean_D: the mean distance term D per frame (Eqs 30-31); "
             "metrics (mm, deg) where the take has ground truth.", "",
             "| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    for rec in records:
        lines.append("| " + " | ".join(str(rec[c]).replace("|", "\\|") for c in TABLE_COLUMNS) + " |")
    tmp = out / ".batch.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(md_path)
    return csv_path, md_path


def _progress(rows: list[TakeRow], board: dict, t0: float) -> BatchProgress:
    running = tuple(RunningTake(r.take.name, b["attempt"], b["pid"], b["node"], b["frames_done"], b["frames_total"],
                                b["elapsed"])
                    for r in rows if r.status == "running" and (b := board.get(r.take.name)))
    rate = sum(t.frames_per_second for t in running)
    known = [b["frames_total"] for b in board.values() if b.get("frames_total") is not None]
    known += [r.frames for r in rows if r.status in ("done", "skipped") and r.take.name not in board]
    mean_total = float(np.mean(known)) if known else None
    left = 0.0
    for r in rows:
        if r.status not in ("pending", "running"):
            continue
        b = board.get(r.take.name)
        total = b["frames_total"] if b and b["frames_total"] is not None else mean_total
        if total is None:
            left = math.nan
            break
        left += max(total - (b["frames_done"] if b and r.status == "running" else 0), 0)
    eta = left / rate if rate > 0 and np.isfinite(left) else (0.0 if left == 0 else None)
    return BatchProgress(total=len(rows), done=sum(r.status in ("done", "skipped") for r in rows),
                         failed=sum(r.status == "failed" for r in rows), running=running, frames_per_second=rate,
                         eta_seconds=eta, elapsed=time.perf_counter() - t0)


def run_batch(takes: list[Take], out, config: BatchConfig | None = None,
              on_progress: Callable[[BatchProgress], None] | None = None) -> BatchReport:
    """Track every take on Ray and write ``out/<take>/`` (as ``hybridtrack track`` would),
    ``out/batch.csv`` and ``out/batch.md``; returns the :class:`BatchReport`.

    Uses the Ray the process is already connected to, if any; otherwise starts a local one
    (``config.address`` None) or joins ``config.address``, and shuts it down at the end.
    ``on_progress(BatchProgress)`` is called every ``config.poll_seconds``. A Ctrl-C cancels the
    running takes, marks them interrupted in the tables and re-raises; finished takes stay.
    """
    config = config or BatchConfig()
    ray = import_ray()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows = [TakeRow(t) for t in takes]
    for row in rows:
        folder = out / row.take.name
        if config.resume and take_is_complete(folder):
            row.status = "skipped"
            _row_from_outputs(row, {n: (folder / n).read_bytes() for n in ("summary.json", "track.npz")
                                    if (folder / n).is_file()})
    todo = [r for r in rows if r.status == "pending"]
    write_tables(out, rows)
    if not todo:
        return BatchReport(out, rows, time.perf_counter() - t0)

    started_here = not ray.is_initialized()
    if started_here:
        import logging

        options = dict(log_to_driver=False, logging_level=logging.WARNING, include_dashboard=False)
        if config.address is None:
            ray.init(address="local", num_cpus=config.cpus or os.cpu_count() or 1, **options)
        else:
            _check_reachable(config.address)
            try:
                ray.init(address=config.address, **options)
            except Exception as exc:  # Ray raises ConnectionError, RuntimeError, AuthenticationError, ...
                raise ClusterError(f"cannot join the Ray cluster at {config.address}: {_first_line(exc)}") from None
    from ray.exceptions import RayError

    pending: dict = {}
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if config.threads_per_take > cpus:
            raise InputDataError(f"--threads-per-take {config.threads_per_take} is more than the cluster's {cpus:g} CPUs: "
                                 "no take could ever start")
        try:  # the first worker to start shows whether the cluster can run hybridtrack at all
            board = ray.remote(num_cpus=0)(_Board).remote()
            version = ray.get(board.hybridtrack_version.remote())
        except (RayError, ImportError) as exc:
            raise ClusterError(f"the Ray workers cannot run hybridtrack ({_first_line(exc)}): install this hybridtrack "
                               f"({_version()}) and its dependencies on every node of the cluster") from None
        if version != _version():
            raise ClusterError(f"the Ray workers run hybridtrack {version}, this driver {_version()}: install the same "
                               "version on every node (the outputs would not be those of this 'track')")
        task = ray.remote(_ray_task).options(num_cpus=config.threads_per_take, max_retries=config.max_retries,
                                             retry_exceptions=False)
        for row in todo:
            pending[task.remote(row.take, config.threads_per_take, board)] = row
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=config.poll_seconds)
            snapshot = ray.get(board.snapshot.remote())
            for row in pending.values():
                if row.take.name in snapshot:
                    row.status = "running"
            for ref in ready:
                row = pending.pop(ref)
                row.attempts = snapshot.get(row.take.name, {}).get("attempt", 1)
                try:
                    result = ray.get(ref)
                except RayError as exc:
                    row.status = "failed"
                    row.error = f"{type(exc).__name__} after {row.attempts} attempts: {_first_line(exc)}"
                else:
                    if result["files"]:
                        _install(out, row.take.name, result["files"])
                    _row_from_outputs(row, result["files"])
                    complete = "summary.json" in result["files"] and json.loads(result["files"]["summary.json"]).get("complete")
                    row.status = "done" if complete and not result["error"] else "failed"
                    row.error = result["error"] if row.status == "failed" else ""
                    if row.status == "failed" and not row.error:
                        row.error = "the run did not complete"
                write_tables(out, rows)
            if on_progress:
                on_progress(_progress(rows, snapshot, t0))
    except KeyboardInterrupt:
        for ref, row in pending.items():
            ray.cancel(ref, force=True)
            row.status, row.error = "interrupted", "the batch was interrupted before this take finished"
        write_tables(out, rows, time.perf_counter() - t0)
        raise
    finally:
        if started_here:
            ray.shutdown()
    wall = time.perf_counter() - t0
    write_tables(out, rows, wall)
    return BatchReport(out, rows, wall)


__all__ = ["Take", "BatchConfig", "TakeRow", "RunningTake", "BatchProgress", "BatchReport", "INSTALL_HINT",
           "MANIFEST_COLUMNS", "TABLE_COLUMNS", "collect_takes", "read_manifest", "track_take", "take_is_complete",
           "run_batch", "write_tables", "import_ray"]
