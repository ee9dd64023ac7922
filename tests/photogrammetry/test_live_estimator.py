"""The live estimator against the batch's own trajectory solve on the synthetic rig (same observations, same
factors): the fixed-lag smoother must give the batch's positions, and its σ the batch's order."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from photogrammetry.adjustment.lens import four_coefficient_model, remove_extra_terms
from photogrammetry.adjustment.problem import TARGET_ID, AdjustmentSettings
from photogrammetry.adjustment.solve import adjust
from photogrammetry.adjustment.trajectory import pose_jacobians
from photogrammetry.errors import InputError
from photogrammetry.live.estimator import LiveEstimator, pose_jacobian
from photogrammetry.triangulation import project_with_jacobian
from tests.photogrammetry._synthetic_rig import CAMERAS, make_rig, observe

SETTINGS = AdjustmentSettings(motion_prior_sigma_a_m_s2=0.5, track_height_prior_m=(1.0, 0.1))


@pytest.fixture(scope="module")
def solved():
    rig = make_rig(n_epochs=60, seed=3, smooth_turns=True)
    obs = observe(rig, np.random.default_rng(3), sigma_target_px=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        result = adjust(obs, rig.calibrations, rig.control_points(np.random.default_rng(4)), SETTINGS)
    return rig, obs, result


def _plane(rig):
    """The ground plane the batch fitted: through the control points it was given (surveyed with noise)."""
    from photogrammetry.adjustment.build import fit_ground_plane

    return fit_ground_plane(np.array([cp.coords for cp in rig.control_points(np.random.default_rng(4))]))


def _estimator(rig, result, lag_s: float, single_view_max_s: float | None = 0.5) -> LiveEstimator:
    """A LiveEstimator through the batch's adjusted cameras."""
    models = tuple(four_coefficient_model(rig.calibrations[c].camera) for c in CAMERAS)
    return LiveEstimator(models, result.T_cam_world, result.pose_cov, _plane(rig), SETTINGS, lag_s, single_view_max_s)


def _epochs(rig, obs) -> list[tuple[float, int, np.ndarray, np.ndarray, np.ndarray]]:
    """Every target epoch of ``obs`` as ``LiveEstimator.add`` takes it (time, person, cameras, working pixels,
    covariances), in time order."""
    tgt = obs.of_kind("target")
    epochs: dict[str, list[int]] = {}
    for i, pid in enumerate(tgt.point_id.tolist()):
        epochs.setdefault(pid, []).append(i)
    out = []
    for pid, idx in sorted(epochs.items(), key=lambda kv: (tgt.t_s[kv[1][0]], kv[0])):
        uv, cov = np.empty((len(idx), 2)), np.empty((len(idx), 2, 2))
        for k, i in enumerate(idx):
            cam = int(tgt.camera[i])
            a, b = remove_extra_terms(rig.calibrations[CAMERAS[cam]].camera, tgt.uv_px[i:i + 1], tgt.cov_px2[i:i + 1])
            uv[k], cov[k] = a[0], b[0]
        out.append((float(tgt.t_s[idx[0]]), int(TARGET_ID.match(pid).group(1)), tgt.camera[idx], uv, cov))
    return out


def _feed(rig, obs, result, lag_s: float, single_view_max_s: float | None = 0.5):
    """Every target epoch of ``obs`` into a LiveEstimator through the batch's adjusted cameras, in time order."""
    est = _estimator(rig, result, lag_s, single_view_max_s)
    filtered = []
    for t, person, cameras, uv, cov in _epochs(rig, obs):
        est.add(person, t, cameras, uv, cov)
        filtered += est.update()
    return est, filtered


def _batch(result) -> dict[tuple[int, float], tuple[np.ndarray, np.ndarray]]:
    return {(tr.track_id, round(float(t), 3)): (x, c) for tr in result.trajectories
            for t, x, c in zip(tr.t_s, tr.xyz_m, tr.cov_m2)}


def test_with_a_long_lag_the_smoother_is_the_batch_solve(solved):
    rig, obs, result = solved
    est, _ = _feed(rig, obs, result, lag_s=100.0, single_view_max_s=None)  # every epoch, as the batch
    batch = _batch(result)
    final = est.final()
    assert len(final) == len(batch) > 80
    d = np.array([np.linalg.norm(batch[(e.person, round(e.t_s, 3))][0] - e.xyz_m) for e in final])
    sigma = np.array([np.sqrt(np.trace(batch[(e.person, round(e.t_s, 3))][1])) for e in final])
    assert np.max(d / sigma) < 0.05, np.max(d / sigma)  # the same cost: the same minimum


def test_with_a_short_lag_the_final_estimates_are_the_batch_and_the_filtered_ones_honest(solved):
    rig, obs, result = solved
    est, filtered = _feed(rig, obs, result, lag_s=1.0)
    batch = _batch(result)
    truth = {(tr.track_id, round(float(t), 3)): x for tr in rig.tracks for t, x in zip(tr.t_s, tr.xyz_m)}
    assert 0.7 * len(batch) < len(filtered) < len(batch)  # one-camera epochs before a two-camera one are not taken

    def in_batch_sigma(epochs):
        d = np.array([np.linalg.norm(batch[(e.person, round(e.t_s, 3))][0][:2] - e.xyz_m[:2]) for e in epochs])
        s = np.array([np.sqrt(np.trace(batch[(e.person, round(e.t_s, 3))][1][:2, :2])) for e in epochs])
        return d / s

    final = in_batch_sigma(est.final())
    assert np.all(final <= 1.0) and np.median(final) < 0.05, (final.max(), np.median(final))  # smoothed ≈ batch
    ahead = in_batch_sigma(filtered)  # the future epochs missing: further off, but honest about it
    assert np.mean(ahead <= 1.0) >= 0.8, np.mean(ahead <= 1.0)
    err = np.array([e.xyz_m - truth[(e.person, round(e.t_s, 3))] for e in filtered])
    nees = np.array([v @ np.linalg.solve(e.cov_m2, v) for v, e in zip(err, filtered)])
    assert np.mean(nees) / 3 < 2.0, np.mean(nees) / 3
    ratio = np.array([np.sqrt(np.trace(e.cov_m2[:2, :2]) / np.trace(batch[(e.person, round(e.t_s, 3))][1][:2, :2]))
                      for e in est.final()])
    assert 0.7 < np.median(ratio) < 1.5, np.median(ratio)


def test_the_window_stays_bounded_and_old_epochs_are_final(solved):
    rig, obs, result = solved
    est, _ = _feed(rig, obs, result, lag_s=1.0)
    window = est._smoother.timestamps()  # noqa: SLF001 - the smoother's own window is what is tested
    per_second = 10 * 2  # 10 fps, two people
    assert len(window) <= (1.0 + 0.1) * per_second + 2 + 2  # epochs of the last second + the two height variables
    assert len(est.final()) == len(est.filtered()) > 0.7 * len(_batch(result))


def test_one_camera_epochs_need_the_height_variable():
    rig = make_rig(n_epochs=5, seed=1)
    models = tuple(four_coefficient_model(rig.calibrations[c].camera) for c in CAMERAS)
    T = np.stack([rig.T_cam_world[c] for c in CAMERAS])
    est = LiveEstimator(models, T, None, None, SETTINGS)  # no ground plane: no height variable
    assert not est.add(1, 0.0, np.array([0]), np.array([[500.0, 400.0]]), np.eye(2)[None])
    assert est.add(1, 0.0, np.array([0, 1]), np.array([[500.0, 400.0], [480.0, 400.0]]), np.stack([np.eye(2)] * 2))
    assert not est.add(1, 0.0, np.array([0, 1]), np.array([[500.0, 400.0], [480.0, 400.0]]),
                       np.stack([np.eye(2)] * 2))  # not after the person's last epoch
    with pytest.raises(InputError, match="lag"):
        LiveEstimator(models, T, None, None, SETTINGS, lag_s=0.0)


def test_the_analytic_pose_jacobian_is_the_numerical_one():
    rig = make_rig(n_epochs=3, seed=2)
    for cam in CAMERAS:
        model = four_coefficient_model(rig.calibrations[cam].camera)
        T = rig.T_cam_world[cam]
        for x in rig.tracks[0].xyz_m:
            _, J = project_with_jacobian(model, T, x[None])
            np.testing.assert_allclose(pose_jacobian(J[0], T, x), pose_jacobians(model, T, x[None])[0],
                                       rtol=1e-5, atol=1e-4)


def test_a_person_paired_late_gets_a_new_height_variable_when_the_other_person_moved_the_window_on(solved):
    """Person A is not seen for 1.2 s (lag 1 s) while B goes on; then A is paired again and brings epochs of the
    last half lag, less than a lag after A's own last epoch, but B's epochs already took A's height variable out
    of the window: A needs a new one (GTSAM refuses a stamp for a variable it no longer holds)."""
    rig, obs, result = solved
    est = _estimator(rig, result, 1.0)
    items = _epochs(rig, obs)
    people = sorted({person for _, person, *_ in items})
    a = people[0]
    t_a = [t for t, person, *_ in items if person == a]
    gone, back = t_a[len(t_a) // 3], t_a[len(t_a) // 3] + 1.2  # A unseen in (gone, back); its last half lag comes late
    held, n_late = [], 0
    for t, person, cameras, uv, cov in items:
        if person == a and gone < t < back:
            held.append((t, person, cameras, uv, cov))
            continue
        if t >= back and held:  # A is paired again: its last half lag first
            for e_t, e_person, e_cameras, e_uv, e_cov in held:
                if e_t >= back - 0.5:
                    n_late += est.add(e_person, e_t, e_cameras, e_uv, e_cov)
            assert est.update() or n_late == 0
            held = []
        est.add(person, t, cameras, uv, cov)
        est.update()
    assert n_late >= 3
    assert {e.person for e in est.final()} == set(people)


def test_a_refused_smoother_update_starts_a_fresh_smoother_and_loses_no_epoch(solved):
    """GTSAM's IncrementalFixedLagSmoother has known marginalisation faults (it raises from update): the estimator
    keeps the window's estimates as final, starts a fresh smoother with the queued epochs, and goes on."""
    rig, obs, result = solved
    est, _ = _feed(rig, obs, result, lag_s=1.0)
    n_before = len(est.filtered())
    class Faulty:  # the window's smoother, whose next update raises as GTSAM's does
        def __init__(self, inner):
            self.inner = inner

        def update(self, *args):
            raise ValueError("Asking to remove variables from the variable index that are not unused")

        def __getattr__(self, name):
            return getattr(self.inner, name)

    est._smoother = Faulty(est._smoother)  # noqa: SLF001 - the smoother's fault is what is simulated
    uv = np.array([[500.0, 400.0], [520.0, 410.0]])
    last_t = max(e.t_s for e in est.filtered())
    assert est.add(1, last_t + 0.1, np.array([0, 1]), uv, np.broadcast_to(np.eye(2), (2, 2, 2)))
    out = est.update()
    assert len(out) == 1 and est.restarts == 1
    assert len(est.final()) == len(est.filtered()) == n_before + 1  # every epoch has a final estimate
