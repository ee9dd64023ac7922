"""COLMAP text models: ``cameras.txt`` (intrinsics) + ``images.txt`` (one pose per image).

``images.txt``: ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` then a line of 2D points (may be empty);
(q, t) is world → camera (``T_cam_world``). COLMAP puts pixel centres at +0.5 (cx_colmap = cx_opencv + 0.5).
Models read: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV (the fisheye and other
models have no OpenCV pinhole twin and are refused). An SfM model's world unit is arbitrary (None).
The camera ``NAME`` of ``--camera NAME=...`` is the image's NAME or its stem.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from photogrammetry.atomic import atomic_write_text
from photogrammetry.camera import CameraModel
from photogrammetry.cameras_io import PosedCamera
from photogrammetry.errors import InputError
from photogrammetry.poses import matrix_from_rotation_translation

N_PARAMS = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 4, "RADIAL": 5, "OPENCV": 8, "FULL_OPENCV": 12}


def camera_from_colmap(model: str, width: int, height: int, params: Sequence[float], name: str,
                       where: str) -> CameraModel:
    """One ``cameras.txt`` line's model → CameraModel (OpenCV pixel centres); InputError naming ``where``."""
    if model not in N_PARAMS:
        raise InputError(f"{where}: COLMAP model {model!r} not supported; use one of {', '.join(N_PARAMS)}")
    if len(params) != N_PARAMS[model]:
        raise InputError(f"{where}: COLMAP {model} has {N_PARAMS[model]} parameters, the line has {len(params)}")
    p = list(params)
    if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
        fx = fy = p[0]
        cx, cy = p[1], p[2]
        dist = np.array([p[3] if model != "SIMPLE_PINHOLE" else 0.0, p[4] if model == "RADIAL" else 0.0, 0, 0, 0])
    else:
        fx, fy, cx, cy = p[:4]
        dist = np.array(p[4:8] + [0.0]) if model == "OPENCV" else np.zeros(5)
        if model == "FULL_OPENCV":
            dist = np.array(p[4:12])
            dist = dist[:5] if not dist[5:].any() else dist
    K = np.array([[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1]])
    return CameraModel(name, width, height, K, dist)


def colmap_camera_line(camera_id: int, camera: CameraModel) -> str:
    """The ``cameras.txt`` line of ``camera`` (OPENCV, or FULL_OPENCV with k3..k6); InputError for thin-prism
    or tilted models, which COLMAP lacks."""
    if camera.dist.size > 8:
        raise InputError(f"camera {camera.name!r}: {camera.dist.size} distortion coefficients have no COLMAP model; "
                         "use the standard or rational model")
    dist = np.zeros(8)
    dist[: camera.dist.size] = camera.dist
    intr = [camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5]
    if dist[4:].any():
        model, params = "FULL_OPENCV", intr + dist.tolist()
    else:
        model, params = "OPENCV", intr + dist[:4].tolist()
    return " ".join([str(camera_id), model, str(camera.width_px), str(camera.height_px)]
                    + [repr(float(v)) for v in params])


def read_colmap(name: str, paths: Sequence[str | os.PathLike]) -> PosedCamera:
    """Camera ``name`` (an image NAME or its stem) from a COLMAP text model folder or its two files."""
    cameras_txt, images_txt = _model_files([Path(p) for p in paths])
    intrinsics = {cam_id: rest for cam_id, *rest in camera_lines(cameras_txt)}
    lines = _data_lines(images_txt, keep_empty=True)
    names = []
    for k in range(0, len(lines), 2):  # an image line, then its (possibly empty) 2D-points line
        line_no, f = lines[k]
        if len(f) < 10:
            raise InputError(f"{images_txt}, line {line_no}: not 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME'")
        image_name = " ".join(f[9:])
        names.append(image_name)
        if name not in (image_name, Path(image_name).stem):
            continue
        try:
            qw, qx, qy, qz, tx, ty, tz = (float(v) for v in f[1:8])
        except ValueError as exc:
            raise InputError(f"{images_txt}, line {line_no}: the pose QW..TZ is not 7 numbers") from exc
        if f[8] not in intrinsics:
            raise InputError(f"{images_txt}, line {line_no}: camera id {f[8]} is not in {cameras_txt}")
        model, width, height, params, where = intrinsics[f[8]]
        camera = camera_from_colmap(model, width, height, params, name, where)
        R = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()  # scipy: scalar last; normalises
        return PosedCamera(camera, matrix_from_rotation_translation(R, [tx, ty, tz]), None, None, str(images_txt))
    raise InputError(f"{images_txt}: no image named {name!r}; the model has {', '.join(names) or 'no images'}")


def _model_files(paths: list[Path]) -> tuple[Path, Path]:
    if len(paths) == 1 and paths[0].is_dir():
        paths = [paths[0] / "cameras.txt", paths[0] / "images.txt"]
    by_name = {p.name: p for p in paths}
    if set(by_name) != {"cameras.txt", "images.txt"}:
        raise InputError(f"{','.join(map(str, paths))}: a COLMAP model is a folder with cameras.txt and images.txt, "
                         "or those two files")
    for p in by_name.values():
        if not p.is_file():
            raise InputError(f"{p}: COLMAP model file not found")
    return by_name["cameras.txt"], by_name["images.txt"]


def camera_lines(path: str | os.PathLike) -> list[tuple[str, str, int, int, list[float], str]]:
    """(CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS, "file, line N") of each camera of a COLMAP ``cameras.txt``;
    InputError naming the line when one is not 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...'."""
    path = Path(path)
    out = []
    for line_no, fields in _data_lines(path):
        try:
            out.append((fields[0], fields[1], int(fields[2]), int(fields[3]), [float(x) for x in fields[4:]],
                        f"{path}, line {line_no}"))
        except (IndexError, ValueError) as exc:
            raise InputError(f"{path}, line {line_no}: not 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...'") from exc
    return out


def _data_lines(path: Path, keep_empty: bool = False) -> list[tuple[int, list[str]]]:
    """(line number, fields) of the non-comment lines; empty ones too with ``keep_empty`` (images.txt's empty
    2D-point lines), except trailing ones."""
    out = []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if line.lstrip().startswith("#") or (not line.strip() and not keep_empty):
            continue
        out.append((i, line.split()))
    while out and not out[-1][1] and len(out) % 2 == 1:
        out.pop()
    return out


def write_colmap(folder: str | os.PathLike, cameras: Sequence[PosedCamera]) -> None:
    """Write ``cameras.txt`` and ``images.txt`` into ``folder`` (one COLMAP camera per image, NAME = camera
    name, no 2D points), each atomically."""
    folder = Path(folder)
    cam_lines = ["# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]"]
    img_lines = ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME", "# POINTS2D[] as (X, Y, POINT3D_ID)"]
    for k, posed in enumerate(cameras, start=1):
        cam_lines.append(colmap_camera_line(k, posed.camera))
        qx, qy, qz, qw = Rotation.from_matrix(posed.T_cam_world[:3, :3]).as_quat()
        t = posed.T_cam_world[:3, 3]
        img_lines += [" ".join([str(k), *(repr(float(v)) for v in (qw, qx, qy, qz, *t)), str(k), posed.name]), ""]
    atomic_write_text(folder / "cameras.txt", "\n".join(cam_lines) + "\n")
    atomic_write_text(folder / "images.txt", "\n".join(img_lines) + "\n")
