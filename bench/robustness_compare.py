"""Compare hybrid variants' runs of bench/robustness.py against a reference run: accuracy per
cell and the CPU ratios against icp (issue 12's time target).

    python bench/robustness_compare.py REF.json NAME=VARIANT.json [NAME=VARIANT.json ...] [--out FILE.md]

Each JSON is a ``bench/robustness.py --methods hybrid,icp`` result (``--tag``), every one over the
same cells; a variant is typically the same command with ``--hybrid '{...}'``. Per variant: the
largest change of hybrid's MPJPE (mean over seeds) over the cells and which cells moved by more
than 0.1 mm, hybrid's runs whose per-frame errors are unchanged (bit-identical tracks, to the
0.1 mm the JSON keeps), and hybrid/icp CPU: the whole take (initialisation included), the first
(initialising) step and the frames after it, median and worst over the cells.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from _report import report  # bench/_report.py: this script's folder is first on sys.path


def ratios(runs: dict, key: str) -> np.ndarray:
    return np.array([v["hybrid"][key][0] / v["icp"][key][0] for v in runs.values()])


def compare(ref: dict, var: dict) -> dict:
    keys = [k for k in ref if k in var]
    if len(keys) != len(ref):
        raise SystemExit(f"the variant lacks {len(ref) - len(keys)} of the reference's cells (an unfinished run?)")
    delta = {k: var[k]["hybrid"]["mpjpe"][0] - ref[k]["hybrid"]["mpjpe"][0] for k in keys}
    same = sum(a["errors"] == b["errors"] for k in keys
               for a, b in zip(ref[k]["hybrid"]["per_seed"], var[k]["hybrid"]["per_seed"]))
    total = sum(len(ref[k]["hybrid"]["per_seed"]) for k in keys)
    out = {"max_delta": max(delta.values(), key=abs), "worst_cell": max(delta, key=lambda k: abs(delta[k])),
           "moved": sorted((k for k in keys if abs(delta[k]) > 0.1), key=lambda k: -abs(delta[k])),
           "delta": delta, "identical": f"{same}/{total}"}
    for key in ("cpu", "cpu_init", "cpu_track"):
        r = ratios(var, key)
        out[key] = (float(np.median(r)), float(r.max()))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ref")
    ap.add_argument("variants", nargs="+", help="NAME=path.json")
    ap.add_argument("--out", default="")
    args = ap.parse_args(argv)
    ref = json.loads(Path(args.ref).read_text())
    lines = [f"Reference: `{ref['args']}`", "",
             "| variant | hybrid runs bit-identical | largest MPJPE change (cell) | cells moved > 0.1 mm | "
             "CPU ratio, whole take: median / worst | first step | frames after it |", "|---|---|---|---|---|---|---|"]
    rows = [("reference", ref)] + [(v.rsplit("=", 1)[0], json.loads(Path(v.rsplit("=", 1)[1]).read_text()))
                                  for v in args.variants]
    for name, var in rows:
        c = compare(ref["runs"], var["runs"])
        moved = ", ".join(f"{k.replace('|', ' ')} {c['delta'][k]:+.2f}" for k in c["moved"][:6])
        more = f" (+{len(c['moved']) - 6} more)" if len(c["moved"]) > 6 else ""
        lines.append(f"| {name} | {c['identical']} | {c['max_delta']:+.2f} ({c['worst_cell'].replace('|', ' ')}) | "
                     f"{len(c['moved'])}{': ' + moved + more if moved else ''} | {c['cpu'][0]:.2f} / {c['cpu'][1]:.2f} | "
                     f"{c['cpu_init'][0]:.2f} / {c['cpu_init'][1]:.2f} | {c['cpu_track'][0]:.2f} / {c['cpu_track'][1]:.2f} |")
    report(lines, args.out or None)


if __name__ == "__main__":
    main()
