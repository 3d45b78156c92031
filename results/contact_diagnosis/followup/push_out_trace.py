import numpy as np
from eadex.demo import builtin
from eadex.demo.quality import resolve_penetration, DemoGeometry
from eadex.demo.builtin import PENETRATION_ALLOWED
from eadex import objects
ocfg = objects.get("box")
d = builtin.build("allegro", "box", check_penetration=False, variant="capture")
geo = DemoGeometry(d, ocfg)
T = d.num_frames
depth, push = geo.reference_depth(np.arange(T), np.zeros((T, 2, 3)))
print("depth shape", depth.shape, "left depth p50/p90 mm", np.percentile(depth[:, 0]*1000, [50, 90]))
print("left push dir median", np.median(push[:, 0], axis=0))
d2, sh = resolve_penetration(d, ocfg, PENETRATION_ALLOWED)
print("allowed", PENETRATION_ALLOWED)
for t in range(0, T, 20):
    print(t, "depth mm %.1f" % (depth[t, 0]*1000), "push", np.round(push[t, 0], 2), "shift mm", np.round(sh[t, 0]*1000, 1))
