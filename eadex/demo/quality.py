"""Quality report of a retargeted demonstration (dataclass + JSON), incl. a MuJoCo penetration check.

Per side: fingertip position error after scaling (mm; robot fingertip vs its scaled human target),
joint-limit violations over all actuated joints (must be 0), frame-to-frame smoothness (largest
per-frame step and median finger jerk) and the retargeting speed. For the whole demo: the number of
frames in which a robot hand penetrates the object deeper than 5 mm at the reference pose, read
from MuJoCo's collision results (``data.contact.dist``) in the scene the MuJoCo backend builds.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from eadex.demo.retargeted import RetargetedDemo
from eadex.objects.config import ObjectConfig

PENETRATION_DEPTH = 0.005


@dataclass(frozen=True)
class SideQuality:
    """Quality numbers of one side."""

    fingertip_error_mm_median: float
    fingertip_error_mm_p95: float
    fingertip_error_mm_per_tip: tuple[float, ...]
    joint_limit_violations: int
    max_step_rad: float
    finger_jerk_rad_s3_median: float
    frames: int
    fps: float  # retargeting speed, frames per second of compute
    scale: float


@dataclass(frozen=True)
class QualityReport:
    """Quality of one (sequence, hand) retargeting; ``penetration_frames`` is None when not checked."""

    name: str
    hand: str
    sides: dict[str, SideQuality]
    penetration_frames: int | None = None
    penetration_max_mm: float | None = None
    penetration_object: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        return asdict(self)

    def to_json(self) -> str:
        """One JSON object."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> QualityReport:
        """Inverse of :meth:`to_dict`."""
        sides = {}
        for k, v in d["sides"].items():
            v = dict(v)
            v["fingertip_error_mm_per_tip"] = tuple(v["fingertip_error_mm_per_tip"])
            sides[k] = SideQuality(**v)
        return cls(name=d["name"], hand=d["hand"], sides=sides, penetration_frames=d.get("penetration_frames"),
                   penetration_max_mm=d.get("penetration_max_mm"), penetration_object=d.get("penetration_object"),
                   notes=tuple(d.get("notes", ())))

    def summary(self) -> str:
        """Human-readable lines."""
        out = [f"{self.name} -> {self.hand}"]
        for s, q in self.sides.items():
            out.append(
                f"  {s:5s}: fingertip error median {q.fingertip_error_mm_median:.1f} mm, p95 "
                f"{q.fingertip_error_mm_p95:.1f} mm | limit violations {q.joint_limit_violations} | "
                f"max step {q.max_step_rad:.3f} rad | {q.frames} frames at {q.fps:.0f} frames/s (scale {q.scale:g})"
            )
        if self.penetration_frames is not None:
            out.append(f"  penetration > {PENETRATION_DEPTH * 1000:.0f} mm: {self.penetration_frames} frames "
                       f"(max {self.penetration_max_mm:.1f} mm, object {self.penetration_object})")
        out += [f"  note: {n}" for n in self.notes]
        return "\n".join(out)


def side_quality(
    qpos: np.ndarray, lower: np.ndarray, upper: np.ndarray, tip_error: np.ndarray, fps: float, seconds: float,
    scale: float,
) -> SideQuality:
    """Numbers of one side from its actuated joints (T, A) with limits, tip errors (T, n) m and timing."""
    e = tip_error * 1000.0
    viol = int(np.sum((qpos < lower - 1e-9) | (qpos > upper + 1e-9)))
    step = float(np.abs(np.diff(qpos, axis=0)).max()) if len(qpos) > 1 else 0.0
    fingers = qpos[:, 6:]
    jerk = float(np.median(np.abs(np.diff(fingers, 3, axis=0)))) * fps**3 if len(qpos) > 3 else 0.0
    return SideQuality(
        fingertip_error_mm_median=float(np.median(e)),
        fingertip_error_mm_p95=float(np.percentile(e, 95)),
        fingertip_error_mm_per_tip=tuple(float(v) for v in np.median(e, 0)),
        joint_limit_violations=viol,
        max_step_rad=step,
        finger_jerk_rad_s3_median=jerk,
        frames=int(len(qpos)),
        fps=float(len(qpos) / max(seconds, 1e-9)),
        scale=float(scale),
    )


def penetration(demo: RetargetedDemo, obj: ObjectConfig, depth: float = PENETRATION_DEPTH) -> tuple[int, float]:
    """(frames with hand–object penetration deeper than ``depth``, deepest penetration in mm) in MuJoCo.

    Builds the scene with the MuJoCo backend, writes the reference state of every frame (hands at
    ``demo.qpos``, mimic joints expanded, object at its pose and angle) and reads ``contact.dist``
    of every hand–object geom pair after ``mj_forward``."""
    from eadex import hands
    from eadex.backends._mjcf_build import COL_BOTTOM, COL_HAND, COL_TOP
    from eadex.backends.base import SimState
    from eadex.backends.mujoco_backend import MujocoBackend
    from eadex.scene import SceneSpec

    cfgs = tuple(hands.get(demo.hand, s) for s in demo.sides)  # type: ignore[arg-type]
    sim = MujocoBackend(SceneSpec(hands=cfgs, object=obj), 1)
    try:
        act = list(sim.actuated_joint_names)
        hq = np.zeros((demo.num_frames, len(sim.hand_joint_names)))
        idx = {n: i for i, n in enumerate(sim.hand_joint_names)}
        for j, n in enumerate(sim.hand_joint_names):
            if n in act:
                hq[:, j] = demo.qpos[:, act.index(n)]
        for h in cfgs:
            for m in h.mimic:
                hq[:, idx[h.qualify(m.joint)]] = m.multiplier * demo.qpos[:, act.index(h.qualify(m.source))] + m.offset
        data = sim._datas[0]  # the backend exposes no MjData accessor; read-only use after set_state
        geom_col = sim._b.geom_col
        frames, deepest = 0, 0.0
        z = np.zeros((1, len(sim.hand_joint_names)))
        for t in range(demo.num_frames):
            sim.set_state(SimState(hq[t : t + 1], z, demo.object_pos[t : t + 1], demo.object_quat[t : t + 1],
                                   np.zeros((1, 3)), np.zeros((1, 3)), demo.object_angle[t : t + 1], np.zeros(1)))
            worst = 0.0
            for c in range(data.ncon):
                con = data.contact[c]
                k1, k2 = geom_col[con.geom[0]], geom_col[con.geom[1]]
                if {k1, k2} & {COL_HAND} and {k1, k2} & {COL_BOTTOM, COL_TOP} and -con.dist > worst:
                    worst = -float(con.dist)
            deepest = max(deepest, worst)
            frames += int(worst > depth)
        return frames, deepest * 1000.0
    finally:
        sim.close()


def build_report(name: str, hand: str, results: dict[str, Any], fps: float) -> QualityReport:
    """A :class:`QualityReport` (no penetration check) from :func:`eadex.demo.retarget.retarget_demo` results."""
    from eadex.demo.retarget import hand_model

    sides = {}
    for side, res in results.items():
        m = hand_model(hand, side)
        sides[side] = side_quality(res.qpos, m.kin.lower, m.kin.upper, res.tip_error, fps, res.seconds, m.scale)
    return QualityReport(name=name, hand=hand, sides=sides)
