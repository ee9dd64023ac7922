"""stereotrack's own camera files: a calibration JSON (``stereotrack calibrate``) and the adjust stage's
``poses.json``.

- ``calib.json`` alone: a stereo calibration gives both cameras a pose in the left camera's frame
  (``stereo-left``, metres: left = identity, right = ``T_right_left``); a one-camera file has no pose.
- ``calib.json,poses.json``: the pose of the camera from ``poses.json``
  (``{"frame": "local-enu", "cameras": {name: {"T_cam_world": 4x4, ...}}}``, metres).
A file with one camera gives it whatever ``NAME`` is asked for; a stereo file must hold ``NAME``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from photogrammetry.atomic import atomic_write_text
from photogrammetry.calibration.io_json import load_calibration
from photogrammetry.camera import CameraModel, StereoCalibration
from photogrammetry.cameras_io import PosedCamera
from photogrammetry.errors import InputError
from photogrammetry.poses import camera_centre_m


def read_stereotrack(name: str, paths: Sequence[str | os.PathLike]) -> PosedCamera:
    """Camera ``name`` from a calibration JSON [+ poses.json]; InputError naming the file and the fix."""
    files = [Path(p) for p in paths]
    calibration = load_calibration(files[0])
    if isinstance(calibration, StereoCalibration):
        cams = {c.camera.name: c.camera for c in (calibration.left, calibration.right)}
        if name not in cams:
            raise InputError(f"{files[0]}: no camera {name!r}; the stereo calibration holds {', '.join(cams)}")
        camera = cams[name]
        T = np.eye(4) if name == calibration.left.camera.name else calibration.T_right_left
        frame = "stereo-left"
    else:
        camera, T, frame = calibration.camera, None, None
    camera = CameraModel(name, camera.width_px, camera.height_px, camera.K, camera.dist)
    if len(files) == 2:
        T, frame = _pose_from_poses_json(files[1], name)
    elif T is None:
        raise InputError(f"{files[0]}: a one-camera calibration holds no pose; give the adjust stage's poses.json "
                         f"too (--camera {name}={files[0]},out/adjust/poses.json)")
    return PosedCamera(camera, T, "m", frame, ",".join(map(str, files)))


def _pose_from_poses_json(path: Path, name: str) -> tuple[np.ndarray, str]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        cameras = doc["cameras"]
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    except (KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a poses.json (no \"cameras\" table); give the adjust stage's poses.json") \
            from exc
    if name not in cameras:
        raise InputError(f"{path}: no pose of camera {name!r}; it holds {', '.join(cameras) or 'none'}")
    try:
        return np.array(cameras[name]["T_cam_world"], dtype=float), str(doc.get("frame", "local-enu"))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: camera {name!r} has no 4x4 \"T_cam_world\"") from exc


def write_poses_json(path: str | os.PathLike, names: Sequence[str], T_cam_world: Sequence[np.ndarray], frame: str,
                     pose_cov: Sequence[np.ndarray] | None = None) -> None:
    """Write ``poses.json`` atomically: per camera ``T_cam_world`` (m), ``centre_m`` and, when given,
    ``pose_cov`` (6x6, GTSAM Pose3 tangent of ``T_world_cam``: rad then m)."""
    data = {}
    for i, name in enumerate(names):
        entry = {"T_cam_world": np.asarray(T_cam_world[i]).tolist()}
        if pose_cov is not None:
            entry["pose_cov"] = np.asarray(pose_cov[i]).tolist()
        entry["centre_m"] = camera_centre_m(T_cam_world[i]).tolist()
        data[name] = entry
    atomic_write_text(path, json.dumps({"frame": frame, "cameras": data}, indent=1))
