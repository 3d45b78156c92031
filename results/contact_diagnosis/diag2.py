"""Human-side contact distances, frame/geometry consistency checks (allegro x box)."""
import json, numpy as np, torch, mujoco, trimesh
from dataclasses import replace
from eadex.demo import builtin
from eadex.demo.arctic import read_raw
from eadex.demo.retarget import human_from_sequence, part_samples
from eadex.demo.contacts import capsules, _segment_distance
from eadex.env import EaDexEnv
from eadex.task import TaskConfig
from eadex.step_math import CONTACT_PARTS
from eadex.math3d import quat_to_mat
from eadex.demo.contacts import part_frames
from eadex import objects

ocfg = objects.get("box")
demo = builtin.load("allegro", "box")
print("quality notes:", demo.meta["quality"].get("notes"), "pen frames", demo.meta["quality"].get("penetration_frames"), "max mm", demo.meta["quality"].get("penetration_max_mm"))
print("capture report:", {k: v for k, v in (demo.meta.get("capture_report") or {}).items()} if demo.meta.get("capture_report") else "n/a")
seq = read_raw(builtin.DATA_DIR, builtin.sequence_name("box"))
cr = dict(seq.meta).get("capture_report")
if cr:
    print("capture_report keys:", list(cr)[:20])
    for k, v in cr.items():
        if not isinstance(v, (dict, list)): print("   ", k, v)
human = human_from_sequence(seq, ocfg)
fr = human.frames()
samples = part_samples(ocfg)
for side in ("left", "right"):
    hc = human.contacts[side]
    kp = human.keypoints[side]
    dmins = []
    for pi in (0, 1):
        loc = np.einsum("tji,tkj->tki", fr.rot[:, pi], kp - fr.pos[:, pi, None])
        a, b, rad, link = capsules(loc)
        for t in range(len(kp)):
            js = np.nonzero(hc.part[t] == pi)[0]
            if not len(js): continue
            d = _segment_distance(samples[pi], a[t], b[t]) - rad  # (P, C)
            for j in js:
                dmins.append(d[:, link == j].min())
    dmins = np.array(dmins)
    n = (hc.part >= 0).sum(1)
    print(f"HUMAN {side}: links in contact/frame p10,50,90 {np.percentile(n,[10,50,90]).tolist()};"
          f" hand-surface to object distance of contact links (m) p10,50,90 {np.round(np.percentile(dmins,[10,50,90]),4).tolist()},"
          f" frac penetrating(<0) {np.mean(dmins<0):.2f}, frac 5-10 mm {np.mean(dmins>0.005):.2f}")
print("robot demo contact links/frame by side:", {s: np.median((demo.contact_part[:, [i for i,l in enumerate(demo.contact_links) if l.startswith(s)]] >= 0).sum(1)) for s in ("left","right")})

# --- consistency: sim geometry vs demo frames (kinematic twin, no randomisation)
cfg = replace(TaskConfig(), init_noise=0.0, init_wrist_pos_noise=0.0, init_wrist_rot_noise=0.0, object_xy_range=0.0, object_yaw_range=0.0)
env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=1, mode="replay", config=cfg)
m = env.sim.model; b = env.sim._b
f = 150
env.sim.set_state(env._demo_state(np.array([f]), np.array([0])), np.array([0]))
d = env.sim._datas[0]
st = env.sim.get_state()
pp, pq = env.view.link_poses(CONTACT_PARTS); pp, pq = pp[0].numpy(), pq[0].numpy()
ed = env.demo
pf = part_frames(ed.object_pos[f:f+1], ed.object_quat[f:f+1], ed.object_angle[f:f+1], ocfg.hinge_axis, ocfg.hinge_origin)
print(f"\nframe {f}: sim part poses vs demo part frames: |dp| bottom {np.linalg.norm(pp[0]-pf.pos[0,0]):.2e} top {np.linalg.norm(pp[1]-pf.pos[0,1]):.2e} m;"
      f" |dR| top {np.abs(quat_to_mat(pq[1]) - pf.rot[0,1]).max():.2e}; angle sim {st.object_angle[0]:.4f} demo {ed.object_angle[f]:.4f}")
# MuJoCo object geoms vs trimesh part meshes in the sim part frame
for pi, pn in enumerate(CONTACT_PARTS):
    bid = b.body_ids[pn]
    R = quat_to_mat(pq[pi]); mesh = trimesh.load(str(ocfg.part_meshes[pi]), force="mesh")
    worst = 0
    for g in range(m.ngeom):
        if m.geom_bodyid[g] != bid or m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH: continue
        mid = m.geom_dataid[g]; v = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        w = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        loc = (w - pp[pi]) @ R
        _, dist, _ = trimesh.proximity.closest_point(mesh, loc)
        worst = max(worst, dist.max())
    print(f"  {pn}: max distance of MuJoCo collision-hull vertices from the part mesh used for demo contacts: {worst*1000:.2f} mm")
# hand keypoints: sim FK at the reference vs demo keypoints (retargeting FK)
kpl = env._kp_links
kp_sim = env.view.link_poses(kpl)[0][0].numpy()
err = np.linalg.norm(kp_sim - ed.keypoints[f], axis=1)
print(f"  hand keypoint links sim FK vs demo keypoints: max {err.max()*1000:.2f} mm, median {np.median(err)*1000:.2f} mm")
# contact_pos round trip: demo world contact (via demo part frames) vs via sim part poses
ref = ed.contact_part[f] >= 0
p = np.clip(ed.contact_part[f], 0, 1)
w_demo = np.einsum("lij,lj->li", pf.rot[0, p], ed.contact_pos[f]) + pf.pos[0, p]
w_sim = np.einsum("lij,lj->li", quat_to_mat(pq[p]), ed.contact_pos[f]) + pp[p]
print(f"  targets world via demo frames vs sim poses: max {np.abs(w_demo-w_sim)[ref].max():.2e} m")
# world_to_frame round trip of the reward code
from eadex.rewards.torch_math import world_to_frame
back = world_to_frame(torch.as_tensor(w_sim[None]), torch.as_tensor(pp[p][None]), torch.as_tensor(pq[p][None]))[0].numpy()
print(f"  reward's world_to_frame(target world) vs contact_pos: max {np.abs(back-ed.contact_pos[f])[ref].max():.2e} m")
# per demo-contact link at this frame: robot link, distance of its surface to the part (signed) and to the target
print("  demo contacts at this frame (link, part, |target - link body origin| m, link<->part signed dist m):")
for li in np.nonzero(ref)[0]:
    bid = b.body_ids[ed.contact_links[li]]
    gs = [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid]
    pg = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b.body_ids[CONTACT_PARTS[p[li]]]]
    sd = min(mujoco.mj_geomDistance(m, d, g1, g2, 0.1, np.zeros(6)) for g1 in gs for g2 in pg)
    print(f"    {ed.contact_links[li]:22s} {CONTACT_PARTS[p[li]]:14s} {np.linalg.norm(w_sim[li]-d.xpos[bid]):.4f} {sd:+.4f}")
