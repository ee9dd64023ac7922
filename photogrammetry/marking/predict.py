"""Where a camera's unmarked control points should appear, and which of its marks disagree, from its marks so far.

With the camera's calibration (the calibrate stage's output) the pose is resected (``photogrammetry.resection``,
>= 4 marks). Without it a pinhole is fitted to the marks: one focal length and the pose, the principal point at the
image centre, no distortion (``cv2.calibrateCamera`` from a guess of one image width; >= 6 marks, 7 unknowns),
good enough to find the next point, not to measure: the page says which model predicted.

A mark is flagged when its leave-one-out residual (the mark against its prediction from the other marks) is
beyond the 99.9 % point of χ²₂ for the mark's σ (for the pinhole, at least its fit's RMS: distortion it lacks):
a swapped id or a misclick pulls the pose when it takes part, so each mark is tested against a pose it did not
shape. Two ids swapped pull every pose that holds them, so with flags the pairs are tried exchanged: a pair
whose exchange makes every mark fit (χ² as above, on the full fit) is reported as the likely swap.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.stats import chi2

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.resection import MIN_POINTS, resect

MIN_MARKS_PINHOLE = 6  # a pinhole fitted to the marks: focal length + pose = 7 unknowns, 12 equations
FLAG_CHI2 = float(chi2.ppf(0.999, 2))  # leave-one-out test of a mark (13.8)


@dataclass(frozen=True)
class Prediction:
    """Predicted pixels of every point (id → (u, v) px), each mark's leave-one-out residual (id → (du, dv) px:
    mark − prediction) and whether it is flagged, and how the camera was modelled."""

    predicted_px: dict[str, tuple[float, float]]
    residual_px: dict[str, tuple[float, float]]
    flagged: tuple[str, ...]
    model: str
    rms_px: float
    swap: tuple[str, str] | None = None

    def to_dict(self) -> dict:
        return {"predicted": self.predicted_px, "residual": self.residual_px, "flagged": list(self.flagged),
                "model": self.model, "rms_px": self.rms_px, "swap": list(self.swap) if self.swap else None}


def marks_needed(calibrated: bool) -> int:
    """Marks a camera needs before its points are predicted."""
    return MIN_POINTS if calibrated else MIN_MARKS_PINHOLE


def predict_points(points_xyz_m: dict[str, np.ndarray], marks_px: dict[str, tuple[float, float]],
                   sigma_px: dict[str, float], size_wh: tuple[int, int], camera: CameraModel | None
                   ) -> Prediction | None:
    """Prediction from the marks of one camera (module docstring), None with too few marks.

    Args:
        points_xyz_m: every control point's local coordinates (m, the job's local ENU frame).
        marks_px: the camera's marks, id → (u, v) distorted px.
        sigma_px: each mark's σ (px).
        size_wh: the image size (px).
        camera: the calibrated camera, or None for a pinhole fitted to the marks.
    """
    ids = [i for i in marks_px if i in points_xyz_m]
    if len(ids) < marks_needed(camera is not None):
        return None
    xyz = np.array([points_xyz_m[i] for i in ids], float)
    uv = np.array([marks_px[i] for i in ids], float)
    K, dist, rvec, tvec = _fit(xyz, uv, size_wh, camera)
    every = list(points_xyz_m)
    proj = _project(np.array([points_xyz_m[i] for i in every], float), K, dist, rvec, tvec)
    predicted = {i: (float(p[0]), float(p[1])) for i, p in zip(every, proj)}
    fitted = np.array([predicted[i] for i in ids])
    rms = float(np.sqrt(np.mean(np.sum((fitted - uv) ** 2, axis=1))))
    residual, flagged = {}, []
    if camera is None:  # the pinhole's own misfit (no distortion) is part of every residual: σ at least its RMS
        n_eq = 2 * len(ids)
        floor = rms * np.sqrt(n_eq / max(n_eq - 7, 1))
        sigma_px = {i: max(sigma_px[i], floor) for i in ids}
    if len(ids) > marks_needed(camera is not None):
        for k, i in enumerate(ids):
            keep = np.arange(len(ids)) != k
            K_, d_, r_, t_ = _fit(xyz[keep], uv[keep], size_wh, camera)
            r = uv[k] - _project(xyz[k:k + 1], K_, d_, r_, t_)[0]
            residual[i] = (float(r[0]), float(r[1]))
            if float(r @ r) / sigma_px[i] ** 2 > FLAG_CHI2:
                flagged.append(i)
    swap = _swap(xyz, uv, ids, sigma_px, size_wh, camera) if flagged else None
    model = "calibrated camera, resected" if camera is not None else \
        f"pinhole fitted to the marks (f {K[0, 0]:.0f} px, no distortion): run the calibrate stage to measure"
    return Prediction(predicted, residual, tuple(flagged), model, rms, swap)


def _swap(xyz: np.ndarray, uv: np.ndarray, ids: list[str], sigma_px: dict[str, float], size_wh: tuple[int, int],
          camera: CameraModel | None) -> tuple[str, str] | None:
    """The pair of ids whose marks exchanged make every mark fit (module docstring), the best of them; None."""
    sig2 = np.array([sigma_px[i] for i in ids]) ** 2
    best, best_worst = None, FLAG_CHI2
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            trial = uv.copy()
            trial[[a, b]] = uv[[b, a]]
            K, d, r, t = _fit(xyz, trial, size_wh, camera)
            worst = float(np.max(np.sum((_project(xyz, K, d, r, t) - trial) ** 2, axis=1) / sig2))
            if worst <= best_worst:
                best, best_worst = (ids[a], ids[b]), worst
    return best


def _fit(xyz: np.ndarray, uv: np.ndarray, size_wh: tuple[int, int], camera: CameraModel | None):
    """(K, dist, rvec, tvec) of the camera from the marks."""
    if camera is not None:
        T, _ = resect(camera, xyz, uv)
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        return camera.K, camera.dist, rvec, T[:3, 3]
    w, h = size_wh
    K0 = np.array([[float(w), 0.0, w / 2.0], [0.0, float(w), h / 2.0], [0.0, 0.0, 1.0]])
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
             | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    obj = [np.ascontiguousarray(xyz, np.float32).reshape(-1, 1, 3)]
    img = [np.ascontiguousarray(uv, np.float32).reshape(-1, 1, 2)]
    try:
        _, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, (w, h), K0, np.zeros(5), flags=flags)
    except cv2.error as exc:
        raise InputError(f"the marks do not fit one pinhole camera ({exc.err}); check them") from exc
    return K, dist, rvecs[0], tvecs[0]


def _project(xyz: np.ndarray, K: np.ndarray, dist: np.ndarray, rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    proj, _ = cv2.projectPoints(np.ascontiguousarray(xyz, float).reshape(-1, 1, 3), rvec, tvec, K, dist)
    return proj.reshape(-1, 2)
