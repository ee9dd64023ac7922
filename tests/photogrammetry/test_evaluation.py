"""Scoring against scene truth (photogrammetry.pipeline.evaluation) on synthetic truth with known errors, and the
OpenCV baseline on a tiny render."""

import json

import numpy as np
import pytest

from georef.local_frame import LocalFrame
from photogrammetry.pipeline.evaluation.coverage import coverage, wholly_visible
from photogrammetry.pipeline.evaluation.estimates import Estimates, read_estimates
from photogrammetry.pipeline.evaluation.trajectory_score import (
    epoch_classes,
    epoch_errors,
    error_stats,
    nees,
    truth_paths,
)

FPS = 10.0


def _truth_trajectory(n: int = 40) -> dict[str, np.ndarray]:
    """One person walking east at 1 m/s, 10 m north, centroid 1 m up; rows of both cameras (right 2 ms later)."""
    rows = {k: [] for k in ("frame", "camera", "t_s", "track_id", "centroid_e", "centroid_n", "centroid_u")}
    for cam, dt in (("left", 0.0), ("right", 0.002)):
        for f in range(n):
            t = f / FPS + dt
            for k, v in zip(rows, (f, cam, t, 1, t, 10.0, 1.0)):
                rows[k].append(v)
    return {k: np.array(v) for k, v in rows.items()}


def _estimates(t: np.ndarray, offset_m: np.ndarray, cov: np.ndarray, n_views=None, track=None) -> Estimates:
    enu = np.stack([t, np.full_like(t, 10.0), np.ones_like(t)], axis=1) + offset_m
    n = len(t)
    return Estimates(np.ones(n, np.int64) if track is None else track, np.arange(n), t, enu,
                     np.broadcast_to(cov, (n, 3, 3)).copy(),
                     np.full(n, 2) if n_views is None else n_views, "synthetic")


def test_rmse_p95_max_of_known_errors():
    paths = truth_paths(_truth_trajectory())
    t = np.arange(20) / FPS + 0.05  # between truth rows: interpolation
    horiz = np.array([0.03, 0.04] * 10)
    offset = np.zeros((20, 3))
    offset[:, 0] = horiz * np.where(np.arange(20) % 4 < 2, 1, -1)
    offset[:, 2] = -0.12  # the reported height's offset from the centroid
    s = error_stats(epoch_errors(_estimates(t, offset, np.eye(3) * 1e-4), paths))
    assert s["n"] == 20
    assert s["rmse_h_m"] == pytest.approx(np.sqrt(np.mean(horiz**2)))
    assert s["max_h_m"] == pytest.approx(0.04) and s["p95_h_m"] == pytest.approx(0.04)
    assert s["rmse_v_m"] == pytest.approx(0.12)
    assert s["rmse_3d_m"] == pytest.approx(np.sqrt(np.mean(horiz**2 + 0.12**2)))
    assert s["mean_enu_m"][2] == pytest.approx(-0.12)


def test_epoch_outside_the_truth_is_not_scored():
    paths = truth_paths(_truth_trajectory(10))
    e = epoch_errors(_estimates(np.array([0.5, 5.0]), np.zeros(3), np.eye(3)), paths)
    assert e.person.tolist() == [1, -1] and error_stats(e)["n"] == 1


def test_each_epoch_is_scored_against_the_nearest_person():
    tr = _truth_trajectory()
    second = {k: v.copy() for k, v in tr.items()}
    second["track_id"][:] = 2
    second["centroid_n"][:] = 14.0
    both = {k: np.concatenate([tr[k], second[k]]) for k in tr}
    t = np.array([1.0, 1.0])
    e = epoch_errors(_estimates(t, np.array([[0, 0.1, 0], [0, 3.8, 0]]), np.eye(3)), truth_paths(both))
    assert e.person.tolist() == [1, 2]
    assert e.error_m[:, 1] == pytest.approx([0.1, -0.2])


def test_nees_of_a_correct_covariance_is_one_per_dof():
    rng = np.random.default_rng(3)
    n = 20000
    A = rng.normal(size=(n, 3, 3)) * np.array([0.02, 0.05, 0.01])[:, None]
    cov = A @ np.transpose(A, (0, 2, 1)) + 1e-6 * np.eye(3)
    err = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    assert np.mean(nees(err, cov)) / 3 == pytest.approx(1.0, abs=0.04)
    assert np.mean(nees(err[:, :2], cov[:, :2, :2])) / 2 == pytest.approx(1.0, abs=0.04)
    assert np.mean(nees(2 * err, cov)) / 3 == pytest.approx(4.0, rel=0.05)  # 2x the error: 4x the NEES


def test_nees_dof_through_error_stats():
    rng = np.random.default_rng(4)
    paths = truth_paths(_truth_trajectory(400))
    t = np.arange(3000) / 1000 * 3.9
    cov = np.diag([0.03, 0.02, 0.05]) ** 2
    err = rng.normal(size=(3000, 3)) * np.array([0.03, 0.02, 0.05])
    s = error_stats(epoch_errors(_estimates(t, err, cov), paths))
    assert s["nees_dof_3d"] == pytest.approx(1.0, abs=0.08) and s["nees_dof_h"] == pytest.approx(1.0, abs=0.08)
    assert s["sigma_h_median_m"] == pytest.approx(np.hypot(0.03, 0.02))


def test_epoch_classes():
    paths = truth_paths(_truth_trajectory())
    t = np.arange(30) / FPS  # one estimated track over 2.9 s
    views = np.where(np.arange(30) < 12, 1, 2)
    c = epoch_classes(epoch_errors(_estimates(t, np.zeros(3), np.eye(3), n_views=views), paths))
    assert c["one_view"].sum() == 12 and c["two_view"].sum() == 18
    assert np.flatnonzero(c["track_start"]).tolist() == list(range(10))  # t - t0 < 1 s
    assert np.flatnonzero(c["track_end"]).tolist() == list(range(20, 30))


def _masks(left_whole: range, right_whole: range, n: int = 12) -> dict[str, np.ndarray]:
    rows = {k: [] for k in ("frame", "camera", "t_s", "track_id", "area_px", "visible_fraction", "clipped")}
    for cam, dt, whole in (("left", 0.0, left_whole), ("right", 0.002, right_whole)):
        for f in range(n):
            ok = f in whole
            for k, v in zip(rows, (f, cam, f / FPS + dt, 1, 500.0 if ok else 0.0, 1.0 if ok else 0.0, 0)):
                rows[k].append(v)
    return {k: np.array(v) for k, v in rows.items()}


def test_coverage_counts_moments_wholly_in_one_view_that_got_a_position():
    masks = _masks(range(0, 6), range(3, 9))
    # a partly hidden frame and a clipped one do not count as wholly visible
    masks["visible_fraction"][(masks["camera"] == "left") & (masks["frame"] == 0)] = 0.9
    masks["clipped"][(masks["camera"] == "right") & (masks["frame"] == 8)] = 1
    assert wholly_visible(masks).sum() == 10
    paths = truth_paths(_truth_trajectory())
    t = np.array([1, 2, 4, 7, 10]) / FPS + 0.002  # frame 10 is not due
    c = coverage(masks, FPS, epoch_errors(_estimates(t, np.zeros(3), np.eye(3)), paths))
    assert (c["due"], c["covered"]) == (7, 4)  # frames 1..7 due; 1, 2, 4, 7 covered
    assert (c["due_all_views"], c["covered_all_views"]) == (3, 1)  # frames 3, 4, 5 in both views


def test_read_estimates_from_the_local_trajectory_when_georef_is_missing(tmp_path):
    truth_origin = LocalFrame(37.97805, 23.783, 236.0)
    run_origin = LocalFrame.from_geodetic_points(truth_origin.geodetic_from_enu(np.array([[5.0, 12.0, 0.5]])))
    (tmp_path / "adjust").mkdir()
    (tmp_path / "observe").mkdir()
    (tmp_path / "observe" / "frame.json").write_text(json.dumps(run_origin.to_dict()))
    cov = "0.0004,0.0001,0,0.0009,0,0.0016"
    (tmp_path / "adjust" / "trajectory_local.csv").write_text(
        "track_id,frame,t_s,x_m,y_m,z_m,cov_xx_m2,cov_xy_m2,cov_xz_m2,cov_yy_m2,cov_yz_m2,cov_zz_m2,n_views,"
        f"frame_label\n1,3,0.3,1.0,-2.0,0.5,{cov},2,local-enu\n")
    est = read_estimates(tmp_path, truth_origin)
    assert est.source == "adjust/trajectory_local.csv"
    assert est.enu_m[0] == pytest.approx([6.0, 10.0, 1.0], abs=1e-4)
    assert est.cov_m2[0, 0, 1] == pytest.approx(1e-4) and est.cov_m2[0, 2, 2] == pytest.approx(0.0016)


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory):
    from photogrammetry.scene import render_scene

    out = tmp_path_factory.mktemp("scene") / "s"
    return render_scene("paper-track1", 3, 2.0, out, supersample=1, size=(320, 240)).root


def test_opencv_baseline_triangulates_true_centroids(tiny_scene):
    from photogrammetry.pipeline.evaluation.opencv_baseline import opencv_baseline
    from photogrammetry.scene import load_truth

    truth = load_truth(tiny_scene)
    b = opencv_baseline(tiny_scene, truth.masks, truth.fps, truth_paths(truth.trajectory))
    assert len(b.t_s) >= 5
    for name, cam in b.cameras.items():
        assert cam.K[0, 0] == pytest.approx(truth.cameras[name].K[0, 0], rel=0.02)
        assert cam.pnp_rms_px < 1.0
    assert b.stereo_vs_pnp_deg < 1.0
    h = np.hypot(b.error_m[:, 0], b.error_m[:, 1])
    # 320x240 at 10 m: a pixel is ~2.5 cm across and ~15 cm in depth, and two silhouettes' centroids are not one
    # point (measured: 2.4 cm RMSE, 4.2 cm max; the vertical 15 cm below the volume centroid)
    assert np.sqrt(np.mean(h**2)) < 0.08
    assert np.all(np.abs(b.error_m[:, 2]) < 0.3)
