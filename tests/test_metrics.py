"""ADD-AUC on hand-computed poses: a constant offset, a lid rotation (the part mean), an early
termination, and the AUC's trapezoid on a grid from 0."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from eadex import objects
from eadex.metrics import ADD3_THRESHOLDS, ADD_THRESHOLDS, add_auc, auc, sample_part_points

#: a hinge about world z through the origin: the top part's points at radius r move 2 r sin(θ/2)
OBJ = SimpleNamespace(hinge_axis=(0.0, 0.0, 1.0), hinge_origin=(0.0, 0.0, 0.0))
PTS = (np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]]), np.array([[0.05, 0.0, 0.0], [0.0, 0.05, 0.0]]))


def _traj(t: int, dx: float = 0.0, angle: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pos = np.tile([dx, 0.0, 0.0], (t, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (t, 1))
    return pos, quat, np.full(t, angle)


def test_thresholds_are_1mm_steps_from_0_to_10_and_3_cm() -> None:
    assert len(ADD_THRESHOLDS) == 101 and ADD_THRESHOLDS[-1] == pytest.approx(0.10)
    assert len(ADD3_THRESHOLDS) == 31 and ADD3_THRESHOLDS[0] == 0.0 and ADD3_THRESHOLDS[1] == pytest.approx(0.001)


def test_constant_offset_of_1_cm() -> None:
    r = add_auc(OBJ, PTS, _traj(8, dx=0.0105), _traj(8))  # type: ignore[arg-type]
    # ADD = 1.05 cm for both parts: success 0 up to 10 mm, 1 from 11 mm; trapezoid: half of the
    # 10-11 mm step plus 19 (3 cm) / 89 (10 cm) whole steps
    assert r["add_auc3"] == pytest.approx(19.5 / 30)
    assert r["add_auc"] == pytest.approx(89.5 / 100)


def test_lid_rotation_moves_only_the_top_part() -> None:
    theta = 2 * math.asin(0.0255 / (2 * 0.05))  # top points at r = 5 cm move 2.55 cm
    r = add_auc(OBJ, PTS, _traj(4, angle=theta), _traj(4))  # type: ignore[arg-type]
    # bottom 0, top 2.55 cm: the part mean is 1.275 cm, a success from 13 mm on
    assert r["add_auc3"] == pytest.approx(17.5 / 30)
    assert r["add_auc"] == pytest.approx(87.5 / 100)


def test_frames_after_an_early_termination_count_as_failures() -> None:
    full = add_auc(OBJ, PTS, _traj(10), _traj(10))  # type: ignore[arg-type]
    half = add_auc(OBJ, PTS, _traj(5), _traj(5), horizon=10)  # type: ignore[arg-type]
    assert full["add_auc3"] == 1.0 and half["add_auc3"] == pytest.approx(0.5) and half["add_auc"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="horizon"):
        add_auc(OBJ, PTS, _traj(5), _traj(5), horizon=4)  # type: ignore[arg-type]


def test_non_finite_add_is_a_failure() -> None:
    assert auc(np.array([0.0, np.nan, np.inf, 0.0]), ADD3_THRESHOLDS) == pytest.approx(0.5)


def test_auc_is_the_trapezoid_from_zero() -> None:
    # one frame at exactly 1 mm: success 0 at t = 0, 1 from t = 1 mm (ADD <= t)
    assert auc(np.array([0.001]), np.array([0.0, 0.001, 0.002])) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="from 0"):
        auc(np.array([0.0]), np.array([0.001, 0.002]))


@pytest.mark.parametrize("name", objects.names())
@pytest.mark.parametrize("n", [500, 100])
def test_part_points_are_distinct_vertices(name: str, n: int) -> None:
    """Each part's ADD points: all its vertices once when it has at most ``n``, else ``n`` distinct
    ones; never a vertex twice (which would weight it in the mean distance)."""
    import trimesh

    obj = objects.get(name)
    for path, pts in zip(obj.part_meshes, sample_part_points(obj, n=n)):
        v = np.asarray(trimesh.load(path, force="mesh").vertices)
        assert len(pts) == min(n, len(v)) and len(np.unique(pts, axis=0)) == len(pts)
        assert np.isin(pts.view([("", pts.dtype)] * 3), v.view([("", v.dtype)] * 3)).all()
