"""``hybridtrack batch TAKES --model MODEL --out DIR``: track many takes on Ray (local by default)."""

from __future__ import annotations

import sys
from pathlib import Path

from .common import non_negative_int, parse_frames, positive_int


def add_parser(sub):
    from ..proposals import PROPOSALS

    p = sub.add_parser(
        "batch", help="track many takes at once on a Ray cluster (a local one by default)",
        description="Track every take in TAKES as 'hybridtrack track' would, in parallel on Ray, writing DIR/<take>/ "
                    "and DIR/batch.csv + DIR/batch.md. Needs the optional extra: pip install 'hybridtrack[cluster]'.")
    p.add_argument("takes", nargs="+", metavar="TAKES",
                   help="sequence folders, a quoted glob ('takes/*'), or a manifest CSV with a header naming "
                        "sequence and any of name, model, body, frames, method, particles, seed (one take per row)")
    p.add_argument("--model", metavar="MODEL", help="motion prior from 'hybridtrack train' (a manifest row may give its own)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: DIR/<take>/ per take, DIR/batch.csv, DIR/batch.md")
    p.add_argument("--method", choices=tuple(PROPOSALS), default="hybrid")
    p.add_argument("--particles", type=positive_int, default=None, help="particles (default 40 hybrid, 1000 pf, 200 apf)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", type=parse_frames, default=(0, None), metavar="A:B", help="frame range of every take")
    p.add_argument("--body", metavar="FILE", help="body dimensions JSON overriding the model's")
    p.add_argument("--overlays", type=positive_int, metavar="EVERY", help="write an overlay PNG every EVERY frames")
    p.add_argument("--plots", action="store_true", help="write joint-angle plots against the ground truth")
    p.add_argument("--threads-per-take", type=positive_int, default=1, metavar="T",
                   help="threads (and Ray CPUs) per take (default 1: as many takes at once as CPUs)")
    p.add_argument("--address", metavar="ADDR",
                   help="join a running Ray cluster: auto, HOST:PORT or ray://HOST:PORT (default: start a local Ray)")
    p.add_argument("--cpus", type=positive_int, default=None, help="CPUs of the local Ray (default: all cores)")
    p.add_argument("--resume", action="store_true", help="skip takes whose DIR/<take>/summary.json says complete")
    p.add_argument("--max-retries", type=non_negative_int, default=3, metavar="K",
                   help="start a take again up to K times when its worker process dies (default 3)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p


class _ProgressLine:
    """The batch's progress on stderr: one line rewritten in place on a terminal, else a line
    each time a take starts, finishes or fails."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.last = None

    def __call__(self, progress) -> None:
        if not self.enabled:
            return
        if self.tty:
            sys.stderr.write("\r" + progress.line() + "  ")
            sys.stderr.flush()
            return
        key = (progress.done, progress.failed, len(progress.running))
        if key != self.last:
            self.last = key
            print(progress.line(), file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def run(args) -> int:
    from ..batch import BatchConfig, collect_takes, import_ray, run_batch

    import_ray()  # the install hint before any other work
    takes = collect_takes(args.takes, model=args.model, method=args.method, particles=args.particles, seed=args.seed,
                          frames=args.frames, body=args.body, overlays=args.overlays, plots=args.plots)
    config = BatchConfig(threads_per_take=args.threads_per_take, address=args.address, cpus=args.cpus,
                         resume=args.resume, max_retries=args.max_retries)
    line = _ProgressLine(not args.quiet)
    try:
        report = run_batch(takes, args.out, config, on_progress=line)
    except KeyboardInterrupt:
        line.close()
        print(f"hybridtrack batch: interrupted; finished takes are complete in {Path(args.out).resolve()}, "
              "rerun with --resume to do the rest", file=sys.stderr)
        return 130
    line.close()
    done, skipped, failed = report.count("done"), report.count("skipped"), report.count("failed")
    print(f"{len(report.rows)} takes: {done} tracked, {skipped} done earlier, {failed} failed; {report.frames} frames in "
          f"{report.wall_seconds:.1f} s ({report.takes_per_hour:.0f} takes/hour)")
    for row in report.rows:
        if row.status == "failed":
            print(f"  {row.take.name}: {row.error}", file=sys.stderr)
    print(f"outputs in {Path(args.out).resolve()} (batch.csv, batch.md)")
    return 1 if failed else 0
