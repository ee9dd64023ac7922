"""Factor builders of the adjustment graph, one function per factor kind (they read like the model).

- Projection (collinearity, eq. 1–2) of a point seen by a camera with free pose: ``GenericProjectionFactorCal3DS2``
  (intrinsics fixed) or ``GeneralSFMFactor2Cal3DS2`` (intrinsics as variables under ``PriorFactorCal3DS2``).
- Projection through a frozen camera: ``TriangulationFactorCal3DS2`` (the trajectory stage).
- Control points: ``PriorFactorPoint3`` in local ENU with the survey σ.
- Stereo: a ``BetweenFactorPose3`` from the stereo calibration (gauge without control, or baseline prior).
- Motion: a constant-velocity prior on consecutive target epochs, a linear ``JacobianFactor`` (exact for points)
  in a ``LinearContainerFactor``.
- Height: a linear prior on the target's height above the fitted ground plane, also a ``JacobianFactor``.
- Track height (the person's shape): one height variable per track under a prior; each epoch's point at that
  height above the ground plane, linear factors on (point, height).
All pixels are the working (Cal3DS2-equivalent) pixels of ``lens.remove_extra_terms``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import gtsam
import numpy as np

from photogrammetry.adjustment import keys
from photogrammetry.adjustment.lens import cal3ds2
from photogrammetry.adjustment.problem import AdjustmentSettings, Problem
from photogrammetry.camera import CameraModel, StereoCalibration
from photogrammetry.poses import invert, pose3_from_T_world_cam

_ZERO = gtsam.Point3(0.0, 0.0, 0.0)


class NoiseModels:
    """Cache of (robust) pixel noise models keyed by covariance, so equal σ share one object."""

    def __init__(self, robust: str, k: float) -> None:
        self.robust, self.k = robust, k
        self._cache: dict[bytes, gtsam.noiseModel.Base] = {}

    def pixel(self, cov_px2: np.ndarray) -> gtsam.noiseModel.Base:
        key = np.asarray(cov_px2, dtype=float).tobytes()
        model = self._cache.get(key)
        if model is None:
            base = gtsam.noiseModel.Gaussian.Covariance(np.asarray(cov_px2, dtype=float))
            if self.robust == "huber":
                model = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(self.k), base)
            elif self.robust == "cauchy":
                model = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(self.k), base)
            else:
                model = base
            self._cache[key] = model
        return model


def add_projections(
    graph: gtsam.NonlinearFactorGraph,
    problem: Problem,
    rows: np.ndarray,
    point_key: Callable[[int], int],
    noise: NoiseModels,
) -> None:
    """Projection factors of working observations ``rows`` (indices) onto free camera poses.

    ``point_key(row)`` gives the landmark key of a row. With ``settings.intrinsics == "prior"`` the camera's
    calibration is a variable (key ``keys.calibration(i)``); otherwise it is held fixed.
    """
    obs = problem.observations
    self_cal = problem.settings.intrinsics == "prior"
    Ks = [cal3ds2(m) for m in problem.models]
    for r in rows.tolist():
        cam = int(obs.camera[r])
        model = noise.pixel(obs.cov_px2[r])
        z = obs.uv_px[r]
        if self_cal:
            graph.add(gtsam.GeneralSFMFactor2Cal3DS2(z, model, keys.camera(cam), point_key(r), keys.calibration(cam)))
        else:
            graph.add(gtsam.GenericProjectionFactorCal3DS2(z, model, keys.camera(cam), point_key(r), Ks[cam]))


def add_frozen_projections(
    graph: gtsam.NonlinearFactorGraph,
    models: Sequence[CameraModel],
    T_cam_world: np.ndarray,
    cameras: np.ndarray,
    uv_px: np.ndarray,
    cov_px2: np.ndarray,
    point_keys: Sequence[int],
    noise: NoiseModels,
) -> None:
    """Projection factors through frozen cameras (pose and intrinsics fixed): one per row."""
    rigs = [gtsam.PinholeCameraCal3DS2(pose3_from_T_world_cam(invert(T)), cal3ds2(m))
            for m, T in zip(models, T_cam_world)]
    for cam, z, cov, key in zip(cameras.tolist(), uv_px, cov_px2, point_keys):
        graph.add(gtsam.TriangulationFactorCal3DS2(rigs[cam], z, noise.pixel(cov), key))


def add_intrinsic_priors(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, problem: Problem) -> None:
    """Calibration variables with priors from each calibration's σ (a σ of 0 is held at 1e-9)."""
    for i, (model, calib) in enumerate(zip(problem.models, problem.calibrations)):
        names = ("fx", "fy", "skew", "cx", "cy", "k1", "k2", "p1", "p2")
        sigmas = np.array([max(calib.std.get(n, 0.0), 1e-9) for n in names])
        graph.add(gtsam.PriorFactorCal3DS2(keys.calibration(i), cal3ds2(model),
                                           gtsam.noiseModel.Diagonal.Sigmas(sigmas)))
        values.insert(keys.calibration(i), cal3ds2(model))


def add_control_priors(graph: gtsam.NonlinearFactorGraph, problem: Problem, index: dict[str, int]) -> None:
    """A ``PriorFactorPoint3`` with the survey σ on every control point still in the network (check points and
    points whose every mark data snooping removed get none)."""
    for cp in problem.control_points:
        if cp.role == "control" and cp.id in index:
            model = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(cp.sigma_m, dtype=float))
            graph.add(gtsam.PriorFactorPoint3(keys.control(index[cp.id]), gtsam.Point3(*cp.coords), model))


def stereo_between(
    stereo: StereoCalibration, settings: AdjustmentSettings
) -> tuple[gtsam.Pose3, gtsam.noiseModel.Base]:
    """``T_left_right`` as a Pose3 measurement (left.between(right)) with its σ (rotation rad, translation m)."""
    T_left_right = invert(stereo.T_right_left)
    std = stereo.std
    rot = [std.get(n, settings.stereo_sigma_rad) for n in ("rx", "ry", "rz")]
    trans = [std.get(n, settings.stereo_sigma_m) for n in ("tx", "ty", "tz")]
    return pose3_from_T_world_cam(T_left_right), gtsam.noiseModel.Diagonal.Sigmas(np.array(rot + trans))


def add_stereo_gauge(graph: gtsam.NonlinearFactorGraph, problem: Problem, left: int, right: int) -> None:
    """Gauge without control: the left camera fixed at the origin, the right one tied by the stereo calibration."""
    tight = gtsam.noiseModel.Isotropic.Sigma(6, 1e-9)
    graph.add(gtsam.PriorFactorPose3(keys.camera(left), gtsam.Pose3(), tight))
    add_stereo_prior(graph, problem, left, right)


def add_stereo_prior(graph: gtsam.NonlinearFactorGraph, problem: Problem, left: int, right: int) -> None:
    """The stereo calibration's relative pose as a prior between two camera poses."""
    between, model = stereo_between(problem.stereo, problem.settings)
    graph.add(gtsam.BetweenFactorPose3(keys.camera(left), keys.camera(right), between, model))


def _linear(factor: gtsam.JacobianFactor, point_keys: Sequence[int]) -> gtsam.LinearContainerFactor:
    lin = gtsam.Values()
    for k in point_keys:
        lin.insert(k, _ZERO)
    return gtsam.LinearContainerFactor(factor, lin)


def motion_prior_rows(t_s: np.ndarray, max_gap_s: float) -> list[tuple[int, int, int, np.ndarray]]:
    """Triples (k-1, k, k+1) of consecutive epochs within ``max_gap_s`` and their coefficients (1/s²).

    The prior says the mean acceleration ``((p₊ − p)/dt₂ − (p − p₋)/dt₁) / ((dt₁ + dt₂)/2)`` is 0 ± σa.
    """
    out = []
    for k in range(1, len(t_s) - 1):
        dt1, dt2 = t_s[k] - t_s[k - 1], t_s[k + 1] - t_s[k]
        if 0 < dt1 <= max_gap_s and 0 < dt2 <= max_gap_s:
            m = 0.5 * (dt1 + dt2)
            out.append((k - 1, k, k + 1, np.array([1 / dt1, -(1 / dt1 + 1 / dt2), 1 / dt2]) / m))
    return out


def add_motion_prior(graph: gtsam.NonlinearFactorGraph, point_keys: Sequence[int], t_s: np.ndarray,
                     sigma_a_m_s2: float, max_gap_s: float) -> int:
    """Constant-velocity prior along one track's epochs (sorted by time); returns the number of factors."""
    rows = motion_prior_rows(np.asarray(t_s, dtype=float), max_gap_s)
    eye = np.eye(3)
    model = gtsam.noiseModel.Isotropic.Sigma(3, sigma_a_m_s2)
    for a, b, c, coef in rows:
        ka, kb, kc = point_keys[a], point_keys[b], point_keys[c]
        jf = gtsam.JacobianFactor(ka, coef[0] * eye, kb, coef[1] * eye, kc, coef[2] * eye, np.zeros(3), model)
        graph.add(_linear(jf, (ka, kb, kc)))
    return len(rows)


def height_row(plane: tuple[float, float, float], height_m: float) -> tuple[np.ndarray, float]:
    """(3,) row n and offset d of the linear height prior ``n · p = d`` (``u − a e − b n = c + h``)."""
    a, b, c = plane
    return np.array([-a, -b, 1.0]), c + height_m


def add_height_prior(graph: gtsam.NonlinearFactorGraph, point_keys: Sequence[int],
                     plane: tuple[float, float, float], height_m: float, sigma_m: float) -> None:
    """The target's height above the ground plane ``u = a e + b n + c`` is ``height_m`` ± ``sigma_m``."""
    n, d = height_row(plane, height_m)
    model = gtsam.noiseModel.Isotropic.Sigma(1, sigma_m)
    for k in point_keys:
        graph.add(_linear(gtsam.JacobianFactor(k, n[None, :], np.array([d]), model), (k,)))


def add_track_heights(graph: gtsam.NonlinearFactorGraph, track_key: int, point_keys: Sequence[int],
                      plane: tuple[float, float, float], prior_m: tuple[float, float], epoch_sigma_m: float) -> None:
    """One track's height variable (``track_key``, a Vector1, m) under ``prior_m`` = (mean, σ), and for every
    epoch ``n · p − h = c`` ± ``epoch_sigma_m`` (its point lies at the track's height above ``u = a e + b n + c``).

    A person's stature does not change along a track: the height is estimated from all its epochs together,
    then holds every epoch's point to it: an epoch seen by one camera is its ray cut at that height, an epoch
    seen by two no longer rests on its disparity alone (at 17 m from a 1.3 m base a 1 px disparity error is
    30 cm of depth, a 3 cm height error ~5 cm of it from a camera 14 m up)."""
    add_track_height_prior(graph, track_key, prior_m)
    for k in point_keys:
        add_track_height_epoch(graph, track_key, k, plane, epoch_sigma_m)


def add_track_height_prior(graph: gtsam.NonlinearFactorGraph, track_key: int, prior_m: tuple[float, float]) -> None:
    """The prior (mean m, σ m) of a track's height variable ``track_key`` (``add_track_heights``)."""
    graph.add(gtsam.PriorFactorVector(track_key, np.array([prior_m[0]]),
                                      gtsam.noiseModel.Isotropic.Sigma(1, prior_m[1])))


def add_track_height_epoch(graph: gtsam.NonlinearFactorGraph, track_key: int, point_key: int,
                           plane: tuple[float, float, float], epoch_sigma_m: float) -> None:
    """One epoch's point ``point_key`` at its track's height ``track_key`` above the plane: ``n · p − h = c`` ±
    ``epoch_sigma_m`` (``add_track_heights``)."""
    n, c = height_row(plane, 0.0)
    lin = gtsam.Values()
    lin.insert(track_key, np.zeros(1))
    lin.insert(point_key, _ZERO)
    jf = gtsam.JacobianFactor(point_key, n[None, :], track_key, -np.ones((1, 1)), np.array([c]),
                              gtsam.noiseModel.Isotropic.Sigma(1, epoch_sigma_m))
    graph.add(gtsam.LinearContainerFactor(jf, lin))
