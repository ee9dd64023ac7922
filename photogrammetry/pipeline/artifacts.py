"""The artifact catalogue: every stage's files by name, with their readers, in one place (as OpenSfM's DataSet).

A stage writes its files under the names below and reads what its upstream stages wrote through the readers
below; no stage imports another stage to load its output. ``{camera}`` stands for a camera name.

| stage | files |
|---|---|
| calibrate | ``{camera}.json`` (interior orientation with σ), ``stereo.json`` (when pairs were given) |
| track | ``tracks_{camera}.csv`` (docs/formats.md), ``video_{camera}.json`` (frames, fps, size), |
|  | ``tieframes_{camera}.npy`` and ``tiefeatures_{camera}.npz`` (for the tie points) |
| observe | ``observations.csv``, ``control_enu.csv``, ``frame.json``, ``association.json``, ``sanity.json`` |
| adjust | ``trajectory_local.csv``, ``poses.json``, ``points.csv``, ``qc.json``, ``sanity.json`` |
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from georef.crs import LOCAL_ENU
from georef.local_frame import LocalFrame
from georef.sanity import Finding
from photogrammetry.atomic import atomic_write_text
from photogrammetry.calibration.io_json import load_calibration
from photogrammetry.camera import Calibration, StereoCalibration
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.points import ControlPoint
from photogrammetry.table_io import read_observations, read_trajectories
from photogrammetry.tiepoints import Features
from tracking.human.tracks_io import TracksTable, read_tracks_csv

CALIBRATION = "{camera}.json"
STEREO = "stereo.json"
TRACKS = "tracks_{camera}.csv"
VIDEO = "video_{camera}.json"
TIE_FRAMES = "tieframes_{camera}.npy"
TIE_FEATURES = "tiefeatures_{camera}.npz"
TIE_DETECTOR = "sift"
OBSERVATIONS = "observations.csv"
CONTROL = "control_enu.csv"
FRAME = "frame.json"
ASSOCIATION = "association.json"
SANITY = "sanity.json"
TRAJECTORY_LOCAL = "trajectory_local.csv"
POSES = "poses.json"
POINTS = "points.csv"
QC = "qc.json"

CATALOGUE = {
    "calibrate": (CALIBRATION, STEREO),
    "track": (TRACKS, VIDEO, TIE_FRAMES, TIE_FEATURES),
    "observe": (OBSERVATIONS, CONTROL, FRAME, ASSOCIATION, SANITY),
    "adjust": (TRAJECTORY_LOCAL, POSES, POINTS, QC, SANITY),
}


def calibrations(ctx: StageContext) -> tuple[dict[str, Calibration], StereoCalibration | None]:
    """The calibrations per camera and the stereo calibration (None without pairs)."""
    cals = {name: load_calibration(ctx.artifact("calibrate", CALIBRATION.format(camera=name)))
            for name in ctx.config.camera_names}
    stereo_path = ctx.workspace.stage_dir("calibrate") / STEREO
    return cals, (load_calibration(stereo_path) if stereo_path.exists() else None)


def tracks(ctx: StageContext) -> dict[str, TracksTable]:
    """Tracks table per camera."""
    return {name: read_tracks_csv(ctx.artifact("track", TRACKS.format(camera=name)))
            for name in ctx.config.camera_names}


def video_info(ctx: StageContext, camera: str) -> dict:
    """What the track stage read of a camera's video (frames, fps, size)."""
    return json.loads(ctx.artifact("track", VIDEO.format(camera=camera)).read_text())


def tie_frames(ctx: StageContext, camera: str) -> np.ndarray:
    """(n, H, W) uint8 grayscale frames of ``camera`` for tie points (n may be 0)."""
    return np.load(ctx.artifact("track", TIE_FRAMES.format(camera=camera)))


def tie_features(ctx: StageContext, camera: str) -> Features:
    """The features of ``camera``'s first tie frame (only when it has one)."""
    with np.load(ctx.artifact("track", TIE_FEATURES.format(camera=camera))) as data:
        descriptors = data["descriptors"]
        return Features(data["uv_px"], descriptors if len(descriptors) else None, TIE_DETECTOR)


def observations(ctx: StageContext) -> tuple[Observations, list[ControlPoint], LocalFrame | None]:
    """The observations, the control points in local ENU and the local frame (None when the CRS was local)."""
    obs = read_observations(ctx.artifact("observe", OBSERVATIONS))
    control = []
    with ctx.artifact("observe", CONTROL).open(encoding="utf-8") as handle:
        for r in csv.DictReader(handle):
            control.append(ControlPoint(r["id"], [float(r["e_m"]), float(r["n_m"]), float(r["u_m"])], LOCAL_ENU,
                                        [float(r["sigma_e_m"]), float(r["sigma_n_m"]), float(r["sigma_u_m"])],
                                        r["role"]))
    frame_data = json.loads(ctx.artifact("observe", FRAME).read_text())
    return obs, control, (LocalFrame.from_dict(frame_data) if frame_data else None)


def target_point(ctx: StageContext) -> str:
    """What the target observations are of: ``"head"`` (the head centre) or ``"centroid"`` (association.json)."""
    return json.loads(ctx.artifact("observe", ASSOCIATION).read_text()).get("point", "centroid")


def centroid_offset(ctx: StageContext) -> dict | None:
    """The reference-point offset process fitted by the observe stage (``centroid_offset.CentroidOffset`` as a
    dict), or None when too few epochs were paired to fit one."""
    return json.loads(ctx.artifact("observe", ASSOCIATION).read_text()).get("centroid_offset")


def track_heights(ctx: StageContext) -> dict[int, tuple[float, float]]:
    """Track id → (mean m, σ m) of the heights the observe stage measured in one view (``association.json``'s
    optional ``track_heights``: ``{"<track id>": [mean_m, sigma_m], ...}``, ``observe.track_height``); empty
    when absent. Raises InputError naming the file on another shape."""
    path = ctx.artifact("observe", ASSOCIATION)
    heights = json.loads(path.read_text()).get("track_heights") or {}
    try:
        out = {int(k): (float(v[0]), float(v[1])) for k, v in heights.items() if len(v) == 2}
    except (AttributeError, TypeError, ValueError, KeyError):
        out = None
    if out is None or len(out) != len(heights):
        raise InputError(f"{path}: track_heights must map a track id to [mean_m, sigma_m]; re-run the observe "
                         "stage (stereotrack run PROJECT --from observe)")
    return out


def write_findings(path: Path, findings: list[Finding]) -> None:
    """``sanity.json``: a stage's sanity findings (shown on the report's first screen)."""
    atomic_write_text(path, json.dumps({"findings": [f.__dict__ for f in findings]}, indent=1))


def trajectories(ctx: StageContext):
    """The adjusted trajectories in the local frame, with full covariances."""
    return read_trajectories(ctx.artifact("adjust", TRAJECTORY_LOCAL))


def points(ctx: StageContext) -> list[dict]:
    """The adjusted static points (control, check, tie) as CSV rows."""
    with ctx.artifact("adjust", POINTS).open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def qc(ctx: StageContext) -> dict:
    """The adjustment's quality control (``qc.json``)."""
    return json.loads(ctx.artifact("adjust", QC).read_text())
