# Record of a measurement in ../../../benchmarks/README.md ("Inside the compiled call", AOTInductor). Run from the repo root:
#   python results/env_overhead/compiled_call/aoti_post_step.py 1
import sys, time
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parent))
import numpy as np, torch, mujoco
from _capture import captured_post_step
n = int(sys.argv[1])
env, args = captured_post_step(n)
print([type(x).__name__ for x in args])
f = env.math.post_step
from eadex.backends.device_view import StateTensors
import dataclasses
names=[x.name for x in dataclasses.fields(StateTensors)]
class M(torch.nn.Module):
    def forward(self, *a):
        st = StateTensors(*a[:len(names)])
        return f(st, *a[len(names):])
st0=args[0]
args_flat = tuple(getattr(st0, k) for k in names) + tuple(args[1:])
t = time.perf_counter()
ep = torch.export.export(M(), args_flat, strict=False)
print("export", round(time.perf_counter()-t,1))
t = time.perf_counter()
path = torch._inductor.aoti_compile_and_package(ep, package_path="/tmp/eadex_post_step.pt2")
print("aoti compile", round(time.perf_counter()-t,1))
runner = torch._inductor.aoti_load_package(path)
fA = torch.compile(f, dynamic=False); fA(*args)
o1, o2 = fA(*args), runner(*args_flat)
print(type(o2))
for k in o1:
    if isinstance(o1[k], torch.Tensor): assert torch.allclose(o1[k].double(), o2[k].double(), atol=1e-12, rtol=0), k
for name, fn, aa in (("compile", fA, args), ("aoti", runner, args_flat), ("compile", fA, args), ("aoti", runner, args_flat)):
    t = time.perf_counter()
    for _ in range(500): fn(*aa)
    print(name, f"{(time.perf_counter()-t)/500*1e6:.0f} us")
