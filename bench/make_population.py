"""Write the population skeleton table the package ships (python/hybridtrack/_population_table.py)
from ../shared/data/mocap, and print every actor's normalised skeleton (per dataset: how the
formats place the 15 joints).

    python bench/make_population.py [--check] [--out python/hybridtrack/_population_table.py]

The bench's test actors (CMU 07, HDM05 bd, CMU 135) are held out, and so is Bandai Namco's
skeleton (hybridtrack.population.EXCLUDED says why); every actor is printed. ``--check``: write
nothing, fail if the committed table differs from what the data gives.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data" / "mocap").resolve()
sys.path.insert(0, str(ROOT / "python"))

KEYS = ("torso", "head", "thigh", "shank", "upper_arm", "forearm", "shoulder_width", "shoulder_forward",
        "shoulder_height", "hip_width", "hip_forward", "hip_height")


def skeleton_row(body) -> dict:
    """A skeleton's main dimensions divided by its stature, x 1000 (the hip height as the hips'
    depth below the pelvis joint)."""
    from hybridtrack.population import stature

    L, S = body.lengths, stature(body)
    v = {"torso": L[0], "head": L[9], "thigh": 0.5 * (L[5] + L[7]), "shank": 0.5 * (L[6] + L[8]),
         "upper_arm": 0.5 * (L[1] + L[3]), "forearm": 0.5 * (L[2] + L[4]),
         "shoulder_width": body.r_shoulder[0] - body.l_shoulder[0],
         "shoulder_forward": 0.5 * (body.r_shoulder[1] + body.l_shoulder[1]),
         "shoulder_height": 0.5 * (body.r_shoulder[2] + body.l_shoulder[2]),
         "hip_width": body.r_hip[0] - body.l_hip[0], "hip_forward": 0.5 * (body.r_hip[1] + body.l_hip[1]),
         "hip_height": -0.5 * (body.r_hip[2] + body.l_hip[2])}
    return {"stature": S, **{k: 1000.0 * x / S for k, x in v.items()}}


def table_source(stats) -> str:
    mean = ",\n    ".join(", ".join(f"{x:.6f}" for x in stats.mean[i:i + 6]) for i in range(0, len(stats.mean), 6))
    sd = ",\n    ".join(f"{k!r}: {v:.4f}" for k, v in stats.sd.items())
    return (f'"""The population skeleton (hybridtrack.population): written by ``python bench/make_population.py``\n'
            f'from ../shared/data/mocap; do not edit. Actors: {", ".join(stats.actors)}."""\n\n'
            f"ACTORS = {stats.actors!r}\n"
            f"#: The mean normalised symmetric skeleton: BodyDimensions.to_array() without the model entry, / stature.\n"
            f"MEAN = (\n    {mean},\n)\n"
            f"#: The actors' mean stature (mm).\nSTATURE_MM = {stats.stature_mm:.1f}\n"
            f"#: The spread of each factor's coordinate among the actors (log ratios; offsets in mm).\n"
            f"SD = {{\n    {sd},\n}}\n")


def main(argv=None) -> int:
    from hybridtrack.population import ACTORS, EXCLUDED, HELD_OUT, actor_skeleton, population_statistics, symmetric

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "python" / "hybridtrack" / "_population_table.py"))
    ap.add_argument("--check", action="store_true", help="fail if the committed table is not what the data gives")
    args = ap.parse_args(argv)
    if not DATA.exists():
        sys.exit(f"the mocap data is not at {DATA}")
    print("| actor | use | stature mm | " + " | ".join(KEYS) + " |")
    print("|---|---|---|" + "---|" * len(KEYS))
    for name, takes in ACTORS.items():
        r = skeleton_row(symmetric(actor_skeleton(DATA, takes)))
        use = "held out" if name in HELD_OUT else ("excluded" if name in EXCLUDED else "population")
        print(f"| {name} | {use} | {r['stature']:.0f} | " + " | ".join(f"{r[k]:.1f}" for k in KEYS) + " |")
    stats = population_statistics(DATA)
    from hybridtrack.population import body_from_normalised

    r = skeleton_row(body_from_normalised(stats.mean, stats.stature_mm))
    print(f"| **population mean** | | {r['stature']:.0f} | " + " | ".join(f"{r[k]:.1f}" for k in KEYS) + " |")
    print("\nfactor spreads among the population's actors:", {k: round(v, 4) for k, v in stats.sd.items()})
    text = table_source(stats)
    out = Path(args.out)
    if args.check:
        if not out.exists() or out.read_text() != text:
            print(f"{out} differs from what {DATA} gives: rerun python bench/make_population.py", file=sys.stderr)
            return 1
        print(f"{out} is up to date")
        return 0
    out.write_text(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
