"""Bad input to the adjustment: clear errors or warnings, never a crash."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.adjustment import AdjustmentSettings, adjust
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint

sys.path.insert(0, str(Path(__file__).parent))
from _adjustment_helpers import score  # noqa: E402
from _synthetic_rig import make_rig, observe  # noqa: E402


@pytest.fixture(scope="module")
def setup():
    rig = make_rig(n_epochs=60, seed=1)
    rng = np.random.default_rng(2)
    return rig, observe(rig, rng), rig.control_points(rng)


def _subset(obs: Observations, keep_ids) -> Observations:
    return obs.select((obs.kind != "control") | np.isin(obs.point_id, list(keep_ids)))


def test_two_control_points_keep_the_stereo_frame(setup):
    rig, obs, cps = setup
    two = [cp for cp in cps if cp.id in ("C01", "C02")]
    with pytest.warns(UserWarning, match="frame stays local"):
        res = adjust(_subset(obs, ("C01", "C02")), rig.calibrations, two, stereo=rig.stereo)
    assert res.frame_label == "stereo-left" and res.qc["georeferenced"] is False
    assert res.trajectory(2).frame_label == "stereo-left"
    np.testing.assert_allclose(res.T_cam_world[0], np.eye(4), atol=1e-6)
    with pytest.raises(InputError, match="at least 3 non-collinear"):
        adjust(_subset(obs, ("C01", "C02")), rig.calibrations, two)


def test_collinear_control_points_are_refused_as_gauge(setup):
    rig, obs, _ = setup
    line = [ControlPoint(f"C{i:02d}", rig.control_xyz_m[f"C{i:02d}"] * [1, 0, 0] + [0, 8.0, 0.0], "local-enu",
                         np.full(3, 0.005)) for i in (1, 2, 3, 4)]
    with pytest.raises(InputError, match="non-collinear"):
        adjust(obs, rig.calibrations, line)
    with pytest.warns(UserWarning, match="frame stays local"):
        res = adjust(obs, rig.calibrations, line, stereo=rig.stereo)
    assert res.frame_label == "stereo-left"


def test_control_point_seen_by_no_camera_is_ignored_with_a_warning(setup):
    rig, obs, cps = setup
    extra = [*cps, ControlPoint("GHOST", [0.0, 50.0, 0.0], "local-enu", np.full(3, 0.01))]
    with pytest.warns(UserWarning, match="GHOST is seen by no camera"):
        res = adjust(obs, rig.calibrations, extra)
    assert "GHOST" not in res.point_ids.tolist()
    assert any("GHOST" in w for w in res.qc["warnings"])


def test_one_camera_epochs_are_left_out_and_listed(setup):
    rig, obs, cps = setup
    with pytest.warns(UserWarning, match="seen by one camera left out"):
        res = adjust(obs, rig.calibrations, cps)
    single = {pid for pid in obs.point_id[obs.kind == "target"].tolist()
              if np.sum(obs.point_id == pid) == 1}
    assert set(res.epochs_left_out) == single


def test_non_convergence_is_a_warning_not_a_crash(setup):
    rig, obs, cps = setup
    with pytest.warns(UserWarning, match="not converged"):
        res = adjust(obs, rig.calibrations, cps, AdjustmentSettings(max_iterations=1, robust="cauchy"))
    assert np.isfinite(score(rig, res, 2)["rmse"])


def test_input_contracts(setup):
    rig, obs, cps = setup
    with pytest.raises(InputError, match="no calibration"):
        adjust(obs, {"left": rig.calibrations["left"]}, cps)
    wgs = [ControlPoint("C01", [23.7, 37.9, 100.0], "EPSG:4979", np.full(3, 0.01))]
    with pytest.raises(InputError, match="local ENU"):
        adjust(obs, rig.calibrations, wgs)
    bad_ids = Observations(obs.camera_names, obs.camera, obs.frame, obs.t_s,
                           np.where(obs.kind == "target", "person-1", obs.point_id), obs.kind, obs.uv_px, obs.cov_px2)
    with pytest.raises(InputError):
        adjust(bad_ids, rig.calibrations, cps)
    with pytest.raises(InputError, match="mode"):
        AdjustmentSettings(mode="fast")
    with pytest.raises(InputError, match="stereo_baseline_prior"):
        adjust(obs, rig.calibrations, cps, AdjustmentSettings(stereo_baseline_prior=True))


def test_stereo_baseline_prior_runs(setup):
    rig, obs, cps = setup
    res = adjust(obs, rig.calibrations, cps, AdjustmentSettings(stereo_baseline_prior=True), stereo=rig.stereo)
    s = score(rig, res, 2)
    assert s["rmse"] < 1.3 * s["pred"]


def test_targets_behind_a_camera_are_reported(setup):
    from photogrammetry.adjustment.build import build_problem
    from photogrammetry.adjustment.trajectory import cheirality_warnings, target_data

    rig, obs, cps = setup
    problem = build_problem(obs, rig.calibrations, cps, AdjustmentSettings())
    td = target_data(problem)
    T = np.stack([rig.T_cam_world[n] for n in problem.camera_names])
    X = np.tile([0.0, 8.0, 1.0], (len(problem.epochs.point_id), 1))
    included = problem.epochs.n_views >= 2
    assert cheirality_warnings(problem, T, td, X, included) == ()
    X[np.flatnonzero(included)[0]] = [0.0, -8.0, 1.0]  # south of the cameras, which look north
    assert len(cheirality_warnings(problem, T, td, X, included)) == 2


def test_trajectory_variance_factor_test_warns_only_beyond_the_chi_square_limit():
    from photogrammetry.adjustment.solve import trajectory_variance_warning

    assert trajectory_variance_warning(1.05, 200, 0.001) is None  # within the noise of σ0 at r = 200
    text = trajectory_variance_warning(1.97, 149, 0.001)
    assert text is not None and "1.97" in text and "too small" in text
    assert trajectory_variance_warning(float("nan"), 10, 0.001) is None
    assert trajectory_variance_warning(3.0, 0, 0.001) is None
    # the limit is the χ² quantile: σ0 just below it passes, just above fails
    from scipy.stats import chi2
    limit = np.sqrt(chi2.ppf(0.999, 50) / 50)
    assert trajectory_variance_warning(0.99 * limit, 50, 0.001) is None
    assert trajectory_variance_warning(1.01 * limit, 50, 0.001) is not None


@pytest.mark.parametrize("mode", ["two-stage", "joint"])
def test_no_target_at_all_solves_the_network_and_no_epoch(setup, mode):
    rig, obs, cps = setup
    no_targets = obs.select(obs.kind != "target")
    res = adjust(no_targets, rig.calibrations, cps, AdjustmentSettings(mode=mode, motion_prior_sigma_a_m_s2=0.5,
                                                                       track_height_prior_m=(1.6, 0.1)))
    assert res.trajectories == () and len(res.point_ids) > 0
