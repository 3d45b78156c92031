# EaDexEnv.step (aot, 1 env) with a timer between its top-level statements (a copy of its source, exec-ed), mean of 3000 steps; run from the repo root:
#   python results/env_overhead/in_sequence/lines.py mujoco|pybullet|sapien
import sys, time, inspect, textwrap, collections
sys.path.insert(0, "benchmarks")
import _common as C
import torch
import eadex.env as E
from eadex.env import EaDexEnv
src = textwrap.dedent(inspect.getsource(EaDexEnv.step))
lines = src.splitlines()
# instrument top-level statements of body
out=[]; k=0
for ln in lines:
    if ln.startswith("@"): continue
    out.append(ln)
body_start = [i for i,l in enumerate(out) if l.startswith("def ")][0]
new=[out[body_start]]
import re
for l in out[body_start+1:]:
    if re.match(r"^    \S", l) and not l.strip().startswith(('"""',')',']','}')) and not l.strip().startswith(("else","elif")):
        k+=1; new.append(f"    _T.append(({k}, _pc()))")
    new.append(l)
new.insert(1, "    _T=_TT; _T.clear(); _pc=time.perf_counter_ns")
code="\n".join(new).replace("return obs,", "_T.append((999,_pc())); return obs,")
g=dict(E.__dict__); g["time"]=time; g["_TT"]=[]
exec(code, g)
demo = C.load_demo("allegro", "box", "builtin")
env = EaDexEnv(backend=sys.argv[1], hand="allegro", object="box", demo=demo, compile_step="aot", seed=0)
step = E._plain_tensors(g["step"])
env.reset(); a=torch.zeros(1, env.action_dim)
acc=collections.defaultdict(float); N=3000
for i in range(N+50):
    step(env,a)
    if i>=50:
        T=g["_TT"]
        for (k1,t1),(k2,t2) in zip(T,T[1:]): acc[k1]+=(t2-t1)/1e3/N
for ln_i,l in enumerate(new):
    m=re.match(r"    _T.append\(\((\d+)", l)
    if m: print(f"{acc[int(m.group(1))]:7.1f} us  {new[ln_i+1].strip()[:90]}")
print("total", sum(acc.values()))
t0=time.perf_counter()
for _ in range(2000): env.step(a)
print("env.step", (time.perf_counter()-t0)/2000*1e6)
