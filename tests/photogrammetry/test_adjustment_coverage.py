"""One-camera epochs: a track-wide height error is not averaged down, and useless epochs are dropped by σ."""

from __future__ import annotations

import numpy as np

from photogrammetry.adjustment.coverage import add_height_systematic, drop_useless, horizontal_sigma_m
from photogrammetry.points import Trajectory


def _track(n_views):
    n = len(n_views)
    xyz = np.column_stack([np.linspace(-2, 2, n), np.full(n, 9.0), np.full(n, 0.85)])
    return Trajectory(1, np.arange(n) * 0.1, np.arange(n), xyz, np.broadcast_to(1e-4 * np.eye(3), (n, 3, 3)),
                      np.asarray(n_views))


def test_height_systematic_moves_along_the_ray_by_range_over_height():
    T = np.eye(4)
    R_world_cam = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # looking north, level
    T[:3, :3] = R_world_cam.T
    T[:3, 3] = -R_world_cam.T @ np.array([0.0, 0.0, 3.85])  # 3 m above the 0.85 m reference height
    tr = _track([1, 2, 1])
    out = add_height_systematic([tr], {(1, 0.0): 0, (1, 0.2): 0}, T[None], (0.0, 0.0, 0.0), 0.1)[0]
    # the ray drops 3 m over ~9 m: a 0.1 m height error is ~0.3 m along the ground
    d = tr.xyz_m[0] - [0, 0, 3.85]
    expect = 0.1 * np.linalg.norm(d[:2]) / abs(d[2])
    assert abs(horizontal_sigma_m(out.cov_m2[:1])[0] - np.hypot(expect, 0.01)) < 1e-3
    assert np.allclose(out.cov_m2[1], tr.cov_m2[1])  # two-camera epochs untouched
    assert np.linalg.eigvalsh(out.cov_m2[2]).min() > 0


def test_drop_useless_only_one_camera_epochs_and_records_why():
    tr = _track([1, 2, 1, 1])
    cov = tr.cov_m2.copy()
    cov[1] = cov[2] = np.eye(3)  # 1 m σ: a two-camera epoch is kept, a one-camera one dropped
    tr = Trajectory(1, tr.t_s, tr.frame, tr.xyz_m, cov, tr.n_views)
    kept, dropped = drop_useless([tr], 0.5)
    assert kept[0].frame.tolist() == [0, 1, 3]
    assert [d["t_s"] for d in dropped] == [0.2] and "sigma" in dropped[0]["why"]
    assert drop_useless([tr], None)[1] == []


def test_tracked_point_height_is_measured_on_two_camera_epochs_above_the_ground_plane():
    from photogrammetry.adjustment.coverage import TRACKED_POINTS, tracked_point_height
    from photogrammetry.points import Trajectory

    rng = np.random.default_rng(2)
    n = 40
    e, nn = rng.uniform(-5, 5, n), rng.uniform(0, 10, n)
    plane = (0.02, -0.01, 100.0)
    u = plane[0] * e + plane[1] * nn + plane[2] + 0.9 + rng.normal(0, 0.03, n)
    views = np.where(np.arange(n) % 4 == 0, 1, 2)
    u[views == 1] += 5.0  # one-camera epochs do not measure the height
    tr = Trajectory(track_id=1, t_s=np.arange(n) * 0.1, frame=np.arange(n), xyz_m=np.column_stack([e, nn, u]),
                    cov_m2=np.broadcast_to(np.eye(3) * 1e-4, (n, 3, 3)).copy(), n_views=views,
                    frame_label="local-enu")
    out = tracked_point_height([tr], plane, "head")
    assert out["point"] == "head" and out["definition"] == TRACKED_POINTS["head"]
    assert out["epochs"] == int(np.sum(views == 2))
    assert abs(out["height_above_ground_m"] - 0.9) < 0.02
    assert 0.015 < out["height_spread_m"] < 0.05
    assert "height_above_ground_m" not in tracked_point_height([tr], None)


def test_the_point_definition_sigma_is_vertical_and_common_to_every_epoch():
    from photogrammetry.adjustment.coverage import add_point_definition_sigma
    from photogrammetry.points import Trajectory

    n = 5
    cov = np.broadcast_to(np.diag([1e-4, 2e-4, 3e-4]), (n, 3, 3)).copy()
    tr = Trajectory(track_id=1, t_s=np.arange(n) * 0.1, frame=np.arange(n), xyz_m=np.zeros((n, 3)), cov_m2=cov,
                    n_views=np.full(n, 2), frame_label="local-enu")
    out = add_point_definition_sigma([tr], 0.015)[0]
    assert np.allclose(out.cov_m2[:, 2, 2], 3e-4 + 0.015**2)
    assert np.allclose(out.cov_m2[:, :2, :2], cov[:, :2, :2]) and np.allclose(out.cov_m2[:, :2, 2], 0)
    assert np.allclose(tr.cov_m2, cov)  # the input is not changed
