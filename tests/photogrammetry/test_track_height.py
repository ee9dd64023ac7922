"""One camera's rows of a track measure the person's head-centre height over the ground plane, with an honest σ."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.observe.head import HEAD_RADIUS_M
from photogrammetry.observe.track_height import FEET_LEAD_M, LEAN_M, MIN_ROWS, measure_track_height
from photogrammetry.poses import invert

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import _T_cam_world  # noqa: E402

PLANE = (0.0, 0.0, 0.0)  # the ground: u = 0
T_CAM_WORLD = _T_cam_world(np.array([0.0, 0.0, 6.0]), 0.0, 30.0)  # 6 m up, 30° down, looking north
CAMERA = CameraModel("one", 1280, 720, np.array([[1000.0, 0, 640.0], [0, 1000.0, 360.0], [0, 0, 1]]),
                     np.array([-0.1, 0.05, 0.0, 0.0, 0.0]))


def _project(xyz: np.ndarray) -> np.ndarray:
    return CAMERA.project(xyz @ T_CAM_WORLD[:3, :3].T + T_CAM_WORLD[:3, 3])


def _walker(n: int = 30, height_m: float = 1.6, fps: float = 5.0, speed: float = 1.4):
    """Boxes and head-top pixels of a walker going away from the camera, head centre ``height_m`` up: its
    sole leads the ankles by ``FEET_LEAD_M`` towards the camera, its head leads them by ``LEAN_M``."""
    north = 7.0 + speed * np.arange(n) / fps
    head = np.column_stack([np.full(n, 0.8), north, np.full(n, height_m)])
    ankles = head[:, :2] - [0.0, LEAN_M]
    towards = -ankles / np.linalg.norm(ankles, axis=1, keepdims=True)  # camera centre at the origin
    sole = np.column_stack([ankles + FEET_LEAD_M * towards, np.zeros(n)])
    g = np.random.default_rng(0).normal(size=(4000, 3))
    sphere = HEAD_RADIUS_M * g / np.linalg.norm(g, axis=1, keepdims=True)
    top = np.array([[_project(c[None])[0, 0], _project(c + sphere)[:, 1].min()] for c in head])
    bottom = _project(sole)
    box = np.column_stack([bottom[:, 0] - 20.0, top[:, 1], np.full(n, 40.0), bottom[:, 1] - top[:, 1]])
    return box, top


def test_a_walker_seen_by_one_camera_measures_its_head_centre_height():
    box, top = _walker()
    th = measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top, np.arange(len(box)))
    assert th is not None and th.rows_used == len(box)
    assert th.height_m == pytest.approx(1.6, abs=0.01)
    north = 7.0 + 1.4 * np.arange(len(box)) / 5.0
    expected = np.degrees(np.median(np.arctan2(6.0 - 1.6 - HEAD_RADIUS_M, np.hypot(0.8, north))))
    assert th.depression_deg == pytest.approx(expected, abs=1.0)  # the top ray's depression
    # the box top stands in for the head top where the tracker measured none
    fallback = measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, None, np.arange(len(box)))
    assert fallback.height_m == pytest.approx(1.6, abs=0.01)
    assert th.sigma_m >= th.sigma_floor_m > 0 and set(th.to_dict()) >= {"height_m", "sigma_m", "rows_used", "why"}


def test_clipped_rows_test_nothing_and_too_few_rows_give_none():
    box, top = _walker(n=12)
    box[: 12 - MIN_ROWS + 1, 0] = 0.0  # touching the left border: only MIN_ROWS - 1 rows left
    assert measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top) is None
    box, top = _walker(n=12)
    box[:3, 0] = 0.0
    th = measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top)
    assert th.rows_used == 9 and th.rows == 12
    with pytest.raises(InputError, match="one per row"):
        measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top[:5])


def test_a_silhouette_cut_short_in_most_rows_measures_nothing():
    box, top = _walker()
    box[::3, 3] *= 0.98  # a few rows slightly short: still a person
    assert measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top) is not None
    box[:20, 3] *= 0.4  # the legs lost in two thirds of the rows: heights far below the band
    assert measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top) is None


def _ar1(rng, n: int, rho: float, sigma: float) -> np.ndarray:
    x = np.empty(n)
    x[0] = rng.normal(0, sigma)
    for k in range(1, n):
        x[k] = rho * x[k - 1] + rng.normal(0, sigma * np.sqrt(1 - rho**2))
    return x


def test_the_rows_sigma_is_honest_under_time_correlated_box_noise():
    """Box bottoms wander slowly (AR(1), ρ 0.8: the same stride, the same segmentation error over frames): the
    median's stated σ from the rows must cover its error; without the correlation it would be too small."""
    box0, top0 = _walker(n=40)
    rng = np.random.default_rng(3)
    z, z_naive = [], []
    for _ in range(300):
        box, top = box0.copy(), top0.copy()
        dv = _ar1(rng, len(box), 0.8, 2.0)
        box[:, 3] += dv
        top[:, 1] += rng.normal(0, 0.5, len(top))
        th = measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top, np.arange(len(box)))
        z.append((th.height_m - 1.6) / th.sigma_rows_m)
        z_naive.append((th.height_m - 1.6) / (th.sigma_rows_m * np.sqrt(th.n_eff / th.rows_used)))
    z, z_naive = np.array(z), np.array(z_naive)
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.4
    assert np.sqrt(np.mean(z_naive**2)) > 1.6


def test_the_prior_combines_the_measurement_with_the_population():
    box, top = _walker()
    th = measure_track_height(CAMERA, invert(T_CAM_WORLD), PLANE, box, top, population_m=(1.6, 0.12))
    mean, sigma = th.prior_m((1.7, 0.12))
    assert th.height_m < mean < 1.7 and sigma < min(th.sigma_m, 0.12)
    assert th.prior_m((1.7, 1e3))[0] == pytest.approx(th.height_m, abs=1e-6)
