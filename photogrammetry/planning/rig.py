"""A rig description: cameras not yet installed, as a TOML file (``docs/plan.md``).

```toml
ground_u_m = 0.0                 # height of the (level) ground in the world frame (m); default 0
[cameras.left]
size_px = [1024, 768]            # image width, height (px)
f_px = 1300.0                    # focal length (px); fx = fy
principal_px = [511.5, 383.5]    # principal point (px); default the image centre
position_m = [-1.0, 0.0, 6.0]    # projection centre, east north up (m)
look_at_m = [0.0, 10.0, 1.6]     # a point on the optical axis (m) ...
# yaw_deg = 0.0                  # ... or the axis' heading clockwise from north (deg),
# pitch_deg = 20.0               #     its depression below the horizon (deg),
# roll_deg = 0.0                 #     and the roll about it (deg, clockwise as the camera sees)
```

Frame: east-north-up, metres; the camera axes as OpenCV's (x right, y down, z forward), no lens distortion.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.cameras_io import PosedCamera
from photogrammetry.errors import InputError
from photogrammetry.planning.site import Site

_KEYS = {"size_px", "f_px", "principal_px", "position_m", "look_at_m", "yaw_deg", "pitch_deg", "roll_deg"}


def read_rig(path: Path) -> Site:
    """The site of a rig description (module docstring); InputError naming the file, the camera and the fix."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InputError(f"{path}: rig file not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from exc
    unknown = sorted(set(doc) - {"ground_u_m", "cameras"})
    if unknown:
        raise InputError(f"{path}: unknown key(s) {', '.join(unknown)}; expected ground_u_m and [cameras.NAME]")
    cams = doc.get("cameras")
    if not isinstance(cams, dict) or not cams:
        raise InputError(f"{path}: no [cameras.NAME] table; describe at least one camera")
    cameras = tuple(_camera(path, name, spec) for name, spec in cams.items())
    ground = _number(path, "ground_u_m", doc.get("ground_u_m", 0.0))
    return Site(cameras, (0.0, 0.0, ground), "rig east-north-up", "m", source=str(path))


def R_world_cam_from_axis(forward: np.ndarray, roll_rad: float = 0.0) -> np.ndarray:
    """(3, 3) camera → world rotation of a camera looking along ``forward`` (world, ENU) with the image's x axis
    level (right of the view) before ``roll_rad`` about the axis. Raises InputError for a vertical axis."""
    z = np.asarray(forward, float) / np.linalg.norm(forward)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        raise InputError("a camera looking straight up or down: give a yaw (the image's up direction)")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    return np.column_stack([c * x + s * y, -s * x + c * y, z])


def _camera(path: Path, name: str, spec: dict) -> PosedCamera:
    where = f"{path} [cameras.{name}]"
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a table of keys {', '.join(sorted(_KEYS))}")
    unknown = sorted(set(spec) - _KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}; expected {', '.join(sorted(_KEYS))}")
    for key in ("size_px", "f_px", "position_m"):
        if key not in spec:
            raise InputError(f"{where}: {key} missing")
    w, h = (int(v) for v in _vector(where, "size_px", spec["size_px"], 2))
    f = _number(where, "f_px", spec["f_px"])
    cx, cy = _vector(where, "principal_px", spec.get("principal_px", [(w - 1) / 2, (h - 1) / 2]), 2)
    centre = _vector(where, "position_m", spec["position_m"], 3)
    angles = {"yaw_deg", "pitch_deg"} & set(spec)
    if ("look_at_m" in spec) == bool(angles):
        raise InputError(f"{where}: give either look_at_m or yaw_deg and pitch_deg")
    if "look_at_m" in spec:
        forward = _vector(where, "look_at_m", spec["look_at_m"], 3) - centre
        if np.linalg.norm(forward) < 1e-9:
            raise InputError(f"{where}: look_at_m is the camera's own position")
    else:
        yaw = np.radians(_number(where, "yaw_deg", spec.get("yaw_deg", 0.0)))
        pitch = np.radians(_number(where, "pitch_deg", spec.get("pitch_deg", 0.0)))
        forward = np.array([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), -np.sin(pitch)])
    try:
        R = R_world_cam_from_axis(forward, np.radians(_number(where, "roll_deg", spec.get("roll_deg", 0.0))))
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from exc
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R.T, -R.T @ centre
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return PosedCamera(CameraModel(name, w, h, K, np.zeros(5)), T, "m", "rig east-north-up", where)


def _number(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InputError(f"{where}: {key} = {value!r}; expected a number")
    return float(value)


def _vector(where: str, key: str, value, n: int) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise InputError(f"{where}: {key} = {value!r}; expected a list of {n} numbers")
    return np.array([_number(where, key, v) for v in value])
