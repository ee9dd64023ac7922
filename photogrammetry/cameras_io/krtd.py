"""KRTD camera files (Kitware MAP-Tk / TeleSculptor / MEVA): plain text K, R, T, D.

Layout: K (3 rows of 3), a blank line, R (3 rows of 3), a blank line, T (3 numbers), a blank line, D (the
OpenCV distortion coefficients, any count: MEVA writes ``k1 k2``; missing = none). Projection
``x = K distort(R X + T)``: (R, T) is ``T_cam_world``. The file states neither the world unit (MEVA's is
metres) nor the image size (taken from the principal point unless given, ``size_from_principal_point``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from photogrammetry.atomic import atomic_write_text
from photogrammetry.camera import CameraModel
from photogrammetry.cameras_io import PosedCamera, padded_distortion, size_from_principal_point
from photogrammetry.errors import InputError
from photogrammetry.poses import matrix_from_rotation_translation


def read_krtd(name: str, path: str | os.PathLike, size_px: tuple[int, int] | None = None) -> PosedCamera:
    """Read one KRTD file as camera ``name``; InputError naming the file on a malformed one."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        values = [float(v) for v in text.split()]
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a KRTD file (expected only numbers: K 3x3, R 3x3, T 3, D); {exc}") from exc
    if len(values) < 21:
        raise InputError(f"{path}: a KRTD file holds K (9 numbers), R (9), T (3) and D; found {len(values)} numbers")
    K = np.array(values[:9]).reshape(3, 3)
    R = np.array(values[9:18]).reshape(3, 3)
    T = np.array(values[18:21])
    try:
        dist = padded_distortion(values[21:])
        width, height = size_px if size_px is not None else size_from_principal_point(K)
        camera = CameraModel(name, width, height, K, dist)
        return PosedCamera(camera, matrix_from_rotation_translation(R, T), None, None, str(path))
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from exc


def write_krtd(path: str | os.PathLike, posed: PosedCamera) -> None:
    """Write ``posed`` as a KRTD file (atomic), full float precision."""
    T = posed.T_cam_world

    def rows(a: np.ndarray) -> str:
        return "\n".join(" ".join(repr(float(v)) for v in row) for row in np.atleast_2d(a))

    text = "\n\n".join([rows(posed.camera.K), rows(T[:3, :3]), rows(T[:3, 3]), rows(posed.camera.dist)])
    atomic_write_text(path, text + "\n")
