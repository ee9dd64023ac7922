"""The DLT does not depend on the units: the thesis's 63 cm grid in mm and in m gives the same points."""

from __future__ import annotations

import numpy as np
import pytest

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


@pytest.mark.xfail(strict=True, reason="owner #18 (photogrammetry/triangulation.py): dlt_from_ideal has no Hartley "
                   "normalisation; a normalised DLT must keep a plain path for test_thesis_grid_dlt_reproduces_thesis"
                   "_output (it moves that grid's points by 0.2 mm against the thesis's own output)")
def test_dlt_gives_the_same_points_in_mm_and_in_m():
    g = np.arange(0, 0.64, 0.09) - 0.315
    grid_m = np.array([[x, y, 1.2] for x in g for y in g])
    out = {}
    for unit in (1.0, 1000.0):
        cams, T = _rig(unit)
        P = projection_matrices(cams, T)
        Xh = np.c_[grid_m * unit, np.ones(len(grid_m))]
        uv = np.stack([(Xh @ p.T)[:, :2] / (Xh @ p.T)[:, 2:] for p in P])
        uv = uv + np.random.default_rng(4).normal(0, 0.5, uv.shape)  # the same pixel noise in both units
        out[unit] = dlt_from_ideal(P, uv) / unit
    assert np.abs(out[1.0] - out[1000.0]).max() < 1e-9  # metres; the plain DLT moved points by 0.14 mm here
    assert np.sqrt(np.mean((out[1.0] - grid_m) ** 2)) < 0.01
