"""Backend contract suite: every SimBackend must pass these, through the protocol only.

Parametrised over ("mujoco", "pybullet", "sapien", "mujoco_warp"); a backend whose module does not import is
skipped, and so is everything when the built-in assets are missing. Tolerances per backend live
in ``tests/contract_tolerances.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
import trimesh
from backend_helpers import follow, ramp_trajectory, require_backend, scene
from contract_tolerances import TOLERANCES

from eadex.backends import backend_class
from eadex.backends.base import CONTACT_TARGETS, PROTOCOL_MEMBERS, AssistGains, ContactReport, SimBackend, SimState
from eadex.math3d import transform_points
from eadex.scene import default_wrist_pose
from eadex.task import resample_demo

BACKENDS = ("mujoco", "pybullet", "sapien", "mujoco_warp")
HANDS = ("allegro", "inspire", "xhand")
OBJECTS = ("box", "mixer", "waffleiron")
STATE_FIELDS = (
    "hand_qpos",
    "hand_qvel",
    "object_pos",
    "object_quat",
    "object_linvel",
    "object_angvel",
    "object_angle",
    "object_angle_vel",
)

Maker = Callable[..., SimBackend]


@pytest.fixture(params=BACKENDS)
def backend_name(request: pytest.FixtureRequest) -> str:
    """A backend name whose implementation imports (skip otherwise)."""
    require_backend(request.param)
    return str(request.param)


@pytest.fixture
def make(backend_name: str) -> Iterator[Maker]:
    """Factory ``make(hand, obj, num_envs, **spec_overrides)``; closes every backend it built."""
    built: list[SimBackend] = []

    def _make(hand: str = "allegro", obj: str = "box", num_envs: int = 1, **overrides: object) -> SimBackend:
        b = backend_class(backend_name)(scene(hand, obj, **overrides), num_envs)
        built.append(b)
        return b

    yield _make
    for b in built:
        b.close()


@pytest.fixture
def tol(backend_name: str) -> dict[str, float]:
    """Tolerances of the backend under test."""
    return TOLERANCES[backend_name]


# ---------------------------------------------------------------------------------- helpers
def actuated_qpos(b: SimBackend, state: SimState) -> np.ndarray:
    """(N, A) actuated-joint values taken from a state (targets that hold the current pose)."""
    idx = [b.hand_joint_names.index(n) for n in b.actuated_joint_names]
    return state.hand_qpos[:, idx]


def set_hand_pose(b: SimBackend, values: dict[str, float], state: SimState | None = None) -> SimState:
    """Set the given qualified actuated joints (others unchanged), zero hand velocity, targets = pose."""
    s = (state or b.get_state()).copy()
    for name, v in values.items():
        s.hand_qpos[:, b.hand_joint_names.index(name)] = v
    s.hand_qvel[:] = 0.0
    b.set_state(s)
    b.set_joint_targets(actuated_qpos(b, s))
    return s


def hands_away(b: SimBackend, state: SimState | None = None) -> SimState:
    """Move every hand's wrist well clear of the object and platform (|y| = 0.5 m, z = 0.6 m)."""
    pose = {}
    for side in ("left", "right"):
        if f"{side}/wrist_y" in b.hand_joint_names:
            pose[f"{side}/wrist_x"] = 0.0
            pose[f"{side}/wrist_y"] = 0.5 if side == "left" else -0.5
            pose[f"{side}/wrist_z"] = 0.6
    return set_hand_pose(b, pose, state)


def run(b: SimBackend, steps: int) -> None:
    """Step ``steps`` control steps, failing on any divergence."""
    for k in range(steps):
        bad = b.step()
        assert bad.shape == (b.num_envs,) and bad.dtype == bool
        assert not bad.any(), f"diverged at control step {k}: {bad}"


def joint(b: SimBackend, state: SimState, name: str) -> np.ndarray:
    """(N,) values of one qualified hand joint."""
    return state.hand_qpos[:, b.hand_joint_names.index(name)]


# ---------------------------------------------------------------------------------- protocol
def test_protocol_members(backend_name: str, make: Maker) -> None:
    """The class carries every protocol method; an instance every member, with consistent shapes."""
    cls = backend_class(backend_name)
    for m in ("get_state", "set_state", "set_joint_targets", "step", "link_poses", "contacts", "seed", "close"):
        assert callable(getattr(cls, m, None)), f"{cls.__name__} lacks method {m}"
    b = make(num_envs=2)
    missing = [m for m in PROTOCOL_MEMBERS if not hasattr(b, m)]
    assert not missing, f"{cls.__name__} instance lacks {missing}"
    assert isinstance(b, SimBackend)
    assert b.num_envs == 2
    a = len(b.actuated_joint_names)
    assert a == sum(len(h.actuated_joints) for h in b.spec.hands)
    assert len(b.hand_joint_names) == sum(len(h.all_joints) for h in b.spec.hands)
    assert b.hand_joint_names[0] == "left/wrist_x"
    assert np.asarray(b.actuated_limits).shape == (a, 2)
    assert np.all(b.actuated_limits[:, 0] < b.actuated_limits[:, 1])
    for h in b.spec.hands:
        for tip in h.fingertip_links:
            assert h.qualify(tip) in b.hand_link_names
    s = b.get_state()
    assert s.num_envs == 2 and s.hand_qpos.shape == (2, len(b.hand_joint_names))
    np.testing.assert_allclose(np.linalg.norm(s.object_quat, axis=1), 1.0, atol=1e-6)
    c = b.contacts()
    assert isinstance(c, ContactReport)
    assert c.targets == CONTACT_TARGETS
    assert c.bodies == tuple(b.hand_link_names) + ("object/bottom", "object/top")
    assert c.force.shape == c.position.shape == (2, len(c.bodies), len(CONTACT_TARGETS), 3)


def test_initial_state_matches_spec(make: Maker) -> None:
    """Build state = the spec's initial state: object pose, angle, wrist pose, fingers, zero velocity."""
    b = make(num_envs=2)
    s = b.get_state()
    np.testing.assert_allclose(s.object_pos, np.tile(b.spec.initial_object_pos, (2, 1)), atol=1e-6)
    np.testing.assert_allclose(s.object_quat, np.tile(b.spec.object_quat, (2, 1)), atol=1e-6)
    np.testing.assert_allclose(s.object_angle, b.spec.object_angle, atol=1e-6)
    np.testing.assert_allclose(joint(b, s, "right/wrist_y"), default_wrist_pose("right")[1], atol=1e-6)
    np.testing.assert_allclose(joint(b, s, "left/wrist_z"), default_wrist_pose("left")[2], atol=1e-6)
    for f in ("hand_qvel", "object_linvel", "object_angvel", "object_angle_vel"):
        assert np.all(getattr(s, f) == 0.0), f


# ---------------------------------------------------------------------------------- state
def perturbed(b: SimBackend, s: SimState, rng: np.random.Generator) -> SimState:
    """A different but valid state: joints inside limits, unit quaternions, random velocities."""
    p = s.copy()
    n = p.num_envs
    lim = np.asarray(b.actuated_limits)
    for k, name in enumerate(b.actuated_joint_names):
        j = b.hand_joint_names.index(name)
        lo, hi = max(lim[k, 0], -1.0), min(lim[k, 1], 1.0)
        p.hand_qpos[:, j] = rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo), n)
    p.hand_qvel[:] = rng.normal(0.0, 0.1, p.hand_qvel.shape)
    p.object_pos[:] += rng.normal(0.0, 0.01, (n, 3)) + [0.0, 0.0, 0.05]
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    p.object_quat[:] = np.where(q[:, :1] < 0, -q, q)
    p.object_linvel[:] = rng.normal(0.0, 0.1, (n, 3))
    p.object_angvel[:] = rng.normal(0.0, 0.5, (n, 3))
    lo, hi = b.spec.object.hinge_limits
    p.object_angle[:] = rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo), n)
    p.object_angle_vel[:] = rng.normal(0.0, 0.3, n)
    return p


def assert_state_equal(a: SimState, b: SimState, what: str = "", atol: float = 0.0) -> None:
    """Bit-identical states (or within ``atol`` where a backend's tolerance entry allows it)."""
    for f in STATE_FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape, f"{what}{f}: shape {x.shape} vs {y.shape}"
        ok = np.array_equal(x, y) if atol == 0.0 else np.allclose(x, y, rtol=0.0, atol=atol)
        assert ok, f"{what}{f} differs by up to {np.max(np.abs(x - y))}"


def test_state_round_trip_exact(make: Maker, tol: dict[str, float]) -> None:
    """set_state then get_state returns the very same numbers, for all envs and for a subset.

    Exact unless the backend's tolerance entry sets ``state_roundtrip_abs`` (with its reason)."""
    atol = tol.get("state_roundtrip_abs", 0.0)
    b = make(num_envs=3)
    rng = np.random.default_rng(1)
    run(b, 3)
    s0 = b.get_state()
    p = perturbed(b, s0, rng)
    b.set_state(p)
    assert_state_equal(b.get_state(), p, "all envs: ", atol)

    ids = np.array([2, 0])
    q = perturbed(b, p.select(ids), rng)
    b.set_state(q, env_ids=ids)
    got = b.get_state()
    assert_state_equal(got.select(ids), q, "subset: ", atol)
    assert_state_equal(got.select(np.array([1])), p.select(np.array([1])), "untouched env: ", atol)


def test_a_state_write_to_every_env_in_another_order_lands_in_those_envs(make: Maker, tol: dict[str, float]) -> None:
    """``env_ids`` a permutation of every env: row r lands in env ids[r] (PyBullet's state cache
    took such a write for one in order and swapped the envs' states and PD inputs)."""
    atol = tol.get("state_roundtrip_abs", 0.0)
    b = make(num_envs=3)
    run(b, 3)
    ids = np.array([2, 0, 1])
    want = perturbed(b, b.get_state(), np.random.default_rng(4))
    b.set_state(want.select(ids), env_ids=ids)
    assert_state_equal(b.get_state(), want, "permuted write: ", atol)


def test_env_ids_that_repeat_an_env_are_refused(make: Maker) -> None:
    """Which of two rows written to one env wins would be the backend's choice: refused, nothing written."""
    b = make(num_envs=3)
    run(b, 2)
    before = b.get_state()
    ids = np.array([2, 0, 2])
    with pytest.raises(ValueError, match=r"env_ids name an env more than once: \[2, 0, 2\]"):
        b.set_state(perturbed(b, before.select(ids), np.random.default_rng(2)), env_ids=ids)
    with pytest.raises(ValueError, match="more than once"):
        b.set_joint_targets(np.zeros((3, len(b.actuated_joint_names))), env_ids=ids)
    after = b.get_state()
    assert all(np.array_equal(getattr(before, f), getattr(after, f)) for f in vars(before)), "refused, yet written"


def test_a_runaway_object_is_flagged_at_once(make: Maker) -> None:
    """An object flying at twice the divergence rule's speed (MAX_QVEL) is flagged by the very next
    step, on every backend: an engine's own speed cap must not hold it at the rule's limit (PhysX
    kept such an object at exactly 1,000 m/s, counted as healthy, until it was 100 m away)."""
    from eadex.backends.base import MAX_QVEL

    b = make(num_envs=2)
    s = b.get_state()
    s.object_pos[0, 2] += 0.5  # in the air: nothing slows it
    s.object_linvel[0] = [2.0 * MAX_QVEL, 0.0, 0.0]
    b.set_state(s)
    assert b.step().tolist() == [True, False]


def test_set_state_moves_links(make: Maker) -> None:
    """Derived quantities follow set_state at once: link poses reflect the new wrist and object pose."""
    b = make()
    s = b.get_state()
    s.object_pos[0] += [0.03, -0.02, 0.1]
    s.hand_qpos[0, b.hand_joint_names.index("right/wrist_z")] += 0.07
    tip = b.spec.hands[-1].qualify(b.spec.hands[-1].fingertip_links[1])
    before, _ = b.link_poses([tip, "object/bottom"])
    b.set_state(s)
    after, quat = b.link_poses([tip, "object/bottom"])
    np.testing.assert_allclose(after[0, 0] - before[0, 0], [0.0, 0.0, 0.07], atol=1e-6)
    np.testing.assert_allclose(after[0, 1], s.object_pos[0], atol=1e-6)
    np.testing.assert_allclose(quat[0, 1], s.object_quat[0], atol=1e-6)


# ---------------------------------------------------------------------------------- control
PD_CASES = [("right/joint_1.0", 0.8), ("right/wrist_yaw", 0.3), ("right/wrist_pitch", -0.3), ("right/wrist_z", 0.05)]


@pytest.mark.parametrize("name,delta", PD_CASES, ids=[c[0].split("/")[1] for c in PD_CASES])
def test_pd_target_reached(make: Maker, tol: dict[str, float], name: str, delta: float) -> None:
    """A step change of one PD target is reached within tolerance in 2 s (rad, or m for wrist_z)."""
    b = make()
    s = hands_away(b)
    target = actuated_qpos(b, s)
    k = b.actuated_joint_names.index(name)
    target[0, k] += delta
    b.set_joint_targets(target)
    run(b, int(round(2.0 / b.spec.control_dt)))
    err = joint(b, b.get_state(), name)[0] - target[0, k]
    assert abs(err) < tol["pd_reach_rad"], f"{name}: error {err} after 2 s"
    # the other joints held their pose
    others = np.delete(actuated_qpos(b, b.get_state())[0] - target[0], k)
    assert np.max(np.abs(others)) < tol["pd_reach_rad"]


def test_joint_limits_hold(make: Maker, tol: dict[str, float]) -> None:
    """A finger PD target 1 rad beyond a limit: the joint settles within limit + margin and
    overshoots at most ``limit_overshoot_rad`` on the way in (it arrives at > 10 rad/s)."""
    b = make()
    s = hands_away(b)
    name = "right/joint_1.0"
    k = b.actuated_joint_names.index(name)
    lo, hi = b.actuated_limits[k]
    overshoot_tol = tol.get("limit_overshoot_rad", 0.1)
    for bound, push in ((hi, 1.0), (lo, -1.0)):
        target = actuated_qpos(b, s)
        target[0, k] = bound + push
        b.set_joint_targets(target)
        worst = bound
        for _ in range(int(round(1.0 / b.spec.control_dt))):
            run(b, 1)
            q = joint(b, b.get_state(), name)[0]
            worst = max(worst, q) if push > 0 else min(worst, q)
        assert abs(q - bound) <= tol["limit_margin_rad"], f"{name} rests at {q}, limit {bound}"
        assert abs(worst - bound) <= overshoot_tol, f"{name} overshot to {worst}, limit {bound}"


#: (hand, joint, from, to): PD steps whose spring term kp·|to − from| exceeds the force limit, so the
#: drive saturates: the Ability hand's fingers across their whole range (kp 40 × 2.09 rad against
#: a 50 N·m limit, ~5 g links) and a 3 rad wrist roll step (kp 60-80 × 3 rad against 50-100 N·m).
SATURATING_STEPS = [
    ("ability", "right/index_q1", 0.0, 2.0944),
    ("ability", "right/thumb_q1", 0.0, -2.0944),
    ("ability", "right/wrist_roll", -1.5, 1.5),
    ("allegro", "right/wrist_roll", 1.5, -1.5),
    ("inspire", "right/wrist_roll", -1.5, 1.5),
]


@pytest.mark.parametrize("hand,name,start,end", SATURATING_STEPS, ids=[f"{c[0]}-{c[1][6:]}" for c in SATURATING_STEPS])
def test_saturated_pd_stays_stable(
    make: Maker, tol: dict[str, float], hand: str, name: str, start: float, end: float
) -> None:
    """A PD step large enough to saturate the joint's force limit neither diverges nor flings any
    joint (every hand joint under 100 rad/s), and the target is reached within 1 s."""
    b = make(hand, "box")
    s = hands_away(b)
    s = set_hand_pose(b, {name: start}, s)
    target = actuated_qpos(b, s)
    k = b.actuated_joint_names.index(name)
    target[0, k] = end
    b.set_joint_targets(target)
    fastest = 0.0
    for _ in range(int(round(1.0 / b.spec.control_dt))):
        run(b, 1)
        fastest = max(fastest, float(np.abs(b.get_state().hand_qvel).max()))
    assert fastest < 100.0, f"{hand} {name}: a hand joint reached {fastest:.3g} rad/s"
    err = joint(b, b.get_state(), name)[0] - end
    assert abs(err) < tol["pd_reach_rad"], f"{hand} {name}: error {err} after 1 s"


def test_mimic_joints_track(make: Maker, tol: dict[str, float]) -> None:
    """Inspire mimic joints follow ``multiplier * source + offset`` while the sources move."""
    b = make("inspire", "box")
    s = hands_away(b)
    target = actuated_qpos(b, s)
    steps = int(round(1.5 / b.spec.control_dt))
    checked = 0
    for k in range(steps):
        frac = min(1.0, k / (steps / 2))
        for h in b.spec.hands:
            for m in h.mimic:
                a = b.actuated_joint_names.index(h.qualify(m.source))
                lo, hi = b.actuated_limits[a]
                target[0, a] = lo + (0.1 + 0.6 * frac) * (hi - lo)
        b.set_joint_targets(target)
        run(b, 1)
        st = b.get_state()
        for h in b.spec.hands:
            for m in h.mimic:
                want = m.multiplier * joint(b, st, h.qualify(m.source)) + m.offset
                err = joint(b, st, h.qualify(m.joint)) - want
                assert abs(err[0]) < tol["mimic_rad"], f"{h.side}/{m.joint} off by {err[0]} at step {k}"
                checked += 1
    assert checked > 0, "the Inspire config should have mimic joints"


# ---------------------------------------------------------------------------------- physics
def test_free_fall(make: Maker, tol: dict[str, float]) -> None:
    """An object released high above the platform follows z0 - g t²/2 (+ semi-implicit Euler error)."""
    b = make(object_pos=(0.0, 0.0, 1.0))
    hands_away(b)
    g = -b.spec.gravity[2]
    dt = b.spec.timestep
    z0 = b.get_state().object_pos[0, 2]
    steps = int(round(0.2 / b.spec.control_dt))
    for k in range(1, steps + 1):
        run(b, 1)
        s = b.get_state()
        t = k * b.spec.control_dt
        err = s.object_pos[0, 2] - (z0 - 0.5 * g * t * t)
        assert abs(err) <= tol["freefall_extra_m"] + g * dt * t / 2, f"t={t:.3f}: z error {err}"
        assert abs(s.object_linvel[0, 2] + g * t) <= 0.01 + g * dt, f"t={t:.3f}: vz {s.object_linvel[0, 2]}"
    np.testing.assert_allclose(s.object_pos[0, :2], 0.0, atol=1e-6)
    np.testing.assert_allclose(s.object_angvel[0], 0.0, atol=1e-6)


def test_resting_object_platform_force(make: Maker, tol: dict[str, float]) -> None:
    """A settled object pushes on the platform with m·g: summed platform normal force on its parts."""
    b = make()
    hands_away(b)
    run(b, int(round(1.0 / b.spec.control_dt)))
    forces = []
    for _ in range(10):
        run(b, 1)
        c = b.contacts()
        col = c.target_index("platform")
        parts = [c.body_index("object/bottom"), c.body_index("object/top")]
        forces.append(c.force[0, parts, col].sum(axis=0))
        pos = c.position[0, c.body_index("object/bottom"), col]
    f = np.mean(forces, axis=0)
    mg = sum(b.spec.object.masses) * -b.spec.gravity[2]
    assert abs(f[2] - mg) <= tol["rest_force_rel"] * mg, f"platform force {f}, m·g = {mg}"
    assert np.linalg.norm(f[:2]) <= 0.05 * mg, f"resting force should be vertical, got {f}"
    assert abs(pos[2] - b.spec.platform.top_z) < 0.005, f"contact point {pos} not on the platform top"
    assert bool(b.spec.platform.contains_xy(pos[:2]))
    # nothing touches the hands
    hand_rows = slice(0, len(b.hand_link_names))
    assert np.all(c.force[0, hand_rows] == 0.0)


def _lid_target(b: SimBackend) -> tuple[np.ndarray, float]:
    """(xy centre, top z) of the lid's upper face in the world, from the top part mesh."""
    mesh: trimesh.Trimesh = trimesh.load(b.spec.object.part_meshes[1], force="mesh")  # type: ignore[assignment]
    pos, quat = b.link_poses(["object/top"])
    v = transform_points(pos[0, 0], quat[0, 0], np.asarray(mesh.vertices))
    ztop = float(v[:, 2].max())
    upper = v[v[:, 2] > ztop - 0.002]
    return upper[:, :2].mean(axis=0), ztop


def test_fingertip_press_on_lid(make: Maker) -> None:
    """An index fingertip pushed down on the lid: contact on that link vs ``object/top``, force up."""
    b = make("allegro", "box")
    s = hands_away(b)
    hand = b.spec.hands[-1]
    tips = [hand.qualify(t) for t in hand.fingertip_links]
    index = hand.qualify(hand.fingertip_links[1])
    pitch = 1.2
    # choose the roll that makes the index fingertip the lowest fingertip by the widest margin
    best: tuple[float, float] = (-np.inf, 0.0)
    for roll in np.linspace(-0.6, 0.6, 13):
        s = set_hand_pose(b, {"right/wrist_roll": roll, "right/wrist_pitch": pitch}, s)
        pos, _ = b.link_poses(tips)
        z = pos[0, :, 2]
        margin = float(np.min(np.delete(z, 1)) - z[1])
        best = max(best, (margin, float(roll)))
    assert best[0] > 0.01, f"no wrist roll makes {index} the lowest fingertip (margin {best[0]})"
    s = set_hand_pose(b, {"right/wrist_roll": best[1], "right/wrist_pitch": pitch}, s)
    xy, ztop = _lid_target(b)
    tip_pos = b.link_poses([index])[0][0, 0]
    goal = np.array([xy[0], xy[1], ztop + 0.03])
    wrist = {f"right/wrist_{a}": joint(b, s, f"right/wrist_{a}")[0] + d for a, d in zip("xyz", goal - tip_pos)}
    s = set_hand_pose(b, wrist, s)
    run(b, 10)
    row, col = b.contacts().body_index(index), CONTACT_TARGETS.index("object/top")
    target = actuated_qpos(b, s)
    kz = b.actuated_joint_names.index("right/wrist_z")
    touched = None
    for k in range(200):
        target[0, kz] -= 0.001
        b.set_joint_targets(target)
        run(b, 1)
        if np.linalg.norm(b.contacts().force[0, row, col]) > 0.05:
            touched = k
            break
    assert touched is not None, f"{index} never touched the lid"
    target[0, kz] -= 0.02  # push 2 cm further down: ~7 N through the wrist PD
    b.set_joint_targets(target)
    run(b, 30)
    c = b.contacts()
    f = c.force[0, row, col]
    assert f[2] > 1.0, f"force on the fingertip from the lid should point up, got {f}"
    assert f[2] > 2.0 * np.linalg.norm(f[:2]), f"normal force should be mostly vertical, got {f}"
    on_lid = np.linalg.norm(c.force[0, : len(b.hand_link_names), col], axis=-1)
    assert c.bodies[int(np.argmax(on_lid))] == index, f"lid force attributed to {c.bodies[int(np.argmax(on_lid))]}"
    lid = c.force[0, c.body_index("object/top"), c.target_index("hand")]
    assert lid[2] < -1.0, f"the lid should be pushed down by the hand, got {lid}"
    p = c.position[0, row, col]
    assert abs(p[2] - ztop) < 0.01, f"contact point {p} should lie on the lid top (z={ztop})"
    assert np.linalg.norm(p - b.link_poses([index])[0][0, 0]) < 0.03
    # a report restricted to some columns: those as in the full report, the others zero
    for only in (("object/bottom", "object/top"), ("platform", "hand")):
        part = b.contacts(targets=only)
        assert part.bodies == c.bodies and part.targets == c.targets
        cols = [c.target_index(t) for t in only]
        rest = [k for k in range(len(CONTACT_TARGETS)) if k not in cols]
        assert np.array_equal(part.force[..., cols, :], c.force[..., cols, :]), only
        assert np.array_equal(part.position[..., cols, :], c.position[..., cols, :]), only
        assert not part.force[..., rest, :].any() and not part.position[..., rest, :].any(), only
    assert np.abs(b.contacts(targets=("object/top",)).force[0, row, col]).max() > 1.0
    with pytest.raises(KeyError, match="unknown contact targets"):
        b.contacts(targets=("table",))


# ---------------------------------------------------------------------------------- object assistance
def _assisted(make: Maker, num_envs: int = 1, **overrides: object) -> tuple[SimBackend, SimState]:
    """A backend with the hands away and DexMachina's full assistance gains on every env."""
    b = make(num_envs=num_envs, **overrides)
    s = hands_away(b)
    b.set_object_assist_gains(AssistGains.constant(num_envs, 1000.0, 10.0, 50.0))
    return b, s


def test_assist_follows_demo_trajectory(make: Maker, tol: dict[str, float]) -> None:
    """Full gains, hands away: the object follows the built-in allegro × box demo's object
    trajectory (base still, lid 0 → 80°) within 1 cm / 5° at every control step."""
    from eadex.demo import builtin

    b, s = _assisted(make)
    demo = resample_demo(builtin.load("allegro", "box"), b.spec.control_dt)
    pos = demo.object_pos - demo.object_pos[0] + s.object_pos[0]
    s.object_pos[:], s.object_quat[:], s.object_angle[:] = pos[0], demo.object_quat[0], demo.object_angle[0]
    b.set_state(s)
    p, r, a = follow(b, pos, demo.object_quat, demo.object_angle)
    assert np.degrees(demo.object_angle[-1]) > 60.0
    assert p.max() <= tol["assist_pos_m"], f"position error up to {p.max():.4f} m"
    assert r.max() <= tol["assist_rot_deg"] and a.max() <= tol["assist_rot_deg"], (r.max(), a.max())


def test_assist_follows_free_trajectory(make: Maker, tol: dict[str, float]) -> None:
    """Zero gravity, object lifted clear of the platform: 5/3/2 cm, yaw 20° and roll 15° about world
    axes, lid +60° over 2 s followed within 1 cm / 5°, then settled on the last frame (~1 mm)."""
    b, s = _assisted(make, gravity=(0.0, 0.0, 0.0))
    s.object_pos[:, 2] += 0.03
    b.set_state(s)
    rot = np.radians([15.0, 0.0, 20.0])
    traj = ramp_trajectory(s.object_pos[0], s.object_quat[0], s.object_angle[0], 120, [0.05, 0.03, 0.02], rot, 1.05)
    p, r, a = follow(b, *traj, settle=30)
    assert p.max() <= tol["assist_pos_m"], f"position error up to {p.max():.4f} m"
    assert r.max() <= tol["assist_rot_deg"] and a.max() <= tol["assist_rot_deg"], (r.max(), a.max())
    assert p[-1, 0] < 2e-3 and r[-1, 0] < 0.5 and a[-1, 0] < 0.5, (p[-1], r[-1], a[-1])


def test_assist_drags_object_across_platform(make: Maker, tol: dict[str, float]) -> None:
    """Gravity on: 5 cm, yaw 20° and lid +60° on the platform. The object goes along, lagging by no
    more than the friction it drags (mu·m·g/kp, mu = 1) plus the tolerance."""
    b, s = _assisted(make)
    traj = ramp_trajectory(s.object_pos[0], s.object_quat[0], s.object_angle[0], 120, [0.05, 0, 0], [0, 0, 0.35], 1.05)
    p, r, a = follow(b, *traj, settle=30)
    lag = sum(b.spec.object.masses) * -b.spec.gravity[2] / 1000.0
    assert p.max() <= lag + tol["assist_slide_extra_m"], f"position error up to {p.max():.4f} m (lag {lag:.4f})"
    assert b.get_state().object_pos[0, 0] - s.object_pos[0, 0] > 0.035
    assert r.max() <= tol["assist_rot_deg"] and a.max() <= tol["assist_rot_deg"], (r.max(), a.max())


def test_assist_zero_gains_leave_object_untouched(make: Maker) -> None:
    """Zero gains (with a target set) and an assisted neighbour env give states bit-identical to no
    assistance call at all, while the assisted env's object moves."""
    ref, zero, mixed = make(num_envs=2), make(num_envs=2), make(num_envs=2)
    g = AssistGains.constant(2, 1000.0, 10.0, 50.0)
    g.kp[1] = g.kv[1] = 0.0
    for b, gains in ((zero, AssistGains.zeros(2)), (mixed, g)):
        b.set_object_assist_gains(gains)
        s = b.get_state()
        b.set_object_assist_target(s.object_pos + [0.03, 0.0, 0.0], s.object_quat, s.object_angle + 0.8)
    runs = [_noisy_run(b, 40, 11, 0.05) for b in (ref, zero, mixed)]
    for k, (x, y, z) in enumerate(zip(*runs)):
        assert_state_equal(x, y, f"step {k}, zero gains: ")
        assert_state_equal(x.select(np.array([1])), z.select(np.array([1])), f"step {k}, unassisted env: ")
    assert runs[2][-1].object_angle[0] > 0.6 and runs[0][-1].object_angle[0] < 0.05


def test_assist_gains_per_env(make: Maker, tol: dict[str, float]) -> None:
    """Per-env gains: full (base and lid reach the target), hinge only with a 0.05 N·m bound below the
    lid's weight torque (lid stays shut), base only (base moves, lid shut), zero (nothing moves)."""
    b = make(num_envs=4)
    s = hands_away(b)
    g = AssistGains.constant(4, 1000.0, 10.0, 50.0)
    g.kp[1, :6] = g.kv[1, :6] = 0.0
    g.limit[1, 6] = 0.05
    g.kp[2, 6] = g.kv[2, 6] = 0.0
    g.kp[3] = g.kv[3] = 0.0
    b.set_object_assist_gains(g)
    b.set_object_assist_target(s.object_pos + [0.03, 0.0, 0.0], s.object_quat, s.object_angle + 1.05)
    run(b, 120)
    e = b.get_state()
    moved = np.linalg.norm(e.object_pos - s.object_pos, axis=1)
    ang = np.degrees(e.object_angle - s.object_angle)
    lag = sum(b.spec.object.masses) * -b.spec.gravity[2] / 1000.0 + tol["assist_slide_extra_m"]
    assert abs(moved[0] - 0.03) <= lag and abs(ang[0] - 60.0) <= tol["assist_rot_deg"], (moved, ang)
    assert moved[1] < 2e-3 and ang[1] < 10.0, (moved, ang)
    assert abs(moved[2] - 0.03) <= lag and ang[2] < 10.0, (moved, ang)
    assert moved[3] < 2e-3 and abs(ang[3]) < 1.0, (moved, ang)


# ---------------------------------------------------------------------------------- runs
def _noisy_run(b: SimBackend, steps: int, seed: int, scale: float) -> list[SimState]:
    rng = np.random.default_rng(seed)
    base = actuated_qpos(b, b.get_state())
    lim = np.asarray(b.actuated_limits)
    out = []
    for _ in range(steps):
        t = np.clip(base + rng.normal(0.0, scale, base.shape), lim[:, 0], lim[:, 1])
        b.set_joint_targets(t)
        run(b, 1)
        out.append(b.get_state())
    return out


def test_same_seed_same_trajectory(make: Maker) -> None:
    """Two fresh backends, same seed and same (random) actions: bit-identical trajectories."""
    a, c = make(num_envs=2, seed=7), make(num_envs=2, seed=7)
    a.seed(3)
    c.seed(3)
    ta, tc = _noisy_run(a, 40, 11, 0.05), _noisy_run(c, 40, 11, 0.05)
    for k, (x, y) in enumerate(zip(ta, tc)):
        assert_state_equal(x, y, f"step {k}: ")
    fa, fc = a.contacts(), c.contacts()
    assert np.array_equal(fa.force, fc.force) and np.array_equal(fa.position, fc.position)


# Every hand × object on every backend, 4 envs × 200 steps, is tested through EaDexEnv in
# tests/test_env.py::test_every_task_builds_and_steps_200_without_nan.


# ---------------------------------------------------------------------------------- misuse
def test_misuse_errors(make: Maker) -> None:
    """Clear errors: wrong target/state shapes (naming expected vs got), unknown link, use after close."""
    b = make(num_envs=2)
    a = len(b.actuated_joint_names)
    with pytest.raises(ValueError, match=rf"\(2, {a}\)"):
        b.set_joint_targets(np.zeros((2, a + 1)))
    with pytest.raises(ValueError, match=rf"\(1, {a}\)"):
        b.set_joint_targets(np.zeros((2, a)), env_ids=np.array([1]))
    bad = b.get_state()
    bad.object_quat = bad.object_quat[:, :3]
    with pytest.raises(ValueError, match="object_quat"):
        b.set_state(bad)
    # every backend refuses what it could not hand back as written: non-finite values, non-unit
    # quaternions (MuJoCo read both back as given; SAPIEN posed the links with the raw quaternion)
    before = b.get_state()
    for field, value in (("hand_qvel", np.nan), ("object_angvel", np.inf), ("object_quat", 2.0)):
        wrong = before.copy()
        getattr(wrong, field)[1] = value * getattr(wrong, field)[1] if field == "object_quat" else value
        with pytest.raises(ValueError, match=f"state.{field}"):
            b.set_state(wrong)
    after = b.get_state()
    assert all(np.array_equal(getattr(before, f), getattr(after, f)) for f in vars(before)), "refused, yet written"
    with pytest.raises(KeyError, match="no_such_link"):
        b.link_poses(["right/no_such_link"])
    with pytest.raises(ValueError, match="assist target quat"):
        b.set_object_assist_target(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="rows"):
        b.set_object_assist_gains(AssistGains.zeros(1))
    b.close()
    for call in (
        b.get_state,
        b.step,
        b.contacts,
        lambda: b.set_joint_targets(np.zeros((2, a))),
        lambda: b.link_poses(["object/top"]),
        lambda: b.set_state(bad),
        lambda: b.set_object_assist_gains(AssistGains.zeros(2)),
    ):
        with pytest.raises(RuntimeError):
            call()
