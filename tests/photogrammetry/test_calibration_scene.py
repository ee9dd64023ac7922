"""Acceptance on the demo scene's rendered calibration views (truth known), five seeds.

Each seed renders a scene folder with the scene's own writer (a 0.1 s clip: the calibration images are what
matters) and calibrates it the way a user would, from ``board.txt`` and the ``calib/`` globs. Slow: a few
minutes per seed on two cores.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from photogrammetry.calibration.sources import calibrate_sources

writer = pytest.importorskip("photogrammetry.scene")

EXTRINSICS = ("rx", "ry", "rz", "tx", "ty", "tz")


def measure(root) -> dict:
    """Errors of the calibration of one scene folder against its truth, and the errors divided by σ."""
    board = (root / "board.txt").read_text(encoding="utf-8").strip()
    stereo = calibrate_sources(board, str(root / "calib/left/*.png"), str(root / "calib/right/*.png"),
                               str(root / "calib/stereo/left_*.png"), str(root / "calib/stereo/right_*.png"))
    truth = json.loads((root / "truth" / "cameras.json").read_text(encoding="utf-8"))["cameras"]
    row = {"z": []}
    for cal in (stereo.left, stereo.right):
        K, est = np.asarray(truth[cal.camera.name]["K"]), cal.camera
        err = np.array([est.fx - K[0, 0], est.fy - K[1, 1], est.cx - K[0, 2], est.cy - K[1, 2]])
        row[cal.camera.name] = {"f_rel": err[:2] / [K[0, 0], K[1, 1]], "c_px": err[2:]}
        row["z"] += list(err / [cal.std[k] for k in ("fx", "fy", "cx", "cy")])
    T_l, T_r = (np.asarray(truth[c]["T_cam_world"]) for c in ("left", "right"))
    T_rl = T_r @ np.linalg.inv(T_l)
    rvec = cv2.Rodrigues(stereo.R_right_left @ T_rl[:3, :3].T)[0].ravel()
    row["baseline_mm"] = (stereo.baseline_m - np.linalg.norm(T_rl[:3, 3])) * 1e3
    row["rotation_deg"] = float(np.degrees(np.linalg.norm(rvec)))
    row["z"] += list(np.r_[rvec, stereo.t_right_left_m - T_rl[:3, 3]] / [stereo.std[k] for k in EXTRINSICS])
    return row


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_demo_scene_calibration_accuracy_and_sigma_over_five_seeds(tmp_path):
    rows = []
    for seed in range(5):
        folder = writer.render_scene("paper-track1", seed, 0.1, tmp_path / f"scene{seed}")
        rows.append(measure(folder.root))
    for row in rows:
        for cam in ("left", "right"):
            assert np.all(np.abs(row[cam]["f_rel"]) < 0.003), row
            assert np.all(np.abs(row[cam]["c_px"]) < 1.0), row
        assert abs(row["baseline_mm"]) < 2.0 and row["rotation_deg"] < 0.05, row
    z = np.concatenate([row["z"] for row in rows])
    assert np.abs(z).max() < 3.0, np.round(z, 2)


def test_photogrammetric_units_recover_the_scene_table1():
    # the scene builds its cameras from the paper's Table 1 (PhotoModeler c, K1, K2) through a 2-term fit of
    # OpenCV's k1, k2; converting back fits again over the image's own radius range, so K1/K2 agree loosely
    from photogrammetry.calibration.photogrammetric import photogrammetric_parameters
    from photogrammetry.camera import Calibration
    from photogrammetry.scene.rig import PAPER_LEFT, PAPER_RIGHT, PIXEL_PITCH_MM

    for cam, paper in zip(writer.scene_cameras("paper-track1")[:2], (PAPER_LEFT, PAPER_RIGHT)):
        p = photogrammetric_parameters(Calibration(cam, {}, 0.0), pixel_pitch_mm=PIXEL_PITCH_MM)
        assert p.c_mm == pytest.approx(paper.c_mm, abs=1e-9)
        assert p.K1 == pytest.approx(paper.K1, rel=0.06) and p.K2 == pytest.approx(paper.K2, rel=0.25)
