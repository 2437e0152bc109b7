"""The automatic calibration fix (hybridtrack.calibration_check.front_end_fix, as
``track --calibration-fix auto`` runs it) on Pose2Sim's demo over many frame subsets: 24 frames
moved by 0-7, 32 by 0-3, 50 by 0-1; the take's background (per-pixel mode) and the library's
default silhouettes. Writes bench/results/calibration_fix_subsets_real5.json. Needs the decoded
take of ``python bench/real_footage.py`` in bench/work/real_footage; run from the repository root:
``PYTHONPATH=python python bench/calibration_fix_subsets.py``."""
import sys, time, copy, json
sys.path.insert(0, 'bench')
import numpy as np
from pathlib import Path
from real_footage import CachedTake
from hybridtrack.sequence import Sequence
from hybridtrack.background import fit_from_take
from hybridtrack.silhouettes import SilhouetteConfig
from hybridtrack.calibration_check import front_end_fix, check_frames
seq = Sequence.open('bench/work/real_footage/demo')
take = CachedTake(seq, 1.0, Path('bench/work/real_footage/work'))
model, est = fit_from_take(take.camera_names, lambda i, n: take.read_camera(i, n)[0], take.n_frames, SilhouetteConfig(), None, 'x')
class FE: pass
fe = FE(); fe.sequence = take; fe.background = model
out = []
for n, offs in ((24, range(8)), (32, range(4)), (50, range(2))):
    for off in offs:
        t0 = time.process_time()
        fix = front_end_fix(fe, [f + off for f in check_frames(0, 100, n) if f + off < 100], 480)
        c3 = next(c for c in fix.checks if c.name == 'cam03')
        others = max(c.held_out_px for c in fix.checks if c.name != 'cam03')
        row = dict(n=n, offset=off, applied=fix.applied, shift=[round(v, 2) for v in c3.shift_px], held=round(c3.held_out_px, 2),
                   shifted=round(c3.held_out_shifted_px, 2), ratio=round(c3.held_out_px / others, 2),
                   gain=round(c3.held_out_px / c3.held_out_shifted_px, 2), cpu=round(time.process_time() - t0, 1))
        print(row, flush=True); out.append(row)
json.dump(out, open('bench/results/calibration_fix_subsets_real5.json', 'w'), indent=1)
