"""Build comparison demos into results/contact_diagnosis/out (no cache writes under /work/main; cache is ~/.cache/eadex)."""
import time, numpy as np
from eadex.demo import builtin
for variant, pen in (("capture", False), ("oracle", True), ("oracle", False)):
    t = time.time()
    d = builtin.build("allegro", "box", check_penetration=pen, variant=variant)
    p = f"results/contact_diagnosis/out/demo_{variant}_{'pushed' if pen else 'unpushed'}.npz"
    d.save(p)
    print(p, f"{time.time()-t:.1f}s", d.meta["quality"].get("notes"), "pen_max_mm", d.meta["quality"].get("penetration_max_mm"), flush=True)
