"""How far the packaged builtin_box capture sequence moved when the scripted left hand moved off the wall: the
captured (fitted) wrist translation and pose parameters per hand, the regenerated data against ``git show REV``'s.
Usage: python capture_change.py REV (the commit before the regeneration)."""
import pathlib, shutil, subprocess, sys, tempfile

import numpy as np
from eadex.demo.builtin import DATA_DIR, read_raw

rev = sys.argv[1]
old_dir = pathlib.Path(tempfile.mkdtemp())
for name in ("builtin_box.mano.npy", "builtin_box.object.npy", "builtin_box.egocam.dist.npy", "misc.json"):
    (old_dir / name).write_bytes(subprocess.check_output(["git", "show", f"{rev}:eadex/demo/data/{name}"]))
old, new = read_raw(old_dir, "builtin_box"), read_raw(DATA_DIR, "builtin_box")
shutil.rmtree(old_dir)
for side in ("right", "left"):
    a, b = getattr(old, side), getattr(new, side)
    dt = 1000 * np.linalg.norm(a.trans - b.trans, axis=1)
    dp = np.abs(a.pose - b.pose).max(axis=1)
    print(f"{side}: captured wrist translation moved (mm) p50 {np.median(dt):.2f} p90 {np.percentile(dt, 90):.2f} "
          f"max {dt.max():.2f}; largest pose-parameter change per frame (rad) p50 {np.median(dp):.3f}")
