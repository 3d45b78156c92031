"""Error of the modelled low-cost capture (virtual D435 + MediaPipe-like detector + EaDex pipeline).

For every ground truth — the scripted operator demos (box, mixer, waffleiron; what the built-in
demos are made from) and the real ARCTIC takes in ``$EADEX_SHARED/data/arctic/sequences`` — run
:func:`eadex.demo.virtual_capture.capture_sequence` and tabulate, per sequence and hand side, the
pipeline's error against the truth: wrist and fingertip position (mm), finger-joint bend angle and
wrist orientation (deg), dropped frames and handedness swaps. Two more columns read the numbers:

* ``floor``: the same pipeline fed a *perfect* capture (exact landmarks, noise-free depth, no lag,
  no calibration error): what the pipeline itself contributes (depth read on the skin surface,
  hand-model fit).
* ``oracle``: the error of the oracle sequence (the ground truth as an ARCTIC sequence) — 0 for the
  scripted demos, the calibrated skeleton's fit residual for ARCTIC.

Every capture parameter is fixed in the modules (sources in their docstrings and in the table this
script writes); nothing here tunes them. Writes ``capture_error.md`` and ``capture_error.csv`` to
``--out`` (default results/capture_error). Usage::

    EADEX_SHARED=../shared python benchmarks/capture_error.py [--seed 0] [--max-frames N] [--fast]
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eadex.demo.ground_truth import GroundTruth, arctic_truth, crop, scripted_truth
from eadex.demo.skeleton import SkeletonHand
from eadex.demo.virtual_camera import DepthErrors, VirtualCamera
from eadex.demo.virtual_capture import CaptureParams, capture_sequence
from eadex.demo.virtual_mediapipe import LandmarkErrors
from eadex.paths import shared_dir

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402

SCRIPTED = ("box", "mixer", "waffleiron")
ARCTIC = ("mixer_use_01", "waffleiron_use_01", "ketchup_use_01")


def perfect(cam: VirtualCamera) -> tuple[CaptureParams, VirtualCamera]:
    """Capture settings with every error source off (the ``floor`` column)."""
    lm = LandmarkErrors(mean_error_palm=0.0, swap_rate=0.0, redetect_prob=1.0, world_mean_scale=False)
    d = DepthErrors(
        edge_invalid=0.0, edge_flying=0.0, random_invalid=0.0, registration_px=0.0, stereo_shadow=False, quantize=False
    )
    p = CaptureParams(landmarks=lm, depth_lag_frames=0.0, calib_rot_deg=0.0, calib_trans_m=0.0)
    return p, replace(cam, errors=d, subpixel_px=0.0)


def parameter_rows(cam: VirtualCamera, p: CaptureParams) -> list[dict[str, str]]:
    """The capture parameters, their values and sources (fixed before any success rate was looked at)."""
    lm, e = p.landmarks, cam.errors
    vis, occ = lm.error_palm()
    sig = 1000 * float(cam.depth_sigma(0.75))
    lag, rot, tr = p.depth_lag_frames, p.calib_rot_deg, 1000 * p.calib_trans_m
    rows = [
        (
            "colour / aligned depth",
            f"{cam.width}×{cam.height} @ {cam.fps:.0f} fps, fx=fy={cam.fx:.1f} px",
            "D435 datasheet: colour FOV 69.4°×42.5° (16:9)",
        ),
        (
            "stereo focal length",
            f"{cam.depth_focal_px:.1f} px",
            "½·848 / tan(87°/2): datasheet depth HFOV 87°; 848×480 is the D435 optimum (Intel tuning white paper)",
        ),
        ("baseline", f"{1000 * cam.baseline_m:.0f} mm", "D435 datasheet"),
        ("subpixel RMS", f"{cam.subpixel_px} px", "Intel, librealsense #3904 ('best to use about 0.08')"),
        ("depth RMS σ_z = z²·s/(f·B)", f"{sig:.1f} mm at 0.75 m", "Intel depth-tuning white paper"),
        (
            "min range / depth unit",
            f"{cam.min_depth_m} m / {1000 * cam.depth_unit_m:.0f} mm",
            "librealsense #999 (D435 minZ at 848×480) / SDK default",
        ),
        (
            "silhouette holes / flying px",
            f"{e.edge_invalid:.0%} / {e.edge_flying:.0%} of pixels at a >{100 * e.edge_jump_m:.0f} cm step",
            "assumption",
        ),
        ("random holes", f"{e.random_invalid:.0%}", "assumption"),
        ("stereo shadow", "geometric (right imager 50 mm to the right)", "geometry"),
        ("colour–depth registration", f"N(0, {e.registration_px} px) per axis per take", "assumption"),
        ("colour–depth time offset", f"U(±{lag}) frame per take", "assumption (nearest-timestamp pairing)"),
        ("extrinsic calibration", f"N(0, {rot}°), N(0, {tr:.0f} mm) per axis", "assumption"),
        (
            "2D landmark error",
            f"{lm.mean_error_palm:.1%} of palm size (visible {vis:.1%}, occluded {occ:.1%})",
            "Zhang et al. 2020 (arXiv 2006.10214) Table 1; visible/occluded split: assumption",
        ),
        (
            "temporal structure",
            f"{lm.correlated_share:.0%} AR(1), τ = {lm.correlation_frames:.0f} frames",
            "assumption",
        ),
        (
            "world landmarks",
            f"same metric error, ×{lm.world_depth_ratio:.0f} along the view axis, mean-size hand",
            "assumption (monocular depth/scale ambiguity)",
        ),
        (
            "dropout",
            f"< {lm.min_visible_area:.0%} of the silhouette visible, or the wrist off-image",
            "assumption (presence threshold 0.5)",
        ),
        ("re-detection", f"p = {lm.redetect_prob}", "palm detector AP 95.7 % (MediaPipe Hands)"),
        ("handedness swaps", f"{lm.swap_rate:.0%} of detected hand-frames", "assumption"),
        ("smoothing (paper eq. 3)", f"σ = {p.smooth_sigma} frames", "the built-in demos' σ"),
    ]
    return [{"parameter": a, "value": b, "source": c} for a, b, c in rows]


def run_one(gt: GroundTruth, seed: int, model: SkeletonHand, label: str, floor: bool) -> list[dict[str, Any]]:
    """Capture ``gt`` once (and, with ``floor``, once more perfectly); one row per hand side."""
    t0 = time.time()
    _, rep = capture_sequence(
        gt.sequence, gt.camera, seed, truth_keypoints=gt.keypoints, geometry=gt.geometry, model=model
    )
    fl = None
    if floor:
        p, cam = perfect(gt.camera)
        _, fl = capture_sequence(
            gt.sequence, cam, seed, truth_keypoints=gt.keypoints, geometry=gt.geometry, params=p, model=model
        )
    rows = []
    for row in rep.rows():
        s = row["side"]
        row.update(
            truth=gt.source,
            pipeline_hand=label,
            camera_distance_m=float(np.linalg.norm(gt.camera.position - gt.keypoints[s][:, 0].mean(0))),
            oracle_wrist_mm_median=gt.oracle_wrist_mm[s],
            wall_s=time.time() - t0,
        )
        if fl is not None:
            h = fl.hands[s]
            row.update(
                floor_wrist_mm_median=h.wrist_mm.median,
                floor_fingertip_mm_median=h.fingertip_mm.median,
                floor_joint_angle_deg_median=h.joint_angle_deg.median,
            )
        rows.append(row)
    print(
        f"{rep.sequence:>20} [{label}]: "
        + "  ".join(
            f"{r['side']} wrist {r['wrist_mm_median']:.1f} mm, tips {r['fingertip_mm_median']:.1f} mm" for r in rows
        )
        + f"  ({time.time() - t0:.0f} s)",
        flush=True,
    )
    return rows


COLUMNS = [
    ("sequence", "sequence"),
    ("side", "side"),
    ("seed", "seed"),
    ("pipeline_hand", "pipeline hand"),
    ("in_view_frames", "frames in view"),
    ("dropped_frames", "dropped"),
    ("mislabelled_frames", "handedness swaps"),
    ("wrong_hand_frames", "wrong hand kept"),
    ("visible_fraction", "landmarks visible"),
    ("wrist_mm_mean", "wrist mean (mm)"),
    ("wrist_mm_median", "wrist median"),
    ("wrist_mm_p95", "wrist p95"),
    ("fingertip_mm_mean", "tip mean (mm)"),
    ("fingertip_mm_median", "tip median"),
    ("fingertip_mm_p95", "tip p95"),
    ("joint_angle_deg_mean", "joint mean (°)"),
    ("joint_angle_deg_median", "joint median"),
    ("joint_angle_deg_p95", "joint p95"),
    ("wrist_rot_deg_median", "wrist rot median (°)"),
    ("raw_wrist_mm_median", "wrist median unsmoothed"),
    ("floor_wrist_mm_median", "floor wrist"),
    ("floor_fingertip_mm_median", "floor tip"),
    ("floor_joint_angle_deg_median", "floor joint"),
    ("oracle_wrist_mm_median", "oracle wrist"),
]


def _cells(rows: list[dict[str, Any]]) -> list[dict[str, str]]:
    out = []
    for r in rows:
        c = {}
        for k, _ in COLUMNS:
            v = r.get(k)
            if isinstance(v, float):
                c[k] = "–" if not np.isfinite(v) else (f"{v:.0%}" if k == "visible_fraction" else f"{v:.1f}")
            else:
                c[k] = "–" if v is None else str(v)
        out.append(c)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run every ground truth, write the tables, print the command and the table."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results/capture_error"))
    ap.add_argument("--max-frames", type=int, default=None, help="crop every sequence (quick runs)")
    ap.add_argument("--fast", action="store_true", help="no floor column, no default-skeleton ARCTIC rows")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    command = "python benchmarks/capture_error.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    start = time.time()
    rows: list[dict[str, Any]] = []
    truths: list[tuple[GroundTruth, SkeletonHand, str]] = []
    for obj in SCRIPTED:
        gt = scripted_truth(obj)
        truths.append((gt, gt.pipeline_model, "default skeleton"))
    notes = []
    root = shared_dir()
    if root is None:
        notes.append("EADEX_SHARED not set: the ARCTIC rows were skipped.")
    else:
        for seq in ARCTIC:
            gt = arctic_truth(
                root / "data/arctic/sequences" / f"{seq}.npy", root / "data/arctic/objects", 0, args.max_frames
            )
            truths.append((gt, gt.pipeline_model, "skeleton calibrated to s01"))
            if not args.fast:
                truths.append((gt, SkeletonHand(), "default skeleton"))
    seeds: dict[str, int] = {}
    for gt, model, label in truths:
        if args.max_frames is not None and gt.sequence.num_frames > args.max_frames:
            gt = crop(gt, 0, args.max_frames)
        # one take per sequence, seeds seed, seed+1, ... as generate_data numbers them (independent
        # per-take draws across sequences; both hand models of a sequence see the same take)
        seed = seeds.setdefault(gt.sequence.name, args.seed + len(seeds))
        rows += run_one(gt, seed, model, label, floor=not args.fast)
    cam0 = truths[0][0].camera
    out = args.out
    C.write_csv(out / "capture_error.csv", rows)
    table = C.markdown_table(_cells(rows), [k for k, _ in COLUMNS], [h for _, h in COLUMNS])
    md = [
        "# Capture error of the modelled low-cost capture\n\n",
        f"Command: `{command}` (sequence i captured with seed {args.seed} + i, column `seed`).\n\n",
        "Per sequence and hand side: the EaDex capture pipeline (`record_session`: robust-depth "
        "back-projection, online skeleton fit; then Gaussian smoothing) run on a virtual RealSense D435 "
        "and MediaPipe-like detections of a known motion, against that motion. Errors in the world frame "
        "over the frames where the true wrist is in the image; `floor`: the same pipeline given a perfect "
        "capture; `oracle`: the ground-truth sequence's own error. Medians unless stated.\n\n",
        table,
        "\nReading the table: `dropped` counts every frame without an accepted detection, including the "
        "frames where the hand is outside the image (ARCTIC's hands rest beside the body at the start and "
        "end of a take); errors are scored only on `frames in view`. `handedness swaps`: detections carrying "
        "the other hand's label; `wrong hand kept`: frames where such a detection won its label and the other "
        "hand's keypoints were fitted. `landmarks visible`: share of landmarks not occluded (self-occlusion "
        "included). The pipeline lifts with `surface` lifting (`eadex/demo/lift.py`: every landmark's depth "
        "plus the hand model's radius there votes for the wrist depth; the earlier `rays` lifting read the "
        "depth at the wrist pixel, i.e. the skin of the wrist/forearm, and had a ~29 mm `floor`). Where most "
        "landmarks are occluded (ARCTIC takes, the object in front) their votes pull the hand towards the "
        "camera and the `floor` stays high. `default skeleton` rows "
        "(ARCTIC): the pipeline without a per-subject hand; its fingers are ~3 cm longer than ARCTIC's MANO "
        "chains, so the fit bends them (floor joint error 35–40°).\n",
        "\n## Capture parameters (fixed from published figures or stated assumptions)\n\n",
        C.markdown_table(parameter_rows(cam0, CaptureParams()), ["parameter", "value", "source"]),
        "\n",
        C.info_block(C.machine_info()),
    ]
    md += [f"\n{n}\n" for n in notes]
    md.append(f"\nTotal wall time {time.time() - start:.0f} s.\n")
    path = C.atomic_write_text(out / "capture_error.md", "".join(md))
    print(f"\n{command}\nwrote {path} and {out / 'capture_error.csv'}\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
