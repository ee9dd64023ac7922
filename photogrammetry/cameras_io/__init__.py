"""Oriented cameras (intrinsics + pose) from other programs' files, one module per format.

Every reader returns a ``PosedCamera``: the project's ``CameraModel`` (OpenCV pinhole + distortion, pixel
centre convention of ``photogrammetry.camera``) and ``T_cam_world`` (4x4, world → camera), with the world
unit and frame where the file states them (None where it does not: COLMAP, KRTD, aniposelib without
``units``). Formats: stereotrack calibration JSON (+ the adjust stage's ``poses.json``), OpenCV FileStorage
XML/YAML, COLMAP text model, aniposelib TOML, KRTD. ``read_camera`` picks the reader from the file names.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from photogrammetry._validate import as_float_array
from photogrammetry.camera import VALID_DISTORTION_LENGTHS, CameraModel
from photogrammetry.errors import InputError
from photogrammetry.triangulation import project_with_jacobian


@dataclass(frozen=True)
class PosedCamera:
    """A calibrated camera with its pose in some world frame.

    Attributes:
        camera: intrinsics (px) and distortion (OpenCV order).
        T_cam_world: (4, 4) rigid transform mapping world points into the camera frame (world unit).
        world_unit: unit of the world frame (``"m"``, ``"mm"``, ...), None when the file does not say.
        world_frame: what the world frame is (``"local-enu"``, ``"stereo-left"``, ...), None when not stated.
        source: the file(s) read, for messages.
    """

    camera: CameraModel
    T_cam_world: np.ndarray
    world_unit: str | None = None
    world_frame: str | None = None
    source: str = ""

    def __post_init__(self) -> None:
        T = as_float_array(self.T_cam_world, f"camera {self.camera.name!r} T_cam_world", (4, 4))
        R = T[:3, :3]
        if not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) \
                or np.linalg.det(R) < 0:
            raise InputError(f"{self.source or self.camera.name}: the pose is not a rotation and a translation "
                             "(R must be orthonormal with det +1)")
        object.__setattr__(self, "T_cam_world", T)

    @property
    def name(self) -> str:
        return self.camera.name

    def project(self, xyz_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points (world unit) → (N, 2) distorted pixels (OpenCV ``projectPoints``)."""
        return project_with_jacobian(self.camera, self.T_cam_world, np.asarray(xyz_world, float))[0]


def padded_distortion(values: Sequence[float]) -> np.ndarray:
    """Distortion coefficients padded with zeros to the next length OpenCV accepts (k1 k2 → k1 k2 0 0)."""
    d = np.asarray(values, dtype=float).ravel()
    n = next((k for k in VALID_DISTORTION_LENGTHS if k >= d.size), None)
    if n is None:
        raise InputError(f"{d.size} distortion coefficients; OpenCV accepts at most 14")
    return np.concatenate([d, np.zeros(n - d.size)])


def size_from_principal_point(K: np.ndarray) -> tuple[int, int]:
    """Image size (px) for a file that does not store it: 2⌈cx⌉ x 2⌈cy⌉, the principal point at the centre
    (959.5 or 960 → 1920). Only the camera model's bookkeeping uses it; no projection depends on it."""
    return 2 * max(1, math.ceil(float(K[0, 2]))), 2 * max(1, math.ceil(float(K[1, 2])))


def read_camera(name: str, paths: Sequence[str | os.PathLike], size_px: tuple[int, int] | None = None,
                ) -> PosedCamera:
    """Read camera ``name`` from one or two files; the format from the names (see ``docs/formats.md``).

    ``.json``: stereotrack calibration [+ ``poses.json``]; ``.yml/.yaml/.xml``: OpenCV FileStorage
    [+ an extrinsics file]; ``.toml``: aniposelib; ``.krtd``: KRTD; a folder or ``cameras.txt`` +
    ``images.txt``: COLMAP text model. ``size_px`` (width, height) for formats without the image size.
    Raises InputError naming the file and the fix.
    """
    files = [Path(p) for p in paths]
    if not files or len(files) > 2:
        raise InputError(f"camera {name!r}: give one or two files (NAME=FILE[,FILE]), got {len(files)}")
    for f in files:
        if not f.exists():
            raise InputError(f"{f}: camera file not found (camera {name!r})")
    suffixes = {f.suffix.lower() for f in files}
    if any(f.is_dir() for f in files) or suffixes == {".txt"}:
        from photogrammetry.cameras_io.colmap import read_colmap

        return read_colmap(name, files)
    if suffixes == {".json"}:
        from photogrammetry.cameras_io.stereotrack_json import read_stereotrack

        return read_stereotrack(name, files)
    if suffixes <= {".yml", ".yaml", ".xml"}:
        from photogrammetry.cameras_io.opencv_fs import read_opencv

        return read_opencv(name, files, size_px)
    if len(files) == 1 and suffixes == {".toml"}:
        from photogrammetry.cameras_io.aniposelib import read_anipose

        return read_anipose(name, files[0])
    if len(files) == 1 and suffixes == {".krtd"}:
        from photogrammetry.cameras_io.krtd import read_krtd

        return read_krtd(name, files[0], size_px)
    raise InputError(f"{','.join(map(str, files))}: unknown camera file type for camera {name!r}; use .json "
                     "(+poses.json), .yml/.yaml/.xml (+extrinsics), .toml (aniposelib), .krtd or a COLMAP folder")
