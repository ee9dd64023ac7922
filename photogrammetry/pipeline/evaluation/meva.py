"""The MEVA 2018-03 scene (8 KRTD cameras, hand-picked landmark tracks, 5 map-picked GCPs) as a real-data check.

Read in place from ``../shared/data/meva_2018-03_scene`` (its README): the cameras' world is MEVA's ENU frame
in metres; ``geo_origin.txt`` anchors it in WGS84 (pyproj topocentric, ``georef.local_frame``).
- ``triangulate``: every track seen by ≥ 2 modelled cameras through ``photogrammetry.multiview``.
- ``compare_landmarks``: differences to the published ``landmarks.ply``, and how far apart the two place each
  landmark in the images (against the published model's own reprojection residual).
- ``adjust_to_gcps``: the 8-camera network (poses free, tracks as tie points) adjusted against the GCPs
  (``photogrammetry.adjustment.adjust``: GTSAM, robust first solve, data snooping). A GCP is tied to the
  track observed nearest the projection of its model-frame ``location`` (the source's registration);
  its WGS84 coordinates go to ENU about ``geo_origin.txt`` with a metre-level σ.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef.control_io import read_geojson_control
from georef.local_frame import LocalFrame, local_control_points
from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings
from photogrammetry.adjustment.solve import adjust
from photogrammetry.camera import Calibration
from photogrammetry.cameras_io import PosedCamera
from photogrammetry.cameras_io.krtd import read_krtd
from photogrammetry.errors import InputError
from photogrammetry.multiview import TriangulatedPoints, triangulate_points
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint
from photogrammetry.poses import camera_centre_m
from photogrammetry.vital_io import read_frames_txt, read_ply_vertices, read_tracks_txt

SCENE = "meva_2018-03_scene"


@dataclass(frozen=True)
class MevaScene:
    """The scene as read. ``observations``: the tracks' rows in the modelled cameras (point id = track id,
    σ ``sigma_px``); ``landmark_id``/``landmark_xyz_m``: the published landmarks (ENU, m); ``gcp_world``: the
    GCPs in WGS84 (EPSG:4979); ``gcp_location``: their ``properties.location`` (model frame, m);
    ``n_unmodelled``: observations in cameras without a model."""

    cameras: tuple[PosedCamera, ...]
    observations: Observations
    landmark_id: np.ndarray
    landmark_xyz_m: np.ndarray
    gcp_world: tuple[ControlPoint, ...]
    gcp_location: tuple[ControlPoint, ...]
    frame: LocalFrame
    n_unmodelled: int


def load_scene(folder: str | Path, sigma_px: float = 1.0, gcp_sigma_m: tuple[float, float] = (1.0, 1.0),
               ) -> MevaScene:
    """Read the scene folder; InputError naming a missing file."""
    folder = Path(folder)
    for name in ("frames.txt", "tracks.txt", "landmarks.ply", "gcps.json", "geo_origin.txt", "cameras"):
        if not (folder / name).exists():
            raise InputError(f"{folder / name}: not found; is {folder} the MEVA 2018-03 scene folder?")
    cameras = tuple(read_krtd(p.stem, p) for p in sorted((folder / "cameras").glob("*.krtd")))
    names = [c.name for c in cameras]
    frames = read_frames_txt(folder / "frames.txt")
    tracks = read_tracks_txt(folder / "tracks.txt", frames)
    modelled = np.isin(np.array(frames)[tracks.frame], names)
    rows = [(frames[f], -1, 0.0, str(t), "tie", uv[0], uv[1], sigma_px)
            for t, f, uv, ok in zip(tracks.track_id, tracks.frame, tracks.uv_px, modelled) if ok]
    ply = read_ply_vertices(folder / "landmarks.ply")
    lat, lon, h = (float(v) for v in (folder / "geo_origin.txt").read_text().split()[:3])
    world, local = read_geojson_control(folder / "gcps.json", sigma_m=gcp_sigma_m)
    return MevaScene(cameras, Observations.from_rows(names, rows), ply["track_id"].astype(int).astype(str),
                     np.column_stack([ply["x"], ply["y"], ply["z"]]), tuple(world), tuple(local),
                     LocalFrame(lat, lon, h), int((~modelled).sum()))


def triangulate(scene: MevaScene) -> TriangulatedPoints:
    """Every track of the modelled cameras (≥ 2 views: multi-view; one view: unsolved)."""
    return triangulate_points(scene.cameras, scene.observations)


def reprojection_by_camera(cameras, observations: Observations, xyz_of: dict[str, np.ndarray]) -> dict:
    """Per camera and overall: n, RMS, median and max (px) of |observed − projected| for the rows whose point
    has a position in ``xyz_of`` (point id → (3,) world)."""
    out, every = {}, []
    for c, cam in enumerate(cameras):
        rows = [r for r in np.flatnonzero(observations.camera == c) if observations.point_id[r] in xyz_of]
        if not rows:
            continue
        xyz = np.array([xyz_of[observations.point_id[r]] for r in rows])
        e = np.linalg.norm(observations.uv_px[rows] - cam.project(xyz), axis=1)
        every.append(e)
        out[cam.name] = _stats(e)
    out["all"] = _stats(np.concatenate(every) if every else np.zeros(0))
    return out


def _stats(e: np.ndarray) -> dict:
    if not len(e):
        return {"n": 0, "rms_px": float("nan"), "median_px": float("nan"), "max_px": float("nan")}
    return {"n": int(len(e)), "rms_px": float(np.sqrt(np.mean(e**2))), "median_px": float(np.median(e)),
            "max_px": float(e.max())}


def compare_landmarks(scene: MevaScene, points: TriangulatedPoints) -> dict:
    """Ours against the published landmarks: per landmark the difference (m, ENU), and per observation how far
    apart the two put it in the image (px), beside both models' reprojection statistics."""
    ours = {p: x for p, x, ok in zip(points.point_id.tolist(), points.xyz, points.solved) if ok}
    published = dict(zip(scene.landmark_id.tolist(), scene.landmark_xyz_m))
    common = [p for p in scene.landmark_id.tolist() if p in ours]
    diff = np.array([ours[p] - published[p] for p in common]).reshape(-1, 3)
    apart = []
    for c, cam in enumerate(scene.cameras):
        rows = [r for r in np.flatnonzero(scene.observations.camera == c) if scene.observations.point_id[r] in ours
                and scene.observations.point_id[r] in published]
        if rows:
            ids = scene.observations.point_id[rows]
            apart.append(np.linalg.norm(cam.project(np.array([ours[p] for p in ids]))
                                        - cam.project(np.array([published[p] for p in ids])), axis=1))
    norm = np.linalg.norm(diff, axis=1)
    return {"ids": common, "diff_m": diff, "n_published": len(published), "n_common": len(common),
            "diff_median_m": float(np.median(norm)), "diff_p90_m": float(np.percentile(norm, 90)),
            "diff_max_m": float(norm.max()), "image_apart": _stats(np.concatenate(apart)),
            "published": reprojection_by_camera(scene.cameras, scene.observations, published),
            "ours": reprojection_by_camera(scene.cameras, scene.observations, ours)}


def gcp_tracks(scene: MevaScene, gate_px: float = 5.0) -> dict[str, str]:
    """GCP id → the track observed nearest the projection of its ``location`` (within ``gate_px`` in some
    camera); GCPs without such a track are left out."""
    out = {}
    for gcp in scene.gcp_location:
        best = (gate_px, None)
        for c, cam in enumerate(scene.cameras):
            rows = np.flatnonzero(scene.observations.camera == c)
            depth = (cam.T_cam_world[:3, :3] @ gcp.coords + cam.T_cam_world[:3, 3])[2]
            if not len(rows) or depth <= 0:
                continue
            d = np.linalg.norm(scene.observations.uv_px[rows] - cam.project(gcp.coords[None]), axis=1)
            if d.min() < best[0]:
                best = (float(d.min()), str(scene.observations.point_id[rows[np.argmin(d)]]))
        if best[1] is not None:
            out[gcp.id] = best[1]
    return out


@dataclass(frozen=True)
class GcpAdjustment:
    """The network adjusted to the GCPs. ``result``: the AdjustmentResult (local ENU about geo_origin, m);
    ``gcp``: per GCP its track, ENU, the residual before (ENU − the track triangulated in the published
    cameras) and after (adjusted − ENU), m; ``cameras``: per camera the centre's shift (m, ENU), rotation
    change (deg) and the adjusted centre's σ (m, ENU)."""

    result: AdjustmentResult
    gcp: dict
    cameras: dict


def adjust_to_gcps(scene: MevaScene, points: TriangulatedPoints, settings: AdjustmentSettings | None = None,
                   ) -> GcpAdjustment:
    """Adjust poses and tie points against the GCPs (see the module docstring). ``points``: ``triangulate``'s."""
    tie = dict(zip(points.point_id.tolist(), points.n_views))
    track_of = gcp_tracks(scene)
    gcp_of = {t: g for g, t in track_of.items()}
    obs = scene.observations
    keep = np.array([p in gcp_of or tie[p] >= 2 for p in obs.point_id.tolist()])
    kind = np.where([p in gcp_of for p in obs.point_id.tolist()], "control", "tie")
    pid = np.array([gcp_of.get(p, p) for p in obs.point_id.tolist()])
    work = Observations(obs.camera_names, obs.camera, obs.frame, obs.t_s, pid, kind, obs.uv_px, obs.cov_px2)
    work = work.select(keep)
    enu = local_control_points([g for g in scene.gcp_world if g.id in track_of], scene.frame)
    cals = {c.name: Calibration(c.camera, {}, 0.0) for c in scene.cameras}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # no target epochs: nothing to warn about (listed in result)
        result = adjust(work, cals, enu, settings or AdjustmentSettings(),
                        initial_poses={c.name: c.T_cam_world for c in scene.cameras})
    xyz0 = dict(zip(points.point_id.tolist(), points.xyz))
    k_of = {p: k for k, p in enumerate(result.point_ids.tolist())}
    gcp = {g.id: {"track": track_of[g.id], "enu_m": g.coords, "before_m": g.coords - xyz0[track_of[g.id]],
                  "after_m": result.point_residual_m[k_of[g.id]],
                  "sigma_m": np.sqrt(np.diag(result.point_cov_m2[k_of[g.id]]))} for g in enu}
    cams = {}
    for i, cam in enumerate(scene.cameras):
        T0, T1 = cam.T_cam_world, result.T_cam_world[i]
        dR = T1[:3, :3] @ T0[:3, :3].T
        R_wc = T1[:3, :3].T
        cov_c = R_wc @ result.pose_cov[i][3:, 3:] @ R_wc.T  # Pose3 tangent translation is in the camera frame
        cams[cam.name] = {"shift_m": camera_centre_m(T1) - camera_centre_m(T0),
                          "rotation_deg": float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))),
                          "centre_sigma_m": np.sqrt(np.diag(cov_c))}
    return GcpAdjustment(result, gcp, cams)
