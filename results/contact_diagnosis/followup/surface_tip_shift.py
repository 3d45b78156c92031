"""Prototype: contact_shift placing the robot fingertip's surface (not centre) on the object surface nearest the human tip."""
import sys, time, numpy as np, trimesh
from eadex.demo import builtin, retarget as RT
from eadex.demo.builtin import read_raw, DATA_DIR, sequence_name
from eadex import objects
hand, obj, variant, mode = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
ocfg = objects.get(obj)
seq = read_raw(DATA_DIR, sequence_name(obj, variant))
human = RT.human_from_sequence(seq, ocfg)
print("wrist margin deg", np.degrees(RT.wrist_margin(human, hand, ("left", "right"))))
if RT.wrist_margin(human, hand, ("left", "right")) < RT.MIN_WRIST_MARGIN:
    best = max([k * np.pi / 2 for k in range(4)], key=lambda y: RT.wrist_margin(human, hand, ("left", "right"), y))
    human = RT.turn_about_z(human, best); print("turned", np.degrees(best))
off = RT.platform_offset(human)
fr = human.frames()
FR = RT.PartFrames(fr.rot, fr.pos + off)
meshes = [trimesh.load(str(p), force="mesh") for p in ocfg.part_meshes]
orig = RT.contact_shift
def shift_surface(model, res, human_kp, contacts, sigma=4.0, max_shift=0.04):
    t_len = human_kp.shape[0]
    if contacts is None:
        return np.zeros((t_len, 3))
    num = np.zeros((t_len, 3)); cnt = np.zeros(t_len)
    clinks = model.kin.collision_links()
    _, radius = model.kin.collision_centers(clinks)
    for row, mano in zip(model.tip_rows, model.tip_mano):
        on = contacts.part[:, RT._TIP_DISTAL_LINK[mano]] >= 0
        link = model.kp_links[row]
        tip_r = res.keypoints[:, model.cfg.keypoint_links.index(link)]
        r_tip = radius[clinks.index(link)] if link in clinks else 0.0
        goal = human_kp[:, mano].copy()
        for t in np.nonzero(on)[0]:
            part = int(contacts.part[t, RT._TIP_DISTAL_LINK[mano]])
            R, p = FR.rot[t, part], FR.pos[t, part]
            loc = R.T @ (human_kp[t, mano] - p)
            cp, _, tri = trimesh.proximity.closest_point(meshes[part], loc[None])
            n = meshes[part].face_normals[tri[0]]
            goal[t] = R @ (cp[0] + n * r_tip) + p
        num[on] += goal[on] - tip_r[on]; cnt[on] += 1.0
    has = cnt > 0
    shift = np.where(has[:, None], num / np.maximum(cnt, 1.0)[:, None], 0.0)
    norm = np.linalg.norm(shift, axis=1, keepdims=True)
    shift = shift * np.minimum(1.0, max_shift / np.maximum(norm, 1e-12))
    w = RT.smooth_array(has.astype(float), sigma)
    mean = RT.smooth_array(shift, sigma) / np.maximum(w, 1e-6)[:, None]
    return mean * np.minimum(1.0, 2.0 * w)[:, None]
if mode == "surface":
    RT.contact_shift = shift_surface
t = time.time()
d = builtin.build(hand, obj, check_penetration=True, variant=variant)
out = f"results/contact_diagnosis/out/{hand}_{obj}_{variant}_{mode}.npz"
d.save(out)
print(out, f"{time.time()-t:.1f}s", d.meta["quality"].get("notes"), "pen_max_mm", d.meta["quality"].get("penetration_max_mm"))
