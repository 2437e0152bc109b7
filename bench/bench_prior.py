"""Fig 4: average reconstruction error of the VQPCA + HMM prior against the number of regions M,
for each motion class, and the choice of M and m.

    PYTHONPATH=python python bench/bench_prior.py

Training like the paper: 100 frames per class. The 120 Hz takes are taken at 60 Hz (every second
frame; HumanEva, the paper's data, is 60 Hz), so 100 frames span 1.7 s: about 1.5 gait cycles of
walking, 2.5 of jogging, several punches. Test sets, from the same subject:
walking = the rest of CMU 07_05, jogging = the other take of HDM05 actor bd, boxing = the rest of
CMU 135_06 (from frame 240, where the kata starts moving).

The error is Eq 9 averaged over frames, reported as the RMS per modelled entry in degrees,
sqrt(E / n) with n = 21 entries, and as E itself (rad^2). Each point is the mean over 3 seeds.
Also: the choice of m at M = 20, and (boxing) the held-out error against the training size.
Writes bench/results/prior_fig4.png and bench/results/prior_fig4.txt.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from hybridtrack.mocap import load_motion
from hybridtrack.prior import VQPCAPrior, select_n_regions

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / "../shared/data/mocap").resolve()
RESULTS = ROOT / "bench/results"
M_VALUES = (5, 10, 15, 20, 30, 40, 60, 80)
SEEDS = (0, 1, 2)
N_TRAIN = 100


def sets():
    walk = load_motion(DATA / "walking/07_05.amc").poses[::2]
    jog_a = load_motion(DATA / "jogging/HDM_bd_jogLeftCircle4StepsRstart_001_120.amc").poses[::2]
    jog_b = load_motion(DATA / "jogging/HDM_bd_jogLeftCircle4StepsRstart_002_120.amc").poses[::2]
    box = load_motion(DATA / "boxing/135_06.amc").poses[240::2]
    return {
        "walking": (walk[:N_TRAIN], walk[N_TRAIN:]),
        "jogging": (jog_a[:N_TRAIN], jog_b),
        "boxing": (box[:N_TRAIN], box[N_TRAIN:]),
    }


def rms_deg(e: float, n: int = 21) -> float:
    return float(np.degrees(np.sqrt(e / n)))


def main() -> int:
    if not DATA.is_dir():
        print(f"no mocap data at {DATA}", file=sys.stderr)
        return 1
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = sets()
    lines = ["Average reconstruction error (Eq 9) vs number of regions M, m = 3; RMS per modelled entry in degrees",
             "(train = the 100 training frames, test = held-out frames of the same subject); mean of seeds "
             + ", ".join(map(str, SEEDS)), ""]
    table = {}
    t0 = time.perf_counter()
    for cls, (train, test) in data.items():
        table[cls] = {}
        for M in M_VALUES:
            tr, te, its = [], [], []
            for s in SEEDS:
                p = VQPCAPrior(n_regions=M, n_dims=3, random_state=s).fit(train)
                tr.append(p.reconstruction_error(train))
                te.append(p.reconstruction_error(test))
                its.append(p.monitor_.n_iter)
            table[cls][M] = (float(np.mean(tr)), float(np.mean(te)), float(np.mean(its)))
    head = f"{'M':>4} " + " ".join(f"{c + ' train':>14} {c + ' test':>13}" for c in data) + "   EM iterations (w/j/b)"
    lines.append(head)
    for M in M_VALUES:
        row = f"{M:>4} " + " ".join(f"{rms_deg(table[c][M][0]):>14.3f} {rms_deg(table[c][M][1]):>13.3f}" for c in data)
        row += "   " + "/".join(f"{table[c][M][2]:.0f}" for c in data)
        lines.append(row)
    lines.append("")
    lines.append("the same in rad^2 (E itself):")
    for M in M_VALUES:
        lines.append(f"{M:>4} " + " ".join(f"{table[c][M][0]:>14.3g} {table[c][M][1]:>13.3g}" for c in data))

    # The choice of M: the elbow rule of select_n_regions on the training error (seed 0).
    lines.append("")
    lines.append("choice of M (select_n_regions, elbow: within 10 % of the whole drop), seed 0:")
    for cls, (train, _) in data.items():
        M, _ = select_n_regions(train, M_VALUES, random_state=0)
        lines.append(f"  {cls:<8} M = {M}")

    # The choice of m at M = 20: training and test error for m = 1..6.
    lines.append("")
    lines.append("choice of m at M = 20 (RMS deg, train / test, mean of seeds):")
    for cls, (train, test) in data.items():
        cells = []
        for m in range(1, 7):
            ps = [VQPCAPrior(n_regions=20, n_dims=m, random_state=s).fit(train) for s in SEEDS]
            cells.append(f"m={m}: {rms_deg(np.mean([p.reconstruction_error(train) for p in ps])):.2f}/"
                         f"{rms_deg(np.mean([p.reconstruction_error(test) for p in ps])):.2f}")
        lines.append(f"  {cls:<8} " + "  ".join(cells))
    # Generalisation against the training size: CMU 135_06 at 60 Hz from frame 240, test on its
    # last ~700 frames, M = 20 and 40, m = 3.
    box = load_motion(DATA / "boxing/135_06.amc").poses[240::2]
    test = box[800:]
    lines.append("")
    lines.append(f"boxing, training size (first N frames of 135_06 at 60 Hz) vs error on its last {len(test)} frames, m = 3:")
    for N in (100, 200, 400, 800):
        cells = []
        for M in (20, 40):
            ps = [VQPCAPrior(n_regions=M, n_dims=3, random_state=s).fit(box[:N]) for s in SEEDS]
            cells.append(f"M={M}: train {rms_deg(np.mean([p.reconstruction_error(box[:N]) for p in ps])):.2f}, "
                         f"test {rms_deg(np.mean([p.reconstruction_error(test) for p in ps])):.2f}")
        lines.append(f"  N={N:<4} " + "   ".join(cells))
    lines.append("")
    lines.append(f"total time {time.perf_counter() - t0:.1f} s")

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0))
    for cls, color in zip(data, ("tab:blue", "tab:orange", "tab:green")):
        axes[0].plot(M_VALUES, [rms_deg(table[cls][M][0]) for M in M_VALUES], "o-", color=color, label=cls)
        axes[1].plot(M_VALUES, [rms_deg(table[cls][M][1]) for M in M_VALUES], "s--", color=color, label=cls)
    axes[0].set_title("training set (100 frames at 60 Hz), as Fig 4")
    axes[1].set_title("held-out frames of the same subject")
    for ax in axes:
        ax.set_xlabel("number of regions M")
        ax.set_ylabel("avg reconstruction error (RMS deg per entry)")
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("VQPCA + HMM prior, m = 3 (mean of 3 seeds)", fontsize=10)
    fig.tight_layout()
    RESULTS.mkdir(parents=True, exist_ok=True)
    fig.savefig(RESULTS / "prior_fig4.png", dpi=120)
    (RESULTS / "prior_fig4.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {RESULTS / 'prior_fig4.png'} and {RESULTS / 'prior_fig4.txt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
