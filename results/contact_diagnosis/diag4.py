"""Pre-push penetration, push-out shifts, and sim tracking during replay (allegro x box)."""
import numpy as np, torch, mujoco
from dataclasses import replace
from eadex.demo.retargeted import RetargetedDemo
from eadex.demo import builtin
from eadex.demo.quality import DemoGeometry
from eadex.env import EaDexEnv
from eadex.task import TaskConfig
from eadex.step_math import CONTACT_PARTS
from eadex import objects
ocfg = objects.get("box")
pushed = builtin.load("allegro", "box")
un = RetargetedDemo.load("results/contact_diagnosis/out/demo_capture_unpushed.npz")
dep, push = DemoGeometry(un, ocfg).reference_depth()
for s, side in enumerate(un.sides):
    print(f"unpushed reference penetration {side}: median {1000*np.median(dep[:,s]):.1f} mm p90 {1000*np.percentile(dep[:,s],90):.1f} max {1000*dep[:,s].max():.1f};"
          f" median push dir {np.round(np.median(push[:,s],0),2).tolist()}")
wc = [list(range(0, 3)), None]
# wrist shift actually applied = qpos difference on the wrist translation columns
diff = pushed.qpos - un.qpos
nz = np.abs(diff).max(0) > 1e-9
print("columns changed by push-out:", np.nonzero(nz)[0].tolist(), " |shift| per changed triple median (mm):",
      [round(1000*float(np.median(np.linalg.norm(diff[:, c:c+3], axis=1))),1) for c in np.nonzero(nz)[0][::3]],
      " p90:", [round(1000*float(np.percentile(np.linalg.norm(diff[:, c:c+3], axis=1), 90)),1) for c in np.nonzero(nz)[0][::3]])
print("contact_pos/part identical after push-out:", np.array_equal(pushed.contact_pos, un.contact_pos), np.array_equal(pushed.contact_part, un.contact_part))

# deepest links at the unpushed reference (MuJoCo contact.dist) for the left hand
cfg0 = replace(TaskConfig(), init_noise=0.0, init_wrist_pos_noise=0.0, init_wrist_rot_noise=0.0, object_xy_range=0.0, object_yaw_range=0.0)
kin = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=un, num_envs=1, mode="replay", config=cfg0)
m = kin.sim.model; b = kin.sim._b
inv = {v: k for k, v in b.body_ids.items()}
part_b = {b.body_ids[p] for p in CONTACT_PARTS}
worst = {}
for f in range(0, kin.demo.num_frames, 4):
    kin.sim.set_state(kin._demo_state(np.array([f]), np.array([0])), np.array([0]))
    d = kin.sim._datas[0]
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom[0]], m.geom_bodyid[c.geom[1]]
        if (b1 in part_b) ^ (b2 in part_b):
            h = inv.get(b2 if b1 in part_b else b1, "?")
            worst.setdefault(h, []).append(c.dist)
print("unpushed reference, deepest MuJoCo contact.dist per hand link (mm, min over sampled frames; count):")
for h, v in sorted(worst.items(), key=lambda kv: min(kv[1]))[:10]:
    print(f"   {h:22s} {1000*min(v):7.1f}  n={len(v)}")

# sim tracking during the replay of the default (pushed) demo
for name, dm in (("pushed(default)", pushed), ("unpushed", un)):
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=dm, num_envs=1, mode="replay", config=cfg0)
    env.reset()
    L = env.demo.contact_links; rows, cols = env.math.contact_rows, env.math.contact_cols
    side_of = np.array([l.split("/")[0] for l in L])
    kpl = env._kp_links; kside = np.array([k.split("/")[0] for k in kpl])
    werr, kerr, perr, aerr, match = [], [], [], [], {"left": [0, 0], "right": [0, 0]}
    z = np.zeros((1, env.action_dim))
    for t in range(env.max_episode_steps):
        _, _, te, tr, info = env.step(z)
        f = int(info["pre_reset"]["frame"][0])
        kp = env.view.link_poses(kpl)[0][0].numpy()
        e = np.linalg.norm(kp - env.ref.keypoint(torch.tensor([f]))[0].numpy(), axis=1)
        kerr.append([np.median(e[kside == s]) for s in ("left", "right")])
        perr.append(float(np.linalg.norm(info["pre_reset"]["object_pos"][0] - info["pre_reset"]["ref_object_pos"][0])))
        aerr.append(float(info["pre_reset"]["object_angle"][0] - info["pre_reset"]["ref_object_angle"][0]))
        force, _ = env.view.contacts(CONTACT_PARTS)
        F = torch.linalg.vector_norm(force[0][rows][:, cols], dim=-1).numpy()
        ref = env.demo.contact_part[f] >= 0
        hit = (F[np.arange(len(L)), np.clip(env.demo.contact_part[f], 0, 1)] > 1e-3) & ref
        for s in ("left", "right"):
            match[s][0] += hit[side_of == s].sum(); match[s][1] += ref[side_of == s].sum()
        if bool((te | tr)[0]): break
    kerr = np.array(kerr)
    print(f"\nreplay {name}: keypoint tracking error median (mm) left {1000*np.median(kerr[:,0]):.1f} right {1000*np.median(kerr[:,1]):.1f};"
          f" object pos err median {1000*np.median(perr):.1f} mm, angle err (sim-demo) at end {aerr[-1]:+.3f} rad, median {np.median(aerr):+.3f};"
          f" demo final angle {env.demo.object_angle[-1]:.3f}")
    print("   matched demo contacts by side:", {s: f"{v[0]}/{v[1]} = {v[0]/max(v[1],1):.3f}" for s, v in match.items()})
