"""The DLT does not depend on the units: the thesis's 63 cm grid in mm and in m gives the same points."""

from __future__ import annotations

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.poses import matrix_from_rotation_translation
from photogrammetry.triangulation import dlt_from_ideal, projection_matrices


def _rig(unit: float):
    """Two 640x480 webcams 16 cm apart, 1.2 m from a 63 x 63 cm grid, in ``unit`` per metre."""
    K = np.array([[640.0, 0, 320], [0, 640, 240], [0, 0, 1]])
    cams = [CameraModel(n, 640, 480, K, np.zeros(5)) for n in ("l", "r")]
    yaw = np.radians(4.0)
    R = [np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]) for a in (yaw, -yaw)]
    centres = [np.array([-0.08, 0.0, 0.0]), np.array([0.08, 0.0, 0.0])]
    T = [matrix_from_rotation_translation(r, -r @ (c * unit)) for r, c in zip(R, centres)]
    return cams, T


def _pixels(unit: float, grid_m: np.ndarray) -> np.ndarray:
    """(2, N, 2) projections of the grid with the same pixel noise in any unit."""
    P = projection_matrices(*_rig(unit))
    Xh = np.c_[grid_m * unit, np.ones(len(grid_m))]
    uv = np.stack([(Xh @ p.T)[:, :2] / (Xh @ p.T)[:, 2:] for p in P])
    return uv + np.random.default_rng(4).normal(0, 0.5, uv.shape)


def test_dlt_gives_the_same_points_in_mm_and_in_m():
    g = np.arange(0, 0.64, 0.09) - 0.315
    grid_m = np.array([[x, y, 1.2] for x in g for y in g])
    out = {}
    for unit in (1.0, 1000.0):
        out[unit] = dlt_from_ideal(projection_matrices(*_rig(unit)), _pixels(unit, grid_m)) / unit
    assert np.abs(out[1.0] - out[1000.0]).max() < 1e-9  # metres; the plain DLT moved points by 0.14 mm here
    plain = {unit: dlt_from_ideal(projection_matrices(*_rig(unit)), _pixels(unit, grid_m), normalised=False) / unit
             for unit in (1.0, 1000.0)}
    assert np.abs(plain[1.0] - plain[1000.0]).max() > 1e-5  # what the normalisation removes
    assert np.sqrt(np.mean((out[1.0] - grid_m) ** 2)) < 0.01
