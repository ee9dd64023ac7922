"""Writers of a scene folder's plain files: CSV tables, JSON, the timestamps and the mask crops.

Every writer is deterministic (no clock, no process state in the bytes), so two renders of the same spec
give byte-identical folders. Layout and columns are documented in ``photogrammetry.scene.truth``.
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from datetime import datetime
from pathlib import Path

import numpy as np

from photogrammetry.camera import CameraModel

ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)
"""Fixed member time of ``masks.npz`` (numpy's own writer stamps the current time)."""


def write_csv(path: Path, columns: tuple[str, ...], rows: list[tuple], comments: tuple[str, ...] = ()) -> None:
    """A CSV with ``#`` comment lines, one header line and ``rows`` (floats to 6 decimals)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        for c in comments:
            f.write(f"# {c}\n")
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([f"{v:.6f}" if isinstance(v, float) else v for v in r])


def write_json(path: Path, data: dict) -> None:
    """``data`` as indented JSON (keys in insertion order)."""
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def iso_utc(when: datetime) -> str:
    """ISO 8601 with a ``Z`` suffix (``2014-06-12T10:00:00Z``)."""
    return when.isoformat().replace("+00:00", "Z")


def write_timestamps(path: Path, times: dict[str, np.ndarray], start_utc: datetime) -> None:
    """``frame,t_<camera>...``: each frame's true capture time (s, video clock) per camera, with the UTC
    of video time 0 in a ``start_utc`` comment (the pipeline's ``[stereo] timestamps`` file)."""
    names = list(times)
    n = len(next(iter(times.values())))
    rows = [(f, *(float(times[c][f]) for c in names)) for f in range(n)]
    write_csv(path, ("frame", *(f"t_{c}" for c in names)), rows,
              (f"start_utc: {iso_utc(start_utc)} (video clock, seconds)",))


def cameras_json(cameras: dict[str, CameraModel], T_cam_world: dict[str, np.ndarray], extra: dict) -> dict:
    """JSON-ready truth of the cameras (size, K, dist, T_cam_world with world = local ENU) plus ``extra``."""
    out = {"cameras": {
        name: {"width": c.width_px, "height": c.height_px, "K": c.K.tolist(), "dist": c.dist.tolist(),
               "T_cam_world": np.asarray(T_cam_world[name]).tolist()}
        for name, c in cameras.items()}}
    out.update(extra)
    return out


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """An ``.npz`` (deflate-compressed zip of ``.npy`` members, readable by ``np.load``) with fixed member
    times and insertion order, so equal arrays give equal bytes."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for key, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, buf.getvalue(), compresslevel=6)
