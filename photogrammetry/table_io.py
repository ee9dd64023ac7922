"""CSV files for the core tables that travel between stages: ``Observations`` and local ``Trajectory``.

Plain CSV with one header line, full float precision (``repr``), written atomically. Covariances are
stored as their unique entries (px² for observations, m² for trajectories).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.points import Trajectory

OBSERVATION_COLUMNS = ("camera", "frame", "t_s", "point_id", "kind", "u_px", "v_px",
                       "cov_uu_px2", "cov_uv_px2", "cov_vv_px2")
TRAJECTORY_COLUMNS = ("track_id", "frame", "t_s", "x_m", "y_m", "z_m", "cov_xx_m2", "cov_xy_m2", "cov_xz_m2",
                      "cov_yy_m2", "cov_yz_m2", "cov_zz_m2", "n_views", "frame_label")


def write_observations(path: str | Path, obs: Observations) -> Path:
    """Write ``obs`` to ``path`` (CSV, atomic). The camera names are recoverable from the rows and a comment."""
    buf = io.StringIO()
    buf.write("# cameras: " + ",".join(obs.camera_names) + "\n")
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(OBSERVATION_COLUMNS)
    for i in range(len(obs)):
        c = obs.cov_px2[i]
        writer.writerow([obs.camera_names[obs.camera[i]], int(obs.frame[i]), repr(float(obs.t_s[i])), obs.point_id[i],
                         obs.kind[i], repr(float(obs.uv_px[i, 0])), repr(float(obs.uv_px[i, 1])),
                         repr(float(c[0, 0])), repr(float(c[0, 1])), repr(float(c[1, 1]))])
    return atomic_write_text(path, buf.getvalue())


def read_observations(path: str | Path) -> Observations:
    """Read a file written by ``write_observations``. Raises InputError naming the file and line."""
    path = Path(path)
    lines = _read_lines(path)
    if not lines or not lines[0].startswith("# cameras: "):
        raise InputError(f"{path}: not an observations file (first line must be '# cameras: ...')")
    names = tuple(lines[0][len("# cameras: "):].strip().split(","))
    rows = _rows(path, lines[1:], OBSERVATION_COLUMNS, first_line=2)
    index = {n: i for i, n in enumerate(names)}
    try:
        cov = np.array([[[float(r["cov_uu_px2"]), float(r["cov_uv_px2"])],
                         [float(r["cov_uv_px2"]), float(r["cov_vv_px2"])]] for r in rows]).reshape(-1, 2, 2)
        return Observations(
            names,
            np.array([index[r["camera"]] for r in rows], dtype=np.int64),
            np.array([int(r["frame"]) for r in rows], dtype=np.int64),
            np.array([float(r["t_s"]) for r in rows]),
            np.array([r["point_id"] for r in rows], dtype=str),
            np.array([r["kind"] for r in rows], dtype=str),
            np.array([[float(r["u_px"]), float(r["v_px"])] for r in rows]).reshape(-1, 2),
            cov,
        )
    except (KeyError, ValueError) as exc:
        raise InputError(f"{path}: bad value in observations ({exc})") from exc


def write_trajectories(path: str | Path, trajectories: Sequence[Trajectory]) -> Path:
    """Write trajectories (local frame, metres) with their full covariances to one CSV (atomic)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(TRAJECTORY_COLUMNS)
    for traj in trajectories:
        for k in range(len(traj)):
            c = traj.cov_m2[k]
            writer.writerow([traj.track_id, int(traj.frame[k]), repr(float(traj.t_s[k])),
                             *(repr(float(v)) for v in traj.xyz_m[k]),
                             *(repr(float(c[i, j])) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))),
                             int(traj.n_views[k]), traj.frame_label])
    return atomic_write_text(path, buf.getvalue())


def read_trajectories(path: str | Path) -> list[Trajectory]:
    """Read a file written by ``write_trajectories``, one Trajectory per track id (file order)."""
    path = Path(path)
    rows = _rows(path, _read_lines(path), TRAJECTORY_COLUMNS, first_line=1)
    by_track: dict[int, list[dict]] = {}
    try:
        for r in rows:
            by_track.setdefault(int(r["track_id"]), []).append(r)
        out = []
        for track_id, group in by_track.items():
            cov = np.zeros((len(group), 3, 3))
            for k, r in enumerate(group):
                xx, xy, xz, yy, yz, zz = (float(r[c]) for c in TRAJECTORY_COLUMNS[6:12])
                cov[k] = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
            out.append(Trajectory(
                track_id,
                [float(r["t_s"]) for r in group],
                [int(r["frame"]) for r in group],
                [[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in group],
                cov,
                [int(r["n_views"]) for r in group],
                group[0]["frame_label"],
            ))
        return out
    except ValueError as exc:
        raise InputError(f"{path}: bad value in trajectory file ({exc})") from exc


def _read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError as exc:
        raise InputError(f"{path}: file not found") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 text file") from exc


def _rows(path: Path, lines: list[str], columns: Sequence[str], first_line: int) -> list[dict]:
    reader = csv.DictReader(lines)
    missing = [c for c in columns if c not in (reader.fieldnames or [])]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; expected {list(columns)}")
    rows = list(reader)
    for n, row in enumerate(rows):
        if None in row or any(v is None for v in row.values()):
            raise InputError(f"{path}:{first_line + n + 1}: wrong number of fields")
    return rows
