"""The site a plan is made for: oriented cameras, what is known of their poses, the ground and the pixel noise.

From a project's output folder (``stereotrack run``/``calibrate`` + ``adjust``), the files of the artifact
catalogue (``photogrammetry.pipeline.artifacts``): ``calibrate/{camera}.json`` and ``adjust/poses.json`` (the
cameras, their pose covariance), ``observe/control_enu.csv`` (the ground plane through the control points, as
the adjustment fits it), ``observe/observations.csv`` (each camera's pixel σ: the median over its target rows of
the u standard deviation, the tracker's boundary σ plus the white share of the model error, without the head
term that only v carries), ``observe/association.json`` (the fitted time-correlated offset σ_b, τ) and
``track/video_{camera}.json`` (the frame rate). Or from any camera files ``triangulate`` reads, or a rig
description (``photogrammetry.planning.rig``), with the ground plane ``u = 0`` and the noise given.

Frame and unit: the cameras' world frame (``local-enu`` for a project), metres.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.cameras_io import PosedCamera, read_camera
from photogrammetry.errors import InputError
from photogrammetry.table_io import read_observations


@dataclass(frozen=True)
class Site:
    """Cameras and what the plan needs of them.

    Attributes:
        cameras: the oriented cameras (world frame, metres).
        ground_plane: (a, b, c) of the ground ``u = a e + b n + c`` (m).
        frame: the world frame's name; unit: its length unit (``"m"``).
        pose_cov: camera name → (6, 6) covariance of its pose (GTSAM Pose3 tangent of T_world_cam, rad then m);
            cameras without an entry are taken as exact.
        sigma_px: camera name → white pixel σ (px) measured by the tracker there; missing: the plan's default.
        fps: the video frame rate (frames/s) when known.
        offset_sigma_m, offset_tau_s: the fitted time-correlated offset (m per axis, s), 0 m when none.
        source: what it was read from, for messages and the sidecar.
    """

    cameras: tuple[PosedCamera, ...]
    ground_plane: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str = "the cameras' world frame"
    unit: str = "m"
    pose_cov: dict[str, np.ndarray] = field(default_factory=dict)
    sigma_px: dict[str, float] = field(default_factory=dict)
    fps: float | None = None
    offset_sigma_m: float = 0.0
    offset_tau_s: float = 1.0
    source: str = ""

    def __post_init__(self) -> None:
        if not self.cameras:
            raise InputError(f"{self.source or 'plan'}: no camera; give --project, --camera or --rig")
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise InputError(f"{self.source}: camera names repeat ({', '.join(names)}); each camera needs its own")


def site_from_project(folder: Path) -> Site:
    """The site of a project's output folder (module docstring); InputError naming the missing file."""
    folder = Path(folder)
    poses_path = folder / "adjust" / "poses.json"
    for path in (poses_path, folder / "observe" / "control_enu.csv"):
        if not path.is_file():
            raise InputError(f"{path}: missing; give the output folder of 'stereotrack run' (after the adjust stage)")
    try:
        poses = json.loads(poses_path.read_text(encoding="utf-8"))
        names = list(poses["cameras"])
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError(f"{poses_path}: not a poses.json of the adjust stage") from exc
    cameras = tuple(read_camera(n, [folder / "calibrate" / f"{n}.json", poses_path]) for n in names)
    pose_cov = {n: np.array(poses["cameras"][n]["pose_cov"], dtype=float) for n in names
                if "pose_cov" in poses["cameras"][n]}
    plane = fit_ground_plane(_control_xyz(folder / "observe" / "control_enu.csv"))
    if plane is None:
        raise InputError(f"{folder / 'observe' / 'control_enu.csv'}: fewer than 3 control points spread on the "
                         "ground; no ground plane to plan on")
    return Site(cameras, plane, str(poses.get("frame", "local-enu")), "m", pose_cov, _sigma_px(folder),
                _fps(folder, names), *_offset(folder), source=str(folder))


def site_from_camera_files(specs: list[str], ground_u_m: float = 0.0) -> Site:
    """Cameras from ``NAME=FILE[,FILE]`` specs (``triangulate``'s readers); the ground ``u = ground_u_m``."""
    cameras = []
    for spec in specs:
        name, _, files = spec.partition("=")
        if not name or not files:
            raise InputError(f"--camera {spec!r}: expected NAME=FILE[,FILE]")
        cameras.append(read_camera(name, [f for f in files.split(",") if f]))
    units = {c.world_unit for c in cameras if c.world_unit}
    frames = {c.world_frame for c in cameras if c.world_frame}
    if units - {"m"}:
        raise InputError(f"camera files in {', '.join(sorted(units))}: the plan works in metres; convert them first")
    if len(frames) > 1:
        raise InputError(f"the cameras are in different world frames ({', '.join(sorted(frames))}); "
                         "bring them into one")
    return Site(tuple(cameras), (0.0, 0.0, ground_u_m), next(iter(frames), "the cameras' world frame"), "m",
                source=", ".join(specs))


def _control_xyz(path: Path) -> np.ndarray:
    with path.open(encoding="utf-8") as handle:
        try:
            return np.array([[float(r["e_m"]), float(r["n_m"]), float(r["u_m"])] for r in csv.DictReader(handle)])
        except (KeyError, ValueError) as exc:
            raise InputError(f"{path}: not a control_enu.csv (columns e_m, n_m, u_m)") from exc


def _sigma_px(folder: Path) -> dict[str, float]:
    path = folder / "observe" / "observations.csv"
    if not path.is_file():
        return {}
    obs = read_observations(path)
    target = obs.kind == "target"
    out = {}
    for c, name in enumerate(obs.camera_names):
        rows = target & (obs.camera == c)
        if rows.any():
            out[name] = float(np.median(np.sqrt(obs.cov_px2[rows, 0, 0])))
    return out


def _fps(folder: Path, names: list[str]) -> float | None:
    rates = []
    for n in names:
        path = folder / "track" / f"video_{n}.json"
        if path.is_file():
            rates.append(float(json.loads(path.read_text(encoding="utf-8"))["fps"]))
    return min(rates) if rates else None


def _offset(folder: Path) -> tuple[float, float]:
    path = folder / "observe" / "association.json"
    if not path.is_file():
        return 0.0, 1.0
    offset = json.loads(path.read_text(encoding="utf-8")).get("centroid_offset")
    if not offset or not offset.get("sigma_m"):
        return 0.0, 1.0
    return float(offset["sigma_m"]), float(offset["tau_s"])
