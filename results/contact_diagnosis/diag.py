"""Diagnose the open-loop replay contact reward (allegro x box, MuJoCo). Read-only w.r.t. /work/main."""
import sys, time
from dataclasses import replace
import numpy as np, torch, mujoco, trimesh
from eadex.env import EaDexEnv
from eadex.task import TaskConfig
from eadex.step_math import CONTACT_PARTS
from eadex.demo import builtin
from eadex.math3d import quat_to_mat
from eadex import objects

VARIANT = sys.argv[1] if len(sys.argv) > 1 else "capture"
NOISE = (sys.argv[2] == "noise") if len(sys.argv) > 2 else True

from eadex.demo.retargeted import RetargetedDemo
demo = RetargetedDemo.load(VARIANT) if VARIANT.endswith(".npz") else builtin.load("allegro", "box", variant=VARIANT)
cfg = TaskConfig()
if not NOISE:
    cfg = replace(cfg, init_noise=0.0, init_wrist_pos_noise=0.0, init_wrist_rot_noise=0.0,
                  object_xy_range=0.0, object_yaw_range=0.0)
env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=1, mode="replay", config=cfg, seed=0)
# kinematic twin: hands at the reference, object at the demo pose, contacts after mj_forward
kcfg = replace(cfg, init_noise=0.0, init_wrist_pos_noise=0.0, init_wrist_rot_noise=0.0, object_xy_range=0.0, object_yaw_range=0.0)
kin = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=1, mode="replay", config=kcfg, seed=0)
rc = env.cfg.rewards
print(f"variant={VARIANT} placement-noise={NOISE}  min_force={rc.contact_min_force} coef={rc.contact_coef} miss={rc.contact_miss_distance}")
links = env.demo.contact_links
L = len(links)
rows, cols = env.math.contact_rows, env.math.contact_cols
cpos = env.demo.contact_pos; cpart = env.demo.contact_part
m = env.sim.model
b = env.sim._b
link_bid = [b.body_ids[n] for n in links]
part_bid = [b.body_ids[p] for p in CONTACT_PARTS]
geoms_of = lambda bid: [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid and m.geom_contype[g] | m.geom_conaffinity[g]]
lgeoms = [geoms_of(x) for x in link_bid]
pgeoms = [geoms_of(x) for x in part_bid]
ocfg = objects.get("box")
meshes = [trimesh.load(str(p), force="mesh") for p in ocfg.part_meshes]

def pt_geom_dist(d, g, x):
    """distance (m) of world point x to geom g's surface (>0 outside, <0 inside for box/sphere)."""
    R = d.geom_xmat[g].reshape(3, 3); c = d.geom_xpos[g]; loc = R.T @ (x - c)
    t = m.geom_type[g]; s = m.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.linalg.norm(loc) - s[0]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        q = np.abs(loc) - s[:3]
        return np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0)
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        z = np.clip(loc[2], -s[1], s[1]); return np.linalg.norm(loc - [0, 0, z]) - s[0]
    mid = m.geom_dataid[g]; a = m.mesh_vertadr[mid]; v = m.mesh_vert[a:a + m.mesh_vertnum[mid]]
    return np.min(np.linalg.norm(v - loc, axis=1))

def link_part_sdist(d, li, pi):
    """signed distance link li <-> part pi (MuJoCo mj_geomDistance, distmax 5 cm)."""
    best = 0.05
    ft = np.zeros(6)
    for g1 in lgeoms[li]:
        for g2 in pgeoms[pi]:
            best = min(best, mujoco.mj_geomDistance(m, d, g1, g2, 0.05, ft))
    return best

def world_targets(part_pos, part_quat, f):
    p = np.clip(cpart[f], 0, 1)
    R = quat_to_mat(part_quat[p]); return np.einsum("lij,lj->li", R, cpos[f]) + part_pos[p]

def contacts_now(e):
    force, pos = e.view.contacts(CONTACT_PARTS)
    F = torch.linalg.vector_norm(force[0][rows][:, cols], dim=-1).numpy()  # (L, 2)
    P = pos[0][rows][:, cols].numpy()
    pp, pq = e.view.link_poses(CONTACT_PARTS)
    return F, P, pp[0].numpy(), pq[0].numpy()

env.reset(); kin.reset()
T = env.max_episode_steps
rec = {k: [] for k in ["f", "n_demo", "n_sim_any", "n_sim_onpart", "n_both", "r_con", "r_con_kin", "n_kin_onpart", "n_kin_any",
                       "maxF"]}
d_sim, d_kin, sd_sim, sd_kin, d_tgt_surf, d_sim_cp = [], [], [], [], [], []
zero = np.zeros((1, env.action_dim))
checked = False
for step in range(T):
    obs, r, term, trunc, info = env.step(zero)
    f = int(env.frame[0]) if not bool((term | trunc)[0]) else int(info["pre_reset"]["frame"][0])
    ref = cpart[f] >= 0
    F, P, pp, pq = contacts_now(env)
    touch = F > rc.contact_min_force
    on_part = touch[np.arange(L), np.clip(cpart[f], 0, 1)] & ref
    rec["f"].append(f); rec["n_demo"].append(ref.sum()); rec["n_sim_any"].append(touch.any(1).sum())
    rec["n_sim_onpart"].append(on_part.sum()); rec["r_con"].append(float(info["reward_terms"]["con"][0]))
    rec["maxF"].append(F.max())
    d = env.sim._datas[0]
    wt = world_targets(pp, pq, f)
    for li in np.nonzero(ref)[0]:
        d_sim.append(min(pt_geom_dist(d, g, wt[li]) for g in lgeoms[li]))
        sd_sim.append(link_part_sdist(d, li, int(cpart[f, li])))
        if on_part[li]:
            d_sim_cp.append(np.linalg.norm(P[li, cpart[f, li]] - wt[li]))
    # kinematic twin at frame f
    kin.sim.set_state(kin._demo_state(np.array([f]), np.array([0])), np.array([0]))
    Fk, Pk, ppk, pqk = contacts_now(kin)
    touchk = Fk > rc.contact_min_force
    onk = touchk[np.arange(L), np.clip(cpart[f], 0, 1)] & ref
    rec["n_kin_onpart"].append(onk.sum()); rec["n_kin_any"].append(touchk.any(1).sum())
    force, pos = kin.view.contacts(CONTACT_PARTS)
    ctu = (force, pos, *kin.view.link_poses(CONTACT_PARTS))
    rec["r_con_kin"].append(float(kin.math._contact_reward(ctu, torch.tensor([f]), torch.zeros(1, 1))[0]))
    dk = kin.sim._datas[0]
    wtk = world_targets(ppk, pqk, f)
    for li in np.nonzero(ref)[0]:
        d_kin.append(min(pt_geom_dist(dk, g, wtk[li]) for g in lgeoms[li]))
        sd_kin.append(link_part_sdist(dk, li, int(cpart[f, li])))
        d_tgt_surf.append(abs(trimesh.proximity.signed_distance(meshes[cpart[f, li]], cpos[f, li][None])[0]))
    if not checked and ref.sum() >= 5 and step > 20:
        checked = True
        li = int(np.nonzero(ref)[0][0]); p = int(cpart[f, li])
        print(f"\n-- hand check, frame {f}, link {links[li]} on part {CONTACT_PARTS[p]}")
        print("  target (part frame, m):", np.round(cpos[f, li], 4), " |target| =", round(float(np.linalg.norm(cpos[f, li])), 4))
        print("  part pose sim: pos", np.round(pp[p], 4), "quat", np.round(pq[p], 4))
        print("  part pose demo: obj_pos", np.round(env.demo.object_pos[f], 4), "angle", round(float(env.demo.object_angle[f]), 3),
              " sim angle", round(float(env.sim.get_state().object_angle[0]), 3))
        manual = quat_to_mat(pq[p]) @ cpos[f, li] + pp[p]
        print("  target world (manual):", np.round(manual, 4), " link body origin sim:", np.round(env.view.link_poses((links[li],))[0][0, 0].numpy(), 4))
        print("  target -> link surface sim (m):", round(d_sim[-int(ref.sum())], 4), " link<->part signed dist sim (m):", round(sd_sim[-int(ref.sum())], 4))
        print("  target -> surface of part mesh (m):", round(d_tgt_surf[-int(ref.sum())], 5))
        print("  sim contact force on part per demo link (N):", np.round(F[ref, :], 3).tolist())
    if bool((term | trunc)[0]):
        break

R = {k: np.asarray(v, float) for k, v in rec.items()}
q = lambda a: np.round(np.percentile(a, [10, 50, 90]), 4).tolist() if len(a) else None
print(f"\nframes stepped {len(R['f'])}  (episode ended: {bool((term|trunc)[0])}, term={bool(term[0])})")
print("demo contact links/frame  p10,50,90:", q(R["n_demo"]), " frames with >=1:", float((R['n_demo'] > 0).mean()))
print("SIM replay: links touching any part p10,50,90:", q(R["n_sim_any"]), " on the demo's part (of demo links):", q(R["n_sim_onpart"]))
print("  fraction of demo (frame,link) contacts matched in sim:", round(R["n_sim_onpart"].sum() / R["n_demo"].sum(), 4))
print("  r_con mean", round(R["r_con"].mean(), 4), " median", round(float(np.median(R["r_con"])), 4))
print("  target -> link surface (m) p10,50,90:", q(np.array(d_sim)), " frac<5mm", round(float(np.mean(np.array(d_sim) < 0.005)), 3), " frac<1cm", round(float(np.mean(np.array(d_sim) < 0.01)), 3))
print("  link<->demo part signed distance (m) p10,50,90:", q(np.array(sd_sim)), " frac<=1mm", round(float(np.mean(np.array(sd_sim) <= 0.001)), 3))
print("  matched: |sim contact pt - target| (m) p10,50,90:", q(np.array(d_sim_cp)))
print("KINEMATIC reference pose (hands at demo qpos, object at demo pose, mj_forward):")
print("  links touching any part:", q(R["n_kin_any"]), " on demo part:", q(R["n_kin_onpart"]), " matched fraction:", round(R["n_kin_onpart"].sum() / R["n_demo"].sum(), 4))
print("  r_con (same reward fn) mean", round(R["r_con_kin"].mean(), 4))
print("  target -> link surface (m) p10,50,90:", q(np.array(d_kin)), " frac<5mm", round(float(np.mean(np.array(d_kin) < 0.005)), 3), " frac<1cm", round(float(np.mean(np.array(d_kin) < 0.01)), 3))
print("  link<->demo part signed distance (m) p10,50,90:", q(np.array(sd_kin)), " frac<=1mm", round(float(np.mean(np.array(sd_kin) <= 0.001)), 3))
print("demo targets: distance to their part's mesh surface (m) p10,50,90:", q(np.array(d_tgt_surf)))
# what r_con would be if every demo link were matched at distance x
for x in (0.005, 0.01, 0.02):
    print(f"  (ref) exp(-coef*{x}) = {np.exp(-rc.contact_coef * x):.3f}")
np.savez("results/contact_diagnosis/out/rec_%s_%s.npz" % (VARIANT, "noise" if NOISE else "clean"), d_sim=d_sim, d_kin=d_kin, sd_sim=sd_sim, sd_kin=sd_kin, **R)
