"""The paired result of PROTOCOL.md: python results/train_speed/paired_native/result.py"""

import csv
from pathlib import Path

from eadex.stats import t_interval

HERE = Path(__file__).resolve().parent


def ratio(run: str) -> float:
    rows = list(csv.DictReader(open(HERE / run / "train_speed.csv")))
    (row,) = [r for r in rows if r["backend"] == "mujoco" and int(r["num_envs"]) == 64]
    return float(row["ppo_over_raw"])


pairs = [(ratio(f"native_{i}"), ratio(f"numpy_{i}")) for i in range(1, 5) if (HERE / f"numpy_{i}").is_dir()]
for i, (a, b) in enumerate(pairs, 1):
    print(f"pair {i}: C {a:.3f}  numpy {b:.3f}  C - numpy {a - b:+.3f}")
for name, xs in (
    ("C", [a for a, _ in pairs]),
    ("numpy", [b for _, b in pairs]),
    ("C - numpy", [a - b for a, b in pairs]),
):
    m, lo, hi = t_interval(xs)
    print(f"{name}: {m:.3f} [{lo:.3f}, {hi:.3f}] ({len(xs)} runs)")
