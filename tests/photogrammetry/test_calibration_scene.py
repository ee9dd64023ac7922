"""Acceptance on the demo scene's ray-traced chessboard views (truth known), five seeds.

Views are rendered with ``photogrammetry.scene.calib_views`` exactly as the scene writer does (18 single-camera
views per camera, 10 stereo pairs at 5.5-11 m; stereo boards in front of the backdrop instead of the
courtyard). Slow: about 1 min per seed on two cores.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera
from photogrammetry.calibration.stereo import calibrate_stereo

scene = pytest.importorskip("photogrammetry.scene.calib_views")
from photogrammetry.scene.presets import get_preset  # noqa: E402
from photogrammetry.scene.rig import ray_grid, rig_poses_site  # noqa: E402
from photogrammetry.scene.video import encode  # noqa: E402
from photogrammetry.scene.writer import BOARD, N_SINGLE_VIEWS, N_STEREO_PAIRS, scene_cameras  # noqa: E402

EXTRINSICS = ("rx", "ry", "rz", "tx", "ty", "tz")


def _image(grid, T, background, rng) -> np.ndarray:
    lin = scene.render_board_view(grid, T, BOARD, background)
    return cv2.cvtColor(encode(lin, rng.normal(0.0, 1.0, lin.shape).astype(np.float32)), cv2.COLOR_RGB2GRAY)


def _calibrate_seed(seed: int):
    cams = dict(zip(("left", "right"), scene_cameras("paper-track1")[:2]))
    T_site = dict(zip(("left", "right"), rig_poses_site(get_preset("paper-track1").rig)))
    rng = np.random.default_rng([seed, 2])
    grids = {c: ray_grid(cams[c], 2) for c in cams}
    backgrounds = {c: scene.backdrop(grids[c], seed) for c in cams}
    cals = {}
    for c in cams:
        poses = scene.single_camera_poses(cams[c], BOARD, N_SINGLE_VIEWS, rng)
        views = [(f"{c}_{i:02d}", _image(grids[c], T, backgrounds[c], rng)) for i, T in enumerate(poses)]
        cals[c] = calibrate_camera(views, BOARD.spec, CalibrationOptions(), c)
    boards = scene.stereo_poses((cams["left"], cams["right"]), (T_site["left"], T_site["right"]), BOARD,
                                N_STEREO_PAIRS, rng)
    pairs = [(f"pair{i:02d}", _image(grids["left"], T_site["left"] @ T, backgrounds["left"], rng),
              _image(grids["right"], T_site["right"] @ T, backgrounds["right"], rng)) for i, T in enumerate(boards)]
    stereo = calibrate_stereo(cals["left"], cals["right"], pairs, BOARD.spec)
    T_rl = T_site["right"] @ np.linalg.inv(T_site["left"])
    return cams, stereo, T_rl


def measure(seeds=range(5)) -> list[dict]:
    """Per seed: relative focal errors, principal-point errors (px), baseline error (mm), rotation error (deg)
    and the errors divided by their reported σ."""
    rows = []
    for seed in seeds:
        cams, stereo, T_rl = _calibrate_seed(seed)
        row = {"seed": seed, "z": []}
        for cal in (stereo.left, stereo.right):
            true, est = cams[cal.camera.name], cal.camera
            err = np.array([est.fx - true.fx, est.fy - true.fy, est.cx - true.cx, est.cy - true.cy])
            row[cal.camera.name] = {"f_rel": err[:2] / [true.fx, true.fy], "c_px": err[2:]}
            row["z"] += list(err / [cal.std[k] for k in ("fx", "fy", "cx", "cy")])
        rvec = cv2.Rodrigues(stereo.R_right_left @ T_rl[:3, :3].T)[0].ravel()
        row["baseline_mm"] = (stereo.baseline_m - np.linalg.norm(T_rl[:3, 3])) * 1e3
        row["rotation_deg"] = float(np.degrees(np.linalg.norm(rvec)))
        row["z"] += list(np.r_[rvec, stereo.t_right_left_m - T_rl[:3, 3]] / [stereo.std[k] for k in EXTRINSICS])
        rows.append(row)
    return rows


@pytest.mark.slow
def test_demo_scene_calibration_accuracy_and_sigma_over_five_seeds():
    # Bands: fx, fy 0.3 % and baseline 2 mm (the targets); cx, cy and rotation at the targets x 2,
    # because the scene's 18 views per camera leave σ(cx) ≈ 0.6-0.9 px (measured, and confirmed by the
    # errors): an error of 1 px is then a 1-1.5 σ event. σ must explain every error (|z| < 3).
    rows = measure()
    for row in rows:
        for cam in ("left", "right"):
            assert np.all(np.abs(row[cam]["f_rel"]) < 0.003), row
            assert np.all(np.abs(row[cam]["c_px"]) < 2.0), row
        assert abs(row["baseline_mm"]) < 2.0 and row["rotation_deg"] < 0.1, row
    z = np.concatenate([row["z"] for row in rows])
    assert np.abs(z).max() < 3.0, np.round(z, 2)


def test_photogrammetric_units_recover_the_scene_table1():
    # the scene builds its cameras from the paper's Table 1 (PhotoModeler c, K1, K2) through a 2-term fit of
    # OpenCV's k1, k2; converting back fits again over the image's own radius range, so K1/K2 agree loosely
    from photogrammetry.calibration.photogrammetric import photogrammetric_parameters
    from photogrammetry.camera import Calibration
    from photogrammetry.scene.rig import PAPER_LEFT, PAPER_RIGHT, PIXEL_PITCH_MM

    for cam, paper in zip(scene_cameras("paper-track1")[:2], (PAPER_LEFT, PAPER_RIGHT)):
        p = photogrammetric_parameters(Calibration(cam, {}, 0.0), pixel_pitch_mm=PIXEL_PITCH_MM)
        assert p.c_mm == pytest.approx(paper.c_mm, abs=1e-9)
        assert p.K1 == pytest.approx(paper.K1, rel=0.06) and p.K2 == pytest.approx(paper.K2, rel=0.25)
