"""Ground truth of a rendered scene folder: what is written to ``truth/`` and how to read it back.

Files (all ENU coordinates in the local frame of ``cameras.json``'s ``geo_origin``):
- ``cameras.json``: per camera ``width``, ``height``, ``K`` (3x3), ``dist`` (OpenCV k1 k2 p1 p2 k3),
  ``T_cam_world`` (4x4, world = local ENU); ``geo_origin`` (``georef.local_frame.LocalFrame.to_dict``);
  ``fps``; ``clock``: ``offsets_s`` (per camera: capture slot k is at ``(k / fps) * (1 + drift * 1e-6) +
  offset``), ``drifts_ppm`` (per camera; absent when no clock drifts), ``right_offset_s`` (second camera's
  offset minus the first's; absent for a single camera), ``gnss_offset_s`` (true UTC of video time t is
  ``video_start_utc + t + gnss_offset_s``), ``video_start_utc``; ``mask_definition``.
- ``trajectory.csv``: ``frame,camera,t_s,track_id`` + ``{centroid,feet,head_top,antenna}_{e,n,u}`` (m) at
  that camera's capture time of that frame (``video/timestamps.csv``, or ``truth/timestamps.csv`` when the
  recorder stamped no frames; dropped slots are skipped), one row
  per person (track_id = index in the spec + 1; see ``photogrammetry.scene.body.Walker``).
- ``masks.csv``: ``frame,camera,t_s,track_id,bbox_x,bbox_y,bbox_w,bbox_h,centroid_u,centroid_v,area_px,
  visible_fraction,clipped,occluded`` (px, distorted image; see ``photogrammetry.scene.video``).
- ``masks.npz``: coverage crops ``{camera}_{frame}_{track_id}`` (uint8, 255 = full) with offsets
  ``{key}_xy`` = (x0, y0).
- ``targets.csv``: ``id,camera,u,v,visible`` exact projections of the target centres (px).
- ``timestamps.csv`` (only when the recorder stamped no frames, ``VideoSpec.timestamps`` False):
  ``frame,t_<camera>...`` true exposure times (s, video clock), the file ``video/timestamps.csv`` would be.
- ``board_poses.json``: true board pose of every calibration image (``T_cam_board``) and stereo pair
  (``T_world_board``).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError

REFERENCE_POINTS = ("centroid", "feet", "head_top", "antenna")
TRAJECTORY_COLUMNS = ("frame", "camera", "t_s", "track_id") + tuple(
    f"{p}_{a}" for p in REFERENCE_POINTS for a in "enu")
MASK_COLUMNS = ("frame", "camera", "t_s", "track_id", "bbox_x", "bbox_y", "bbox_w", "bbox_h", "centroid_u",
                "centroid_v", "area_px", "visible_fraction", "clipped", "occluded")


@dataclass(frozen=True)
class SceneTruth:
    """Everything the renderer knows, read back from ``truth/``.

    Attributes:
        cameras: name -> true CameraModel; T_cam_world: name -> (4, 4) pose (world = local ENU).
        origin: the local ENU frame (its WGS84 origin). fps: frame rate. clock_offsets_s (s),
        clock_drifts_ppm (0 for every camera when the file states none), right_offset_s (s; None for a
        single camera), gnss_offset_s, video_start_utc: clock facts (see the module docstring).
        trajectory: column -> (N,) array (``camera`` as str), as in ``trajectory.csv``.
        masks: column -> (M,) array, as in ``masks.csv``. targets: column -> array, as in ``targets.csv``.
        root: the scene folder.
    """

    cameras: dict[str, CameraModel]
    T_cam_world: dict[str, np.ndarray]
    origin: LocalFrame
    fps: float
    clock_offsets_s: dict[str, float]
    clock_drifts_ppm: dict[str, float]
    right_offset_s: float | None
    gnss_offset_s: float
    video_start_utc: str
    trajectory: dict[str, np.ndarray]
    masks: dict[str, np.ndarray]
    targets: dict[str, np.ndarray]
    root: Path

    def points(self, camera: str, name: str, track_id: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(frames (N,), ENU (N, 3)) of reference point ``name`` at ``camera``'s epochs for one track."""
        tr = self.trajectory
        sel = (tr["camera"] == camera) & (tr["track_id"] == track_id)
        return tr["frame"][sel], np.stack([tr[f"{name}_{a}"][sel] for a in "enu"], axis=1)

    def mask_crop(self, camera: str, frame: int, track_id: int = 1) -> tuple[int, int, np.ndarray]:
        """(x0, y0, coverage (h, w) float 0..1) of one object's truth mask."""
        key = f"{camera}_{frame}_{track_id}"
        with np.load(self.root / "truth" / "masks.npz") as z:
            if key not in z:
                return 0, 0, np.zeros((0, 0))
            x0, y0 = (int(v) for v in z[key + "_xy"])
            return x0, y0, z[key].astype(np.float64) / 255.0


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Column -> array for a CSV written by ``write_csv`` (numeric where every value parses)."""
    with open(path, encoding="utf-8") as f:
        lines = [line for line in f if not line.startswith("#")]
    reader = csv.reader(lines)
    header = next(reader)
    cols: list[list[str]] = [[] for _ in header]
    for row in reader:
        for i, v in enumerate(row):
            cols[i].append(v)
    out = {}
    for name, values in zip(header, cols):
        try:
            arr = np.array([float(v) for v in values])
            out[name] = arr.astype(np.int64) if values and all(v.lstrip("-").isdigit() for v in values) else arr
        except ValueError:
            out[name] = np.array(values)
    return out


def load_truth(folder) -> SceneTruth:
    """Read the truth of a scene folder (a path or a ``SceneFolder``) written by ``render_spec``; raises
    InputError when it is not one."""
    root = Path(folder)
    path = root / "truth" / "cameras.json"
    if not path.is_file():
        raise InputError(f"{path}: not found; render a scene with `stereotrack scene render` first")
    data = json.loads(path.read_text(encoding="utf-8"))
    cams, poses = {}, {}
    for name, c in data["cameras"].items():
        cams[name] = CameraModel(name, c["width"], c["height"], np.array(c["K"]), np.array(c["dist"]))
        poses[name] = np.array(c["T_cam_world"])
    clock = data["clock"]
    return SceneTruth(
        cameras=cams, T_cam_world=poses, origin=LocalFrame.from_dict(data["geo_origin"]), fps=float(data["fps"]),
        clock_offsets_s={k: float(v) for k, v in clock["offsets_s"].items()},
        clock_drifts_ppm={k: float(clock.get("drifts_ppm", {}).get(k, 0.0)) for k in clock["offsets_s"]},
        right_offset_s=float(clock["right_offset_s"]) if "right_offset_s" in clock else None,
        gnss_offset_s=float(clock["gnss_offset_s"]), video_start_utc=str(clock["video_start_utc"]),
        trajectory=read_csv(root / "truth" / "trajectory.csv"), masks=read_csv(root / "truth" / "masks.csv"),
        targets=read_csv(root / "truth" / "targets.csv"), root=root,
    )
