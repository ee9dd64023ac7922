"""Synthetic oriented cameras with exact truth: a ring of cameras around a scene, looking at its centre."""

from __future__ import annotations

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.cameras_io import PosedCamera
from photogrammetry.poses import matrix_from_rotation_translation


def look_at(centre_m: np.ndarray, target_m: np.ndarray) -> np.ndarray:
    """``T_cam_world`` of a camera at ``centre_m`` with its optical axis towards ``target_m`` (world z up)."""
    z = np.asarray(target_m, float) - centre_m
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return matrix_from_rotation_translation(R, -R @ centre_m)


def ring(n: int = 4, radius_m: float = 20.0, height_m: float = 6.0, seed: int = 0,
         dist: tuple[float, ...] = (-0.12, 0.05, 1e-3, -5e-4, 0.01)) -> list[PosedCamera]:
    """``n`` 1280x960 cameras on a circle (m), f 1000-1400 px, each with lens distortion, looking at the origin."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n + rng.uniform(-0.2, 0.2)
        c = np.array([radius_m * np.cos(a), radius_m * np.sin(a), height_m + rng.uniform(-1, 1)])
        f = rng.uniform(1000, 1400)
        K = np.array([[f, 0, 639.5 + rng.uniform(-8, 8)], [0, f * 1.001, 479.5 + rng.uniform(-8, 8)], [0, 0, 1]])
        cam = CameraModel(f"cam{k}", 1280, 960, K, np.array(dist) * rng.uniform(0.5, 1.5))
        out.append(PosedCamera(cam, look_at(c, rng.uniform(-1, 1, 3) * [1, 1, 0.2]), "m", "test-world"))
    return out


def scene_points(n: int, seed: int = 1, half_m: float = 5.0) -> np.ndarray:
    """(n, 3) points in a box around the origin (m), z in [0, 2]."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-half_m, half_m, (n, 2)), rng.uniform(0, 2, n)])
