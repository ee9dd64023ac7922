"""OpenCV FileStorage (XML/YAML) cameras: ``camera_matrix``, ``distortion_coefficients``, ``rvec``, ``tvec``.

The keys may be split over two files (an intrinsics and an extrinsics file, as OpenCV's samples write
them). The pose is ``rvec`` (Rodrigues, rad) or ``R`` (3x3) with ``tvec`` or ``T``: OpenCV's
world → camera transform (``solvePnP``'s output). Optional ``image_width``/``image_height`` (px; else from
the principal point) and ``world_unit`` (a string, e.g. ``m``; the file's unit otherwise unstated).
Read and written with ``cv2.FileStorage``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.atomic import public_mode
from photogrammetry.camera import CameraModel
from photogrammetry.cameras_io import PosedCamera, size_from_principal_point
from photogrammetry.errors import InputError
from photogrammetry.poses import T_cam_world_from_rvec_tvec, matrix_from_rotation_translation

KEYS = ("camera_matrix", "distortion_coefficients", "rvec", "R", "tvec", "T", "image_width", "image_height",
        "world_unit")


def read_opencv(name: str, paths: Sequence[str | os.PathLike], size_px: tuple[int, int] | None = None,
                ) -> PosedCamera:
    """Read camera ``name`` from one or two FileStorage files; InputError naming the file and the key."""
    nodes: dict[str, tuple[object, Path]] = {}
    for path in map(Path, paths):
        for key, value in _read_nodes(path).items():
            if key in nodes:
                raise InputError(f"{path}: {key!r} is also in {nodes[key][1]}; keep it in one of the files")
            nodes[key] = (value, path)
    where = ",".join(str(p) for p in paths)

    def need(*keys: str) -> tuple[np.ndarray, str]:
        for key in keys:
            if key in nodes:
                return nodes[key][0], key
        raise InputError(f"{where}: no {' or '.join(repr(k) for k in keys)}; add it (OpenCV FileStorage matrix)")

    K, _ = need("camera_matrix")
    dist = nodes["distortion_coefficients"][0] if "distortion_coefficients" in nodes else np.zeros(0)
    rot, rot_key = need("rvec", "R")
    t, _ = need("tvec", "T")
    try:
        if rot_key == "rvec":
            T = T_cam_world_from_rvec_tvec(np.ravel(rot), np.ravel(t))
        else:
            T = matrix_from_rotation_translation(rot, np.ravel(t))
        if "image_width" in nodes and "image_height" in nodes:
            size = int(nodes["image_width"][0]), int(nodes["image_height"][0])
        else:
            size = size_px if size_px is not None else size_from_principal_point(np.asarray(K))
        camera = CameraModel(name, size[0], size[1], K, np.ravel(dist))
        unit = nodes.get("world_unit", (None,))[0]
        return PosedCamera(camera, T, unit, None, where)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from exc


def _read_nodes(path: Path) -> dict[str, object]:
    """The known keys of one FileStorage file (matrices as float arrays, sizes as numbers, unit as str)."""
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise InputError(f"{path}: not an OpenCV FileStorage file (YAML/XML): {str(exc).strip()[:120]}") from exc
    if not fs.isOpened():
        raise InputError(f"{path}: cannot open as OpenCV FileStorage (YAML/XML)")
    out: dict[str, object] = {}
    try:
        for key in KEYS:
            node = fs.getNode(key)
            if node.empty():
                continue
            if key == "world_unit":
                out[key] = node.string()
            elif key in ("image_width", "image_height"):
                out[key] = node.real()
            else:
                mat = node.mat()
                if mat is None:
                    raise InputError(f"{path}: {key!r} is not a matrix (write it with FileStorage.write)")
                out[key] = np.asarray(mat, dtype=np.float64)
    finally:
        fs.release()
    return out


def write_opencv(path: str | os.PathLike, posed: PosedCamera, extrinsics_path: str | os.PathLike | None = None,
                 ) -> None:
    """Write ``posed`` as FileStorage (format from the suffix); the pose goes to ``extrinsics_path`` when
    given. Each file is written atomically (temp file in the same folder, then renamed)."""
    cam, T = posed.camera, posed.T_cam_world
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    intrinsics = {"image_width": cam.width_px, "image_height": cam.height_px, "camera_matrix": cam.K,
                  "distortion_coefficients": cam.dist.reshape(-1, 1)}
    extrinsics = {"rvec": rvec.reshape(3, 1), "tvec": T[:3, 3].reshape(3, 1)}
    if posed.world_unit:
        extrinsics["world_unit"] = posed.world_unit
    if extrinsics_path is None:
        _write(Path(path), {**intrinsics, **extrinsics})
    else:
        _write(Path(path), intrinsics)
        _write(Path(extrinsics_path), extrinsics)


def _write(path: Path, entries: dict[str, object]) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".yml", dir=path.parent)
    os.fchmod(fd, public_mode())
    os.close(fd)
    try:
        fs = cv2.FileStorage(tmp, cv2.FILE_STORAGE_WRITE)
        for key, value in entries.items():
            fs.write(key, np.asarray(value, dtype=np.float64) if isinstance(value, np.ndarray) else value)
        fs.release()
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
