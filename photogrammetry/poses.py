"""The one place that converts between pose conventions.

``T_a_b`` is a (4, 4) matrix mapping points in frame b into frame a (``T_a_c = T_a_b @ T_b_c``).
OpenCV's ``rvec, tvec`` describe ``T_cam_world``; a camera's ``gtsam.Pose3`` is ``T_world_cam``.
Translations in metres, rotations as Rodrigues vectors in radians.
"""

from __future__ import annotations

import cv2
import gtsam
import numpy as np

from photogrammetry._validate import as_float_array
from photogrammetry.errors import InputError


def matrix_from_rotation_translation(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a (3, 3) rotation and a (3,) translation."""
    T = np.eye(4)
    T[:3, :3] = as_float_array(R, "R", (3, 3))
    T[:3, 3] = as_float_array(np.ravel(t), "t", (3,))
    return T


def invert(T_a_b: np.ndarray) -> np.ndarray:
    """``T_b_a`` from ``T_a_b`` (rigid inverse)."""
    T = _check_rigid(T_a_b, "T_a_b")
    R, t = T[:3, :3], T[:3, 3]
    return matrix_from_rotation_translation(R.T, -R.T @ t)


def T_cam_world_from_rvec_tvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """OpenCV (rvec, tvec) → ``T_cam_world`` (4, 4)."""
    R, _ = cv2.Rodrigues(as_float_array(np.ravel(rvec), "rvec", (3,)))
    return matrix_from_rotation_translation(R, tvec)


def rvec_tvec_from_T_cam_world(T_cam_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``T_cam_world`` (4, 4) → OpenCV (rvec (3,), tvec (3,))."""
    T = _check_rigid(T_cam_world, "T_cam_world")
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    return rvec.ravel(), T[:3, 3].copy()


def pose3_from_T_world_cam(T_world_cam: np.ndarray) -> gtsam.Pose3:
    """``T_world_cam`` (4, 4) → ``gtsam.Pose3`` (camera → world)."""
    T = _check_rigid(T_world_cam, "T_world_cam")
    return gtsam.Pose3(gtsam.Rot3(T[:3, :3]), gtsam.Point3(*T[:3, 3]))


def T_world_cam_from_pose3(pose: gtsam.Pose3) -> np.ndarray:
    """``gtsam.Pose3`` → ``T_world_cam`` (4, 4)."""
    return np.asarray(pose.matrix(), dtype=float)


def pose3_from_rvec_tvec(rvec: np.ndarray, tvec: np.ndarray) -> gtsam.Pose3:
    """OpenCV (rvec, tvec) of ``T_cam_world`` → the camera's ``gtsam.Pose3`` (``T_world_cam``)."""
    return pose3_from_T_world_cam(invert(T_cam_world_from_rvec_tvec(rvec, tvec)))


def rvec_tvec_from_pose3(pose: gtsam.Pose3) -> tuple[np.ndarray, np.ndarray]:
    """The camera's ``gtsam.Pose3`` (``T_world_cam``) → OpenCV (rvec, tvec) of ``T_cam_world``."""
    return rvec_tvec_from_T_cam_world(invert(T_world_cam_from_pose3(pose)))


def camera_centre_m(T_cam_world: np.ndarray) -> np.ndarray:
    """(3,) projection centre in world coordinates (m) of a camera with pose ``T_cam_world``."""
    return invert(T_cam_world)[:3, 3]


def _check_rigid(T: np.ndarray, name: str) -> np.ndarray:
    T = as_float_array(T, name, (4, 4))
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{name}: expected a rigid 4x4 transform (orthonormal rotation, last row 0 0 0 1)")
    return T
