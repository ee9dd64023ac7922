"""Triangulation: DLT (= cv2.triangulatePoints), optimal two-view, N-view refinement, thesis real data."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.triangulation import (
    project_with_jacobian,
    refine_points,
    triangulate_dlt,
    triangulate_optimal_two_view,
    undistort_to_pixels,
)

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import CAMERAS, make_rig  # noqa: E402


def _rig_views(n=200, sigma=0.5, seed=0):
    rig = make_rig(n_epochs=n, seed=seed)
    rng = np.random.default_rng(seed)
    X = rig.tracks[1].xyz_m
    cams = [rig.calibrations[c].camera for c in CAMERAS]
    Ts = [rig.T_cam_world[c] for c in CAMERAS]
    uv = np.stack([rig.project(c, X)[0] for c in CAMERAS])
    both = np.all(np.isfinite(uv), axis=(0, 2)) & rig.project("left", X)[1] & rig.project("right", X)[1]
    uv = uv[:, both] + rng.normal(0, sigma, uv[:, both].shape)
    return cams, Ts, uv, X[both]


def test_dlt_equals_cv2_triangulate_points():
    cams, Ts, uv, _ = _rig_views(sigma=0.5)
    X = triangulate_dlt(cams, Ts, uv, normalised=False)
    ideal = [undistort_to_pixels(c, uv[i]) for i, c in enumerate(cams)]
    P = [c.K @ T[:3] for c, T in zip(cams, Ts)]
    Xh = cv2.triangulatePoints(P[0], P[1], ideal[0].T, ideal[1].T)
    np.testing.assert_allclose(X, (Xh[:3] / Xh[3]).T, atol=1e-9)  # the plain system is cv2's
    # the normalised system minimises a differently weighted algebraic error: a little apart, not far
    assert np.abs(triangulate_dlt(cams, Ts, uv) - X).max() < 0.01


def test_exact_pixels_give_exact_points_for_all_methods():
    cams, Ts, uv, truth = _rig_views(sigma=0.0)
    for method in (triangulate_dlt, triangulate_optimal_two_view):
        np.testing.assert_allclose(method(cams, Ts, uv), truth, atol=1e-7)
    np.testing.assert_allclose(refine_points(cams, Ts, uv).xyz_m, truth, atol=1e-8)


def test_noise_band_and_covariance_of_refinement():
    cams, Ts, uv, truth = _rig_views(n=600, sigma=0.5)
    ref = refine_points(cams, Ts, uv, np.broadcast_to(0.25 * np.eye(2), uv.shape[:2] + (2, 2)))
    err = ref.xyz_m - truth
    nees = np.mean(np.einsum("ni,nij,nj->n", err, np.linalg.inv(ref.cov_m2), err)) / 3
    assert 0.7 < nees < 1.3
    rmse = np.sqrt(np.mean(np.sum(err**2, axis=1)))
    assert 0.005 < rmse < 0.02  # ≈ 10.5 mm at 6 m (MEASURED.md)
    rms_res = np.sqrt(np.nanmean(ref.residual_px**2))
    assert 0.2 < rms_res < 0.5  # one redundancy in four coordinates: ≈ 0.5/√2 · ... px
    dlt = np.sqrt(np.mean(np.sum((triangulate_dlt(cams, Ts, uv) - truth) ** 2, axis=1)))
    assert abs(dlt - rmse) / rmse < 0.1


def test_missing_views_are_nan_and_n_view_works():
    cams, Ts, uv, truth = _rig_views(sigma=0.0)
    uv = uv.copy()
    uv[1, :5] = np.nan
    X = triangulate_dlt(cams, Ts, uv)
    assert np.all(np.isnan(X[:5])) and np.all(np.isfinite(X[5:]))
    three = np.concatenate([uv, uv[:1]])  # a third, duplicated camera: still exact
    np.testing.assert_allclose(triangulate_dlt(cams + cams[:1], Ts + Ts[:1], three)[5:], truth[5:], atol=1e-7)
    with pytest.raises(InputError):
        triangulate_dlt(cams, Ts[:1], uv)
    with pytest.raises(InputError):
        triangulate_optimal_two_view(cams + cams[:1], Ts + Ts[:1], three)


def test_projection_jacobian_matches_numerical():
    cams, Ts, _, truth = _rig_views(sigma=0.0)
    _, J = project_with_jacobian(cams[0], Ts[0], truth[:5])
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        num = (project_with_jacobian(cams[0], Ts[0], truth[:5] + d)[0]
               - project_with_jacobian(cams[0], Ts[0], truth[:5] - d)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, :, k], num, rtol=1e-5, atol=1e-4)


# ---------------------------------------------------------------- real data: thesis static grid (16 cm rig)
def _thesis(shared: Path):
    root = shared / "thesis_static_grid_16cm"
    c1 = json.loads((root / "calibration" / "16-1.json").read_text())
    c2 = json.loads((root / "calibration" / "16-2.json").read_text())
    st = json.loads((root / "calibration" / "16stereo.json").read_text())
    cams = [CameraModel(n, 640, 480, np.array(c["camera_matrix"]), np.ravel(c["distortion_coeffs"]))
            for n, c in (("1", c1), ("2", c2))]
    T2 = np.eye(4)
    T2[:3, :3] = np.array(st["rotation_matrix"])
    T2[:3, 3] = np.ravel(st["translation_vector"])
    pts = json.loads((root / "image_points.json").read_text())["grid"]
    ids = sorted(pts["points"], key=int)
    uv = np.array([[pts["points"][i][f"camera{k}_px"] for i in ids] for k in (1, 2)], dtype=float)
    return root, cams, [np.eye(4), T2], ids, uv, pts["true_distances_mm"]["pairs"]


def test_thesis_grid_dlt_reproduces_thesis_output(shared_data):
    root, cams, Ts, ids, uv, _ = _thesis(shared_data)
    X = triangulate_dlt(cams, Ts, uv, normalised=False)  # mm, camera-1 frame; the thesis's own plain DLT
    for j, pid in enumerate(ids):
        line = (root / "localization_output" / "grid" / f"2018-05-07-at-18-10-{pid}.txt").read_text().split("\n")[0]
        thesis = np.array([float(v) for v in line.split()[1:4]])
        np.testing.assert_allclose(X[j], thesis, atol=0.1)


def test_thesis_grid_distances_dlt_vs_optimal(shared_data):
    _, cams, Ts, ids, uv, pairs = _thesis(shared_data)
    X_dlt = triangulate_dlt(cams, Ts, uv)
    X_opt = triangulate_optimal_two_view(cams, Ts, uv)
    index = {int(p): j for j, p in enumerate(ids)}
    err_dlt = [np.linalg.norm(X_dlt[index[a]] - X_dlt[index[b]]) - d for a, b, d in pairs]
    err_opt = [np.linalg.norm(X_opt[index[a]] - X_opt[index[b]]) - d for a, b, d in pairs]
    # single-run thesis numbers: 390-407 mm across, 150-263 mm along: errors of up to ~65 mm
    assert np.max(np.abs(err_dlt)) < 70 and np.max(np.abs(err_opt)) < 70
    assert abs(np.mean(np.abs(err_dlt)) - np.mean(np.abs(err_opt))) < 5
