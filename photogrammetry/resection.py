"""Camera resection (exterior orientation) from control-point marks: SQPnP + Levenberg–Marquardt refinement."""

from __future__ import annotations

import cv2
import numpy as np

from photogrammetry._validate import as_float_array
from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.poses import T_cam_world_from_rvec_tvec

MIN_POINTS = 4


def resect(camera: CameraModel, xyz_world_m: np.ndarray, uv_px: np.ndarray) -> tuple[np.ndarray, float]:
    """Pose of a camera from ≥ 4 world points and their distorted pixels.

    Args:
        camera: the calibrated camera.
        xyz_world_m: (N, 3) world (local ENU) coordinates of the points, m.
        uv_px: (N, 2) their measured pixels.
    Returns ``(T_cam_world (4, 4), rms_px)``. Raises InputError with fewer than 4 points or when PnP fails.
    """
    X = as_float_array(xyz_world_m, "xyz_world_m", (None, 3))
    uv = as_float_array(uv_px, "uv_px", (X.shape[0], 2))
    if X.shape[0] < MIN_POINTS:
        raise InputError(
            f"camera {camera.name!r}: resection needs >= {MIN_POINTS} marked control points, got {X.shape[0]}"
        )
    obj = np.ascontiguousarray(X.reshape(-1, 1, 3))
    img = np.ascontiguousarray(uv.reshape(-1, 1, 2))
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, camera.dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise InputError(f"camera {camera.name!r}: PnP failed on {X.shape[0]} control marks (check the marks)")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, camera.K, camera.dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, camera.K, camera.dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv) ** 2, axis=1))))
    return T_cam_world_from_rvec_tvec(rvec.ravel(), tvec.ravel()), rms
