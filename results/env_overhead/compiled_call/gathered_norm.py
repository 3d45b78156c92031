# Record of "An index that TorchInductor gathered" in ../../../benchmarks/README.md. Run from the repo root:
#   python results/env_overhead/compiled_call/gathered_norm.py
# The contact reward's first step, ‖force‖ > min_force over the demo's contact links and the object
# parts, compiled on its own at 64 envs: the rows / columns as index tensors (what StepMath passed
# before a62d8e3) against the same range as a slice (eadex.rewards.torch_math.as_index).
import sys
import time
from pathlib import Path as _P

sys.path.insert(0, str(_P(__file__).resolve().parent))
import torch  # noqa: E402
from _capture import captured_post_step  # noqa: E402

env, args = captured_post_step(64)
force = args[3][0]  # (64, 44, 4, 3)
rows, cols = torch.arange(42), torch.arange(2)  # the demo's 42 contact links, the 2 object parts


def gathered():
    return torch.linalg.vector_norm(force[:, rows][:, :, cols], dim=-1) > 0.1


def sliced():
    return torch.linalg.vector_norm(force[:, 0:42, 0:2], dim=-1) > 0.1


def copied():  # the gather alone, no reduction over it
    return force[:, rows][:, :, cols]


for name, f in (("index tensors", gathered), ("slices", sliced), ("gather only", copied), ("index tensors", gathered)):
    c = torch.compile(f, dynamic=False)
    out = c()
    if out.dtype == torch.bool:
        assert torch.equal(out, gathered())
    best = 1e9
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(300):
            c()
        best = min(best, (time.perf_counter() - t) / 300 * 1e6)
    print(f"{name:14s} best of 5 x 300 hot calls: {best:.0f} us")
    torch._dynamo.reset()
