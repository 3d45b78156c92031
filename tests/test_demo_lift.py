"""Back-projection, robust wrist depth, and the two rotation estimators on synthetic RGB-D views."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from eadex.demo.constants import mano_to_mediapipe
from eadex.demo.frames import Intrinsics
from eadex.demo.lift import KEYPOINT_RADIUS_M, backproject, lift_hand, project, robust_depth
from eadex.demo.skeleton import SkeletonHand

K = Intrinsics(fx=610.0, fy=605.0, cx=322.0, cy=241.0, width=640, height=480)


def test_backprojection_exact() -> None:
    rng = np.random.default_rng(0)
    u, v, z = rng.uniform(0, 640, 50), rng.uniform(0, 480, 50), rng.uniform(0.2, 2.0, 50)
    p = backproject(u, v, z, K)
    np.testing.assert_allclose(p[:, 0], (u - K.cx) * z / K.fx, rtol=1e-14)
    np.testing.assert_allclose(project(p, K), np.stack([u, v], 1), atol=1e-9)
    # synthetic depth of a tilted plane: back-projecting every pixel lands on the plane
    vv, uu = np.mgrid[0:480, 0:640].astype(np.float64)
    n, d0 = np.array([0.1, -0.2, 1.0]), 0.8
    ray = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones_like(uu)], -1)
    depth = (d0 / (ray @ n)).astype(np.float32)
    pts = backproject(uu, vv, depth, K)
    np.testing.assert_allclose(pts @ n, d0, atol=1e-5)
    assert robust_depth(depth, 320.0, 240.0) == np.float32(depth[240, 320])


def test_robust_depth_holes_and_outliers() -> None:
    rng = np.random.default_rng(1)
    depth = np.full((100, 100), 0.6, np.float32) + rng.normal(scale=0.002, size=(100, 100)).astype(np.float32)
    depth[rng.random((100, 100)) < 0.6] = 0.0  # 60 % holes
    depth[45:48, 45:60] = 2.5  # a background stripe: ~half of the valid window pixels
    fly = rng.random((100, 100)) < 0.1
    depth[fly] = rng.uniform(0.7, 3.0, size=fly.sum())  # flying pixels
    depth[52, 50] = np.nan
    z = robust_depth(depth, 50, 50, radius=5)
    assert z is not None and abs(z - 0.6) < 0.003
    assert robust_depth(np.zeros((100, 100), np.float32), 50, 50) is None
    assert robust_depth(depth, 500, 50) is None  # outside the image


def synthetic_view(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(true keypoints cam (21,3) MP order, pixels (noisy), world landmarks (noisy, centred), depth)."""
    rng = np.random.default_rng(seed)
    hand = SkeletonHand()
    pose = np.abs(rng.normal(scale=0.4, size=45)) * np.tile([0, 0, 1.0], 15)  # flexion about z-ish
    rot = Rotation.random(random_state=seed).as_rotvec()
    wrist = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.4, 0.7)])
    kp = hand.keypoints(torch.tensor(rot)[None], torch.tensor(pose)[None], torch.tensor(wrist)[None])[0].numpy()
    if np.any(kp[:, 2] < 0.15):
        kp[:, 2] += 0.2
    kp = mano_to_mediapipe(kp)
    px = project(kp, K) + rng.normal(scale=1.5, size=(21, 2))
    world = kp - kp.mean(0) + rng.normal(scale=0.004, size=(21, 3))  # MediaPipe-like: centred, noisy
    # depth image: background at 1.2 m, a disc per keypoint at the skin surface (8 mm in front), z-buffered
    depth = np.full((480, 640), 1.2, np.float32)
    vv, uu = np.mgrid[0:480, 0:640]
    for i in np.argsort(-kp[:, 2]):
        c = project(kp[i], K)
        rad = 0.009 * K.fx / kp[i, 2]
        m = (uu - c[0]) ** 2 + (vv - c[1]) ** 2 < rad**2
        depth[m] = np.minimum(depth[m], kp[i, 2] - 0.008)
    depth += rng.normal(scale=0.003, size=depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.3] = 0.0
    return kp, px, world, depth


def test_lift_methods_on_synthetic_views() -> None:
    errs: dict[str, list[float]] = {"rays": [], "kabsch": []}
    for seed in range(30):
        kp, px, world, depth = synthetic_view(seed)
        for method in errs:
            h = lift_hand(px, world, depth, K, method=method)  # type: ignore[arg-type]
            assert h is not None
            # compare shapes about the wrist: the wrist depth bias (skin offset) is common to both
            errs[method].append(float(np.linalg.norm((h.keypoints - h.keypoints[0]) - (kp - kp[0]), axis=1).mean()))
        wrist = lift_hand(px, world, depth, K)
        assert wrist is not None and np.linalg.norm(wrist.keypoints[0] - kp[0]) < 0.02
    mean = {m: 1000 * float(np.mean(e)) for m, e in errs.items()}
    print(f"lift: mean keypoint error about the wrist, rays {mean['rays']:.1f} mm, kabsch {mean['kabsch']:.1f} mm")
    assert mean["rays"] < 10.0
    assert mean["rays"] < mean["kabsch"]


def test_lift_without_wrist_depth() -> None:
    kp, px, world, depth = synthetic_view(0)
    depth[:] = 0.0
    assert lift_hand(px, world, depth, K) is None


def test_surface_lift_removes_the_skin_and_forearm_bias() -> None:
    """The depth at the wrist pixel is the forearm's skin (here 3 cm in front of the joint) and every
    landmark's depth its skin (the model's radius in front): "rays" inherits the wrist pixel's bias,
    "surface" (votes of all landmarks) does not."""
    err: dict[str, list[float]] = {"rays": [], "surface": []}
    vv, uu = np.mgrid[0:480, 0:640]
    for seed in range(20):
        kp, px, world, depth = synthetic_view(seed)
        rng = np.random.default_rng(100 + seed)
        depth = np.full((480, 640), 1.2, np.float32)
        for i in np.argsort(-kp[:, 2]):
            c = project(kp[i], K)
            front = 0.03 if i == 0 else KEYPOINT_RADIUS_M[i]
            m = (uu - c[0]) ** 2 + (vv - c[1]) ** 2 < (0.009 * K.fx / kp[i, 2]) ** 2
            depth[m] = np.minimum(depth[m], kp[i, 2] - front)
        depth += rng.normal(scale=0.002, size=depth.shape).astype(np.float32)
        for method in err:
            h = lift_hand(px, world, depth, K, method=method)  # type: ignore[arg-type]
            assert h is not None
            err[method].append(float(np.linalg.norm(h.keypoints[0] - kp[0])))
    mm = {m: 1000 * float(np.median(e)) for m, e in err.items()}
    print(f"lift: median wrist error, rays {mm['rays']:.1f} mm, surface {mm['surface']:.1f} mm")
    assert mm["rays"] > 20.0  # the forearm bias
    assert mm["surface"] < 8.0
