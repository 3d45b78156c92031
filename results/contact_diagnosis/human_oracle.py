import numpy as np
from eadex.demo import builtin
from eadex.demo.arctic import read_raw
from eadex.demo.retarget import human_from_sequence, part_samples
from eadex.demo.contacts import capsules, _segment_distance
from eadex import objects
ocfg = objects.get("box")
for variant in ("oracle",):
    seq = read_raw(builtin.DATA_DIR, builtin.sequence_name("box", variant))
    human = human_from_sequence(seq, ocfg); fr = human.frames(); samples = part_samples(ocfg)
    for side in ("left", "right"):
        hc = human.contacts[side]; kp = human.keypoints[side]; dm = []
        for pi in (0, 1):
            loc = np.einsum("tji,tkj->tki", fr.rot[:, pi], kp - fr.pos[:, pi, None]); a, b, rad, link = capsules(loc)
            for t in range(len(kp)):
                js = np.nonzero(hc.part[t] == pi)[0]
                if len(js):
                    d = _segment_distance(samples[pi], a[t], b[t]) - rad
                    dm += [d[:, link == j].min() for j in js]
        dm = np.array(dm); n = (hc.part >= 0).sum(1)
        print(variant, side, "links/frame median", np.median(n), "dist p10,50,90 (m)", np.round(np.percentile(dm, [10, 50, 90]), 4).tolist(),
              "frac<0", round(float(np.mean(dm < 0)), 2), "frac>5mm", round(float(np.mean(dm > 0.005)), 2))
