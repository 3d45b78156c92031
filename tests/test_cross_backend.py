"""Cross-backend agreement: every backend against an independent reference or against MuJoCo.

* forward kinematics of every hand link vs yourdfpy (1e-5 m, 1e-5 rad), after ``set_state`` and
  after a physics step (the simulator's own link poses);
* PD step responses (10-90 % rise time) of a finger, a wrist rotation and a wrist translation
  joint within 20 % of MuJoCo's;
* the settled resting pose of each object on the platform within 2 mm / 0.01 rad of MuJoCo's;
* the platform's friction coefficient is the one its contacts use: the box slides on a platform of
  friction 0.6 under a tilted gravity at the Coulomb acceleration (MuJoCo, Bullet, MuJoCo Warp;
  PhysX combines the pair its own way, documented at PlatformSpec);
* contact attribution of a static press (both index fingertips on the box lid, each hand): the
  pairs with a clearly non-zero normal force are the same on every backend.

Parametrised over ("mujoco", "pybullet", "sapien", "mujoco_warp"); an unavailable backend is skipped (MuJoCo
is needed as the reference of the PD, resting and contact tests), and so is a scene whose
built-in assets are missing. MuJoCo's reference runs are cached per session.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np
import pytest
import trimesh
import yourdfpy
from backend_helpers import require_backend, scene

from eadex.backends import backend_class
from eadex.backends.base import SimBackend, SimState
from eadex.hands.config import HandConfig
from eadex.math3d import mat_to_quat, quat_angle, transform_points
from eadex.scene import PlatformSpec, SceneSpec

BACKENDS = ("mujoco", "pybullet", "sapien", "mujoco_warp")
HANDS = ("allegro", "inspire", "xhand")
OBJECTS = ("box", "mixer", "waffleiron")
REFERENCE = "mujoco"

FK_POS_TOL = 1e-5  # m
FK_ROT_TOL = 1e-5  # rad
RISE_REL_TOL = 0.20  # rise time vs MuJoCo's
REST_POS_TOL = 2e-3  # m
REST_ROT_TOL = 0.01  # rad
REST_ANGLE_TOL = 0.01  # rad, hinge
FORCE_CLEAR = 0.5  # N: a pair this strong on one backend ...
FORCE_PRESENT = 0.01  # N: ... must be at least this strong on every other


# ---------------------------------------------------------------------------------- fixtures
@pytest.fixture(params=BACKENDS)
def backend_name(request: pytest.FixtureRequest) -> str:
    """A backend name whose implementation imports (skip otherwise)."""
    require_backend(request.param)
    return str(request.param)


def build(name: str, spec: SceneSpec) -> SimBackend:
    """One env of backend ``name`` for ``spec``."""
    return backend_class(name)(spec, 1)  # type: ignore[no-any-return]


@pytest.fixture
def built() -> Iterator[list[SimBackend]]:
    """A list to put backends in; every one is closed after the test."""
    out: list[SimBackend] = []
    yield out
    for b in out:
        b.close()


# ---------------------------------------------------------------------------------- helpers
def idx(b: SimBackend, name: str) -> int:
    """State column of a qualified hand joint."""
    return b.hand_joint_names.index(name)


def actuated_qpos(b: SimBackend, state: SimState) -> np.ndarray:
    """(N, A) actuated-joint values of a state (targets that hold the current pose)."""
    return state.hand_qpos[:, [idx(b, n) for n in b.actuated_joint_names]]


def set_hand_pose(b: SimBackend, values: dict[str, float], state: SimState | None = None) -> SimState:
    """Set the given qualified actuated joints (others unchanged), zero hand velocity, targets = pose."""
    s = (state or b.get_state()).copy()
    for name, v in values.items():
        s.hand_qpos[:, idx(b, name)] = v
    s.hand_qvel[:] = 0.0
    b.set_state(s)
    b.set_joint_targets(actuated_qpos(b, s))
    return s


def hands_away(b: SimBackend) -> SimState:
    """Both wrists well clear of the object and platform (|y| = 0.5 m, z = 0.6 m), fingers at rest."""
    pose: dict[str, float] = {}
    for h in b.spec.hands:
        pose.update({h.qualify("wrist_x"): 0.0, h.qualify("wrist_y"): 0.5 if h.side == "left" else -0.5})
        pose[h.qualify("wrist_z")] = 0.6
    return set_hand_pose(b, pose)


def run(b: SimBackend, steps: int) -> None:
    """Step ``steps`` control steps, failing on any divergence."""
    for k in range(steps):
        assert not b.step().any(), f"{type(b).__name__} diverged at control step {k}"


def with_mimics(b: SimBackend, s: SimState) -> SimState:
    """``s`` with every mimic joint set to multiplier * source + offset."""
    for h in b.spec.hands:
        for m in h.mimic:
            s.hand_qpos[:, idx(b, h.qualify(m.joint))] = (
                m.multiplier * s.hand_qpos[:, idx(b, h.qualify(m.source))] + m.offset
            )
    return s


# ---------------------------------------------------------------------------------- 1. kinematics
@functools.cache
def _urdf(path: str, mimic: bool) -> yourdfpy.URDF:
    """yourdfpy model of a hand URDF; ``mimic=False``: the mimic joints become independent joints."""
    u = yourdfpy.URDF.load(path, build_collision_scene_graph=False, load_meshes=False)
    if mimic:
        return u
    for j in u.robot.joints:
        j.mimic = None
    return yourdfpy.URDF(robot=u.robot, build_collision_scene_graph=False, load_meshes=False)


def fk_links(b: SimBackend) -> list[str]:
    """Every hand collision link plus each hand's palm and fingertip links (qualified, unique)."""
    out = list(b.hand_link_names)
    for h in b.spec.hands:
        out += [n for n in (h.qualify(h.palm_link), *map(h.qualify, h.fingertip_links)) if n not in out]
    return out


def reference_fk(b: SimBackend, s: SimState, links: list[str], mimic: bool) -> tuple[np.ndarray, np.ndarray]:
    """yourdfpy world poses (K, 3), (K, 4) wxyz of ``links`` for env 0 of ``s`` (hand bases at the origin).

    ``mimic=True``: only the actuated joints are given and yourdfpy applies the URDF's mimic tags;
    otherwise every joint value of ``s`` is used as it is."""
    pos, quat = np.zeros((len(links), 3)), np.zeros((len(links), 4))
    for h in b.spec.hands:
        u = _urdf(str(h.urdf), mimic)
        u.update_cfg({j: float(s.hand_qpos[0, idx(b, h.qualify(j))]) for j in u.actuated_joint_names})
        for k, name in enumerate(links):
            side, link = name.split("/", 1)
            if side == h.side:
                t = u.get_transform(link, u.base_link)
                pos[k], quat[k] = t[:3, 3], mat_to_quat(t[:3, :3])
    return pos, quat


def fk_errors(b: SimBackend, s: SimState, links: list[str], mimic: bool) -> tuple[float, float, str]:
    """(max position error m, max orientation error rad, worst link) of ``b.link_poses`` vs yourdfpy."""
    rp, rq = reference_fk(b, s, links, mimic)
    p, q = b.link_poses(links)
    dp = np.linalg.norm(p[0] - rp, axis=-1)
    dq = quat_angle(q[0], rq)
    worst = links[int(np.argmax(dp / FK_POS_TOL + dq / FK_ROT_TOL))]
    return float(dp.max()), float(dq.max()), worst


@pytest.mark.parametrize("hand", HANDS)
def test_forward_kinematics_matches_yourdfpy(backend_name: str, built: list[SimBackend], hand: str) -> None:
    """Every hand link's world pose equals yourdfpy's for random joint configurations, both sides.

    (a) written by ``set_state`` (full joint ranges, mimic joints = multiplier * source + offset);
    (b) after two control steps towards nearby targets (wrists kept apart and above the platform, the
    object moved away), against the state the simulator reports, mimic joints as they are."""
    b = build(backend_name, scene(hand, "box", object_pos=(3.0, 3.0, 0.2)))
    built.append(b)
    links = fk_links(b)
    for h in b.spec.hands:
        assert h.qualify(h.palm_link) in links and len(links) > 2 * len(h.fingertip_links)
    rng = np.random.default_rng(1234)
    lim = np.asarray(b.actuated_limits)
    worst: tuple[float, float, str] = (0.0, 0.0, "")
    for trial in range(6):
        s = b.get_state()
        s.hand_qvel[:] = 0.0
        q = rng.uniform(lim[:, 0], lim[:, 1])
        if trial >= 3:  # stepped configurations: no hand near the ground, the platform or the other hand
            for h in b.spec.hands:
                for ax, (lo, hi) in zip("xyz", ((-0.3, 0.3), (0.35, 0.8), (0.4, 0.8))):
                    k = b.actuated_joint_names.index(h.qualify(f"wrist_{ax}"))
                    q[k] = rng.uniform(lo, hi) * (-1.0 if ax == "y" and h.side == "right" else 1.0)
        s.hand_qpos[0, [idx(b, n) for n in b.actuated_joint_names]] = q
        with_mimics(b, s)
        b.set_state(s)
        ep, eq, link = fk_errors(b, s, links, mimic=True)
        assert ep <= FK_POS_TOL and eq <= FK_ROT_TOL, f"config {trial}: {link}: {ep:.3g} m, {eq:.3g} rad"
        worst = max(worst, (ep, eq, link))
        if trial >= 3:
            b.set_joint_targets(np.clip(q + rng.normal(0.0, 0.1, q.shape), lim[:, 0], lim[:, 1])[None])
            run(b, 2)
            s1 = b.get_state()
            assert not np.array_equal(s1.hand_qpos, s.hand_qpos), "the step should have moved the hand"
            ep, eq, link = fk_errors(b, s1, links, mimic=False)
            assert ep <= FK_POS_TOL and eq <= FK_ROT_TOL, f"stepped {trial}: {link}: {ep:.3g} m, {eq:.3g} rad"
            worst = max(worst, (ep, eq, link))
    print(f"{backend_name}/{hand}: {len(links)} links, max FK error {worst[0]:.3g} m, {worst[1]:.3g} rad")


# ---------------------------------------------------------------------------------- 2. PD response
FINGER_JOINT = {"allegro": "joint_1.0", "inspire": "index_proximal_joint", "xhand": "right_hand_index_joint1"}
PD_STEPS = ((None, 0.5), ("wrist_yaw", 0.3), ("wrist_z", 0.05))  # (joint, target step); None: the finger


def rise_time(y: np.ndarray, dt: float) -> float:
    """10-90 % rise time (s) of a response sampled every ``dt``, normalised 0 -> 1 (linear interpolation)."""

    def cross(level: float) -> float:
        i = int(np.argmax(y >= level))
        assert y[i] >= level, f"the response never reached {level:.0%} (max {y.max():.3f})"
        return dt * (i - 1 + (level - y[i - 1]) / (y[i] - y[i - 1])) if i else 0.0

    return cross(0.9) - cross(0.1)


def step_responses(name: str, hand: str) -> dict[str, float]:
    """Rise time (s) of each joint of ``PD_STEPS`` (right hand, free space) on backend ``name``:
    one backend with an env per joint (env ``e`` steps joint ``e`` only; envs are independent)."""
    spec = scene(hand, "box")
    joints = [spec.hands[-1].qualify(joint or FINGER_JOINT[hand]) for joint, _ in PD_STEPS]
    b = backend_class(name)(spec, len(PD_STEPS))
    try:
        s = hands_away(b)
        target = actuated_qpos(b, s)
        ks = [b.actuated_joint_names.index(jn) for jn in joints]
        y0 = np.array([target[e, k] for e, k in enumerate(ks)])
        y1 = np.array([np.clip(y0[e] + d, *b.actuated_limits[k]) for e, (k, (_, d)) in enumerate(zip(ks, PD_STEPS))])
        for e, (jn, k, (_, delta)) in enumerate(zip(joints, ks, PD_STEPS)):
            assert abs(y1[e] - y0[e]) > 0.5 * delta, f"{jn}: no room for a {delta} step"
            target[e, k] = y1[e]
        b.set_joint_targets(target)
        cols = [idx(b, jn) for jn in joints]
        y = [y0]
        for _ in range(int(round(1.0 / spec.control_dt))):
            run(b, 1)
            q = b.get_state().hand_qpos
            y.append(np.array([q[e, c] for e, c in enumerate(cols)]))
    finally:
        b.close()
    out = {}
    for e, jn in enumerate(joints):
        r = (np.asarray(y)[:, e] - y0[e]) / (y1[e] - y0[e])
        assert abs(r[-1] - 1.0) < 0.02, f"{name}/{jn}: not settled after 1 s ({r[-1]:.3f} of the step)"
        out[jn] = rise_time(r, spec.control_dt)
    return out


@functools.cache
def reference_step_responses(hand: str) -> dict[str, float]:
    """MuJoCo's rise times (cached)."""
    return step_responses(REFERENCE, hand)


@pytest.mark.parametrize("hand", HANDS)
def test_pd_step_response_matches_mujoco(backend_name: str, hand: str) -> None:
    """Finger, wrist-yaw and wrist-z target steps: 10-90 % rise time within 20 % of MuJoCo's."""
    require_backend(REFERENCE)
    ref = reference_step_responses(hand)
    got = step_responses(backend_name, hand)
    for jn, t in got.items():
        assert 2 * 1.0 / 60.0 < ref[jn] < 0.5, f"implausible reference rise time {jn}: {ref[jn]} s"
        rel = t / ref[jn] - 1.0
        print(f"{backend_name}/{jn}: rise {t * 1e3:.1f} ms (MuJoCo {ref[jn] * 1e3:.1f} ms, {rel:+.1%})")
        assert abs(rel) <= RISE_REL_TOL, f"{jn}: rise time {t:.4f} s vs MuJoCo {ref[jn]:.4f} s ({rel:+.1%})"


# ---------------------------------------------------------------------------------- 3. resting pose
def resting_pose(name: str, obj: str) -> SimState:
    """The object's state after 1.5 s settling on the platform, hands away."""
    b = build(name, scene("allegro", obj))
    try:
        hands_away(b)
        run(b, int(round(1.5 / b.spec.control_dt)))
        return b.get_state()
    finally:
        b.close()


@functools.cache
def reference_resting_pose(obj: str) -> SimState:
    """MuJoCo's settled state (cached)."""
    return resting_pose(REFERENCE, obj)


@pytest.mark.parametrize("obj", OBJECTS)
def test_resting_pose_matches_mujoco(backend_name: str, obj: str) -> None:
    """Each object settles on the platform (at rest, upright) where MuJoCo's does: 2 mm, 0.01 rad."""
    require_backend(REFERENCE)
    spec = scene("allegro", obj)
    ref = reference_resting_pose(obj)
    s = resting_pose(backend_name, obj)
    start = np.asarray(spec.initial_object_pos)
    assert np.linalg.norm(s.object_linvel) < 1e-3 and np.linalg.norm(s.object_angvel) < 1e-2, "not at rest"
    assert np.linalg.norm(s.object_pos[0] - start) < 5e-3, f"moved from its resting start {start}: {s.object_pos}"
    dp = s.object_pos[0] - ref.object_pos[0]
    dq = float(quat_angle(s.object_quat[0], ref.object_quat[0]))
    da = float(s.object_angle[0] - ref.object_angle[0])
    print(f"{backend_name}/{obj}: rest pos - MuJoCo's {np.round(dp * 1e3, 3)} mm, {dq:.2e} rad, hinge {da:+.2e} rad")
    assert np.linalg.norm(dp) <= REST_POS_TOL, f"rest position differs from MuJoCo's by {dp} m"
    assert dq <= REST_ROT_TOL, f"rest orientation differs from MuJoCo's by {dq} rad"
    assert abs(da) <= REST_ANGLE_TOL, f"rest hinge angle differs from MuJoCo's by {da} rad"


SLIDE_MU = 0.6  # platform friction, below the other shapes' 1.0
SLIDE_GRAVITY = (8.0, 0.0, -9.81)  # m/s²: tan = 0.82 > 0.6 slides; 1.0 would stick
SLIDE_STEPS = 15
SLIDE_REL_TOL = 0.10  # measured effective coefficient vs SLIDE_MU
SLIDE_BACKENDS = ("mujoco", "pybullet", "mujoco_warp")


@pytest.mark.parametrize("name", SLIDE_BACKENDS)
def test_platform_friction_is_the_contacts_coefficient(name: str) -> None:
    """A box on a wide platform of friction 0.6 under gravity (8, 0, -9.81) m/s²: its x velocity
    after ``SLIDE_STEPS`` control steps gives an effective coefficient within 10 % of 0.6 (MuJoCo
    combining the pair by the max would make it stick)."""
    require_backend(name)
    spec = scene(
        "allegro", "box", gravity=SLIDE_GRAVITY, platform=PlatformSpec(size=(0.6, 0.6, 0.1), friction=SLIDE_MU)
    )
    b = build(name, spec)
    try:
        hands_away(b)
        run(b, SLIDE_STEPS)
        v = float(b.get_state().object_linvel[0, 0])
    finally:
        b.close()
    t = SLIDE_STEPS * spec.control_dt
    mu = (SLIDE_GRAVITY[0] - v / t) / -SLIDE_GRAVITY[2]
    print(f"{name}: x velocity {v:.3f} m/s after {t:.3f} s -> effective friction {mu:.3f}")
    assert abs(mu - SLIDE_MU) <= SLIDE_REL_TOL * SLIDE_MU, f"effective platform friction {mu:.3f}, expected {SLIDE_MU}"


# ---------------------------------------------------------------------------------- 4. contacts
PRESS_PITCH = 1.2  # rad: fingers pointing down
PRESS_DEPTH = 0.006  # m: fingertip sphere placed this far into the lid (the wrist PD then presses)
PRESS_STEPS = 40  # control steps to settle the press


def lid_top(b: SimBackend) -> tuple[np.ndarray, float]:
    """(xy centre, z) of the lid's upper face in the world, from the top part mesh."""
    mesh: trimesh.Trimesh = trimesh.load(b.spec.object.part_meshes[1], force="mesh")  # type: ignore[assignment]
    pos, quat = b.link_poses(["object/top"])
    v = transform_points(pos[0, 0], quat[0, 0], np.asarray(mesh.vertices))
    z = float(v[:, 2].max())
    return v[v[:, 2] > z - 0.002][:, :2].mean(axis=0), z


def tip_bottom(b: SimBackend, h: HandConfig, tip: str) -> np.ndarray:
    """World position of the lowest point of a fingertip's collision sphere."""
    c = _urdf(str(h.urdf), True).link_map[tip].collisions[0]
    assert c.geometry.sphere is not None, f"{tip}: a sphere fingertip expected"
    pos, quat = b.link_poses([h.qualify(tip)])
    centre = transform_points(pos[0, 0], quat[0, 0], c.origin[None, :3, 3])[0]
    return centre - [0.0, 0.0, c.geometry.sphere.radius]


def press_index_tips(b: SimBackend) -> None:
    """Both hands fingers down, facing each other across the lid (right hand from -x, left hand
    turned by yaw = pi from +x), each with the wrist roll that makes its index tip the lowest
    fingertip; index tips placed ``PRESS_DEPTH`` into the lid 2 cm either side of its centre
    (along x); PD targets = that pose."""
    s = hands_away(b)
    xy, ztop = lid_top(b)
    pose: dict[str, float] = {}
    for h in b.spec.hands:
        q = h.qualify
        pitch, yaw = (PRESS_PITCH, 0.0) if h.side == "right" else (-PRESS_PITCH, np.pi)
        best = (-np.inf, 0.0)
        for roll in np.linspace(-0.6, 0.6, 13):
            s = set_hand_pose(b, {q("wrist_roll"): roll, q("wrist_pitch"): pitch, q("wrist_yaw"): yaw}, s)
            z = b.link_poses([q(t) for t in h.fingertip_links])[0][0, :, 2]
            best = max(best, (float(np.min(np.delete(z, 1)) - z[1]), float(roll)))
        assert best[0] > 0.005, f"{h.side}: no wrist roll makes the index tip the lowest (margin {best[0]})"
        pose.update({q("wrist_roll"): best[1], q("wrist_pitch"): pitch, q("wrist_yaw"): yaw})
    s = set_hand_pose(b, pose, s)
    for h in b.spec.hands:
        goal = np.array([xy[0] + (0.02 if h.side == "left" else -0.02), xy[1], ztop - PRESS_DEPTH])
        d = goal - tip_bottom(b, h, h.fingertip_links[1])
        for i, a in enumerate("xyz"):
            pose[h.qualify(f"wrist_{a}")] = s.hand_qpos[0, idx(b, h.qualify(f"wrist_{a}"))] + d[i]
    set_hand_pose(b, pose, s)


def press_forces(name: str, hand: str) -> dict[tuple[str, str], float]:
    """(body, target) -> normal force magnitude (N) of the index press, averaged over the last 5 of
    ``PRESS_STEPS`` control steps (every pair with a non-zero force)."""
    b = build(name, scene(hand, "box"))
    try:
        press_index_tips(b)
        run(b, PRESS_STEPS - 5)
        acc = np.zeros((len(b.hand_link_names) + 2, len(b.contacts().targets)))
        for _ in range(5):
            run(b, 1)
            c = b.contacts()
            acc += np.linalg.norm(c.force[0], axis=-1) / 5
        return {(c.bodies[i], c.targets[j]): float(acc[i, j]) for i, j in zip(*np.nonzero(acc > 0.0))}
    finally:
        b.close()


@functools.cache
def reference_press_forces(hand: str) -> dict[tuple[str, str], float]:
    """MuJoCo's press contact forces (cached)."""
    return press_forces(REFERENCE, hand)


def index_tip_links(h: HandConfig) -> set[str]:
    """The index fingertip link and its parent (the distal phalanx, whose collision box may reach
    past the tip sphere), qualified."""
    tip = h.fingertip_links[1]
    parents = [j.parent for j in _urdf(str(h.urdf), True).robot.joints if j.child == tip]
    return {h.qualify(tip), *map(h.qualify, parents)}


CONTACT_CASES = [
    pytest.param(bn, hand, id=f"{bn}-{hand}")
    for hand in HANDS
    for bn in BACKENDS
    if (bn, hand) != ("pybullet", "xhand")
] + [
    pytest.param(
        "pybullet",
        "xhand",
        id="pybullet-xhand",
        marks=pytest.mark.xfail(
            strict=True,
            reason="PyBullet: the pressed index finger's abduction joint (index_bend_joint) deflects "
            "0.0475 rad (MuJoCo 0.0091 rad), so the index distal link (index_rota_link2) touches the "
            "middle distal link (mid_link2) with 0.80 N on both hands, a hand-hand pair MuJoCo and SAPIEN "
            "do not have (index on lid: 2.9 N vs MuJoCo 3.5 N). Consistent with the backend's documented "
            "stable-PD limitation (contact loads meet a reduced joint stiffness).",
        ),
    ),
]


@pytest.mark.parametrize("backend,hand", CONTACT_CASES)
def test_contact_attribution_matches_mujoco(backend: str, hand: str) -> None:
    """Both index fingertips pressed on the lid: every (body, target) pair above 0.5 N on one
    backend is above 0.01 N on MuJoCo and vice versa; MuJoCo's clear pairs are the expected ones
    (one index link per hand vs the lid, the lid vs the hand, the bottom vs the platform)."""
    require_backend(backend)
    require_backend(REFERENCE)
    ref = reference_press_forces(hand)
    got = press_forces(backend, hand)
    spec = scene(hand, "box")
    clear_ref = {k for k, v in ref.items() if v > FORCE_CLEAR}
    clear = {k for k, v in got.items() if v > FORCE_CLEAR}
    print(f"{backend}/{hand}: pairs {sorted((k, round(v, 3)) for k, v in got.items())}")
    assert {("object/top", "hand"), ("object/bottom", "platform")} <= clear_ref, clear_ref
    on_lid = {k[0] for k in clear_ref if k[1] == "object/top"}
    for h in spec.hands:
        assert len(on_lid & index_tip_links(h)) == 1, f"MuJoCo: {h.side} index on the lid: {clear_ref}"
    assert len(clear_ref) == 4, f"MuJoCo's press should touch nothing else: {clear_ref}"
    missing = {k: got.get(k, 0.0) for k in clear_ref if got.get(k, 0.0) <= FORCE_PRESENT}
    extra = {k: (got[k], ref.get(k, 0.0)) for k in clear if ref.get(k, 0.0) <= FORCE_PRESENT}
    assert not missing, f"pairs clear on MuJoCo but absent on {backend}: {missing}"
    assert not extra, f"pairs clear on {backend} but absent on MuJoCo (N, MuJoCo N): {extra}"
    for link in on_lid:  # each index finger carries a real share of the press
        assert got[(link, "object/top")] > FORCE_CLEAR, f"{link}: {got.get((link, 'object/top'))} N"
