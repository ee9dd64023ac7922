"""A project's output folder as the plan's site, and the comparison with its trajectory (the file plumbing).

A small run folder is written with the project's own writers: the rig's cameras as calibrations and
``poses.json`` (with a pose covariance), control points on a tilted ground, target rows whose camera sets and
pixel σ are known, the offset model and the frame rate, and a trajectory whose stated covariance is set to a
known multiple of what the plan predicts there. The site must carry each of those, and the comparison must
recover the multiple per camera set.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from photogrammetry.association import target_id
from photogrammetry.calibration.io_json import save_calibration
from photogrammetry.camera import Calibration
from photogrammetry.cameras_io.stereotrack_json import write_poses_json
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.planning.grid import PixelNoise, predict_with_height
from photogrammetry.planning.precision import TrackModel
from photogrammetry.planning.site import site_from_project
from photogrammetry.planning.validate import compare_with_trajectory
from photogrammetry.points import Trajectory
from photogrammetry.table_io import write_observations, write_trajectories
from tests.planning._rig import rig_site

PLANE = (0.01, -0.02, 0.3)  # u = a e + b n + c (m)
POSE_COV = np.diag([1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4])
SIGMA_PX = {"left": 0.8, "right": 1.3}


def _write_run(folder, site):
    names = [c.name for c in site.cameras]
    for d in ("calibrate", "adjust", "observe", "track"):
        (folder / d).mkdir(parents=True)
    for c in site.cameras:
        save_calibration(folder / "calibrate" / f"{c.name}.json", Calibration(c.camera, {}, 0.3))
        (folder / "track" / f"video_{c.name}.json").write_text(json.dumps({"fps": 10.0}))
    write_poses_json(folder / "adjust" / "poses.json", names, [c.T_cam_world for c in site.cameras], "local-enu",
                     [POSE_COV] * len(names))
    rows = ["id,e_m,n_m,u_m,sigma_e_m,sigma_n_m,sigma_u_m,role"]
    for k, (e, n) in enumerate([(-5, 5), (5, 5), (0, 20), (-4, 15), (6, 12)]):
        rows.append(f"G{k},{e},{n},{PLANE[0] * e + PLANE[1] * n + PLANE[2]},0.005,0.005,0.005,control")
    (folder / "observe" / "control_enu.csv").write_text("\n".join(rows) + "\n")
    (folder / "observe" / "association.json").write_text(json.dumps(
        {"centroid_offset": {"sigma_m": 0.004, "tau_s": 0.3}}))
    t = np.round(np.arange(40) / 10.0, 3)
    seen_by = [names if 10 <= k < 30 else names[:1] for k in range(len(t))]  # one camera at both ends
    cam, pid, times, uv, cov = [], [], [], [], []
    for k, who in enumerate(seen_by):
        for name in who:
            cam.append(names.index(name))
            pid.append(target_id(1, t[k]))
            times.append(t[k])
            uv.append([500.0, 400.0])
            cov.append(np.diag([SIGMA_PX[name] ** 2, 4.0]))
    n = len(cam)
    write_observations(folder / "observe" / "observations.csv", Observations(
        tuple(names), np.array(cam), np.zeros(n, int), np.array(times), np.array(pid), np.array(["target"] * n),
        np.array(uv), np.array(cov)))
    return t, seen_by


def test_the_site_carries_what_the_run_measured(tmp_path):
    site = rig_site(tmp_path)
    _write_run(tmp_path / "run", site)
    got = site_from_project(tmp_path / "run")
    assert [c.name for c in got.cameras] == ["left", "right"] and got.frame == "local-enu"
    np.testing.assert_allclose(got.cameras[1].T_cam_world, site.cameras[1].T_cam_world, atol=1e-12)
    np.testing.assert_allclose(got.ground_plane, PLANE, atol=1e-9)
    np.testing.assert_allclose(got.pose_cov["right"], POSE_COV)
    assert got.sigma_px == pytest.approx(SIGMA_PX) and got.fps == 10.0
    assert (got.offset_sigma_m, got.offset_tau_s) == (0.004, 0.3)


def test_the_comparison_recovers_a_known_multiple_per_camera_set(tmp_path):
    site0 = rig_site(tmp_path)
    folder = tmp_path / "run"
    t, seen_by = _write_run(folder, site0)
    site = site_from_project(folder)
    noise = PixelNoise(1.0, 0.015)
    track = TrackModel(10.0, 21, 0.5, (1.6, 0.12), 0.03, site.offset_sigma_m, site.offset_tau_s, 0.015)
    xyz = np.column_stack([np.linspace(-1, 1, len(t)), np.full(len(t), 12.0), np.full(len(t), 1.9)])
    two = [k for k, w in enumerate(seen_by) if len(w) == 2]
    known = tuple(float(np.median([np.sqrt(predict_with_height(site, xyz[k], tuple(seen_by[k]), noise, track)[m][3, 3])
                                   for k in two])) for m in (0, 1))
    stated = []
    for k, who in enumerate(seen_by):  # stated = 2x the plan on two-camera epochs, 3x on one-camera ones
        c = predict_with_height(site, xyz[k], tuple(who), noise, track, None if len(who) == 2 else known)[1][:3, :3]
        stated.append(c * (2.0 if len(who) == 2 else 3.0) ** 2)
    write_trajectories(folder / "adjust" / "trajectory_local.csv", [Trajectory(
        1, t, np.arange(len(t)), xyz, np.array(stated), np.array([len(w) for w in seen_by]))])
    cmp = compare_with_trajectory(site, folder, noise, track)
    n_views = np.array([len(c) for c in cmp.cameras])
    ratio = cmp.sigma_h_plan_m / cmp.sigma_h_stated_m
    np.testing.assert_allclose(ratio[n_views == 2], 0.5, rtol=1e-9)
    np.testing.assert_allclose(ratio[n_views == 1], 1 / 3, rtol=1e-9)
    assert cmp.interior.sum() == len(t) - 20  # 1 s from each end of the 4 s track at 10 fps


def test_a_project_without_control_points_spread_on_the_ground_is_refused(tmp_path):
    site = rig_site(tmp_path)
    _write_run(tmp_path / "run", site)
    (tmp_path / "run" / "observe" / "control_enu.csv").write_text("id,e_m,n_m,u_m\nG0,0,0,0\n")
    with pytest.raises(InputError, match="no ground plane"):
        site_from_project(tmp_path / "run")
