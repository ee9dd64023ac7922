"""The cameras of a ``SceneSpec``: true models, poses, capture clocks, and the paper rig as specs.

Frames as ``photogrammetry.scene.spec``: site S (x along the base, y forward, z up), world = local ENU;
camera frames are OpenCV's (x right, y down, z forward). Times are seconds on the video clock.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.scene import rig
from photogrammetry.scene.rig import PaperIntrinsics, RigGeometry
from photogrammetry.scene.spec import CameraSpec, SceneSpec

MIN_SIZE_PX, MAX_SIZE_PX = 16, 4096


def camera_model(spec: CameraSpec) -> CameraModel:
    """The true ``CameraModel`` of ``spec``: square pixels, OpenCV (k1, k2, p1, p2, k3 = 0), any image size
    and aspect. Raises InputError for a size outside 16..4096 px or a principal point outside the image."""
    w, h = (int(v) for v in spec.size_px)
    if (w, h) != tuple(spec.size_px) or not (MIN_SIZE_PX <= min(w, h) and max(w, h) <= MAX_SIZE_PX):
        raise InputError(f"camera {spec.name!r}: size {spec.size_px!r} must be integers in "
                         f"{MIN_SIZE_PX}..{MAX_SIZE_PX} px")
    cx, cy = (float(v) for v in spec.principal_px)
    if not (0 <= cx <= w - 1 and 0 <= cy <= h - 1):
        raise InputError(f"camera {spec.name!r}: principal point ({cx}, {cy}) lies outside the {w}x{h} image")
    K = np.array([[float(spec.f_px), 0.0, cx], [0.0, float(spec.f_px), cy], [0.0, 0.0, 1.0]])
    return CameraModel(spec.name, w, h, K, np.array([*(float(d) for d in spec.dist), 0.0]))


def T_cam_site(spec: CameraSpec) -> np.ndarray:
    """(4, 4) site → camera transform of ``spec`` (yaw, pitch, then roll about the optical axis; see
    ``photogrammetry.scene.rig.T_cam_site`` for the sign of roll)."""
    return rig.T_cam_site(np.asarray(spec.centre_site_m, float), spec.yaw_deg, spec.pitch_deg, spec.roll_deg)


def T_world_site(spec: SceneSpec) -> np.ndarray:
    """(4, 4) site → world (local ENU) transform: a rotation about z by the scene's heading."""
    return np.linalg.inv(rig.T_site_world(spec.heading_deg))


def capture_slots(spec: CameraSpec, n_frames: int) -> np.ndarray:
    """(n_frames,) capture slot of each video frame: the slots 0, 1, 2, ... without ``dropped_slots``
    (a camera that lost slots records as many later ones, so every video holds ``n_frames`` frames)."""
    dropped = set(int(s) for s in spec.dropped_slots)
    if any(s < 0 for s in dropped):
        raise InputError(f"camera {spec.name!r}: dropped slots must be >= 0, got {sorted(dropped)}")
    slots = [s for s in range(n_frames + len(dropped)) if s not in dropped]
    return np.array(slots[:n_frames], dtype=np.int64)


def frame_times(spec: CameraSpec, fps: float, n_frames: int) -> np.ndarray:
    """(n_frames,) true capture time (s, video clock) of each frame:
    ``(slot / fps) * (1 + clock_drift_ppm * 1e-6) + clock_offset_s`` (a clock running fast or slow by a
    constant rate, started ``clock_offset_s`` after the video clock)."""
    rate = 1.0 + float(spec.clock_drift_ppm) * 1e-6
    return capture_slots(spec, n_frames) / float(fps) * rate + float(spec.clock_offset_s)


def synchronised(spec: SceneSpec) -> SceneSpec:
    """The synchronised twin of ``spec``: the same scene (seed, rig, people, world, light, dropped slots)
    with every camera's clock offset and drift 0 and a recorder that stamps the frames (``timestamps``),
    named ``<name>-sync``: the reference an unsynchronised scene's result is compared with."""
    cams = tuple(replace(c, clock_offset_s=0.0, clock_drift_ppm=0.0) for c in spec.cameras)
    return replace(spec, name=f"{spec.name}-sync", cameras=cams, video=replace(spec.video, timestamps=True),
                   description=f"{spec.description} (synchronised twin: every clock offset and drift 0)")


def paper_camera(name: str, paper: PaperIntrinsics, size_px: tuple[int, int], centre_site_m: tuple,
                 yaw_deg: float, pitch_deg: float, **extra) -> CameraSpec:
    """A ``CameraSpec`` with one of the paper's cameras' intrinsics at ``size_px`` (see
    ``rig.intrinsics_from_paper``); ``extra``: further CameraSpec fields (noise, clock, roll ...)."""
    f, principal, dist, pitch_mm = rig.intrinsics_from_paper(paper, size_px)
    return CameraSpec(name=name, size_px=(int(size_px[0]), int(size_px[1])), f_px=f, principal_px=principal,
                      dist=dist, centre_site_m=tuple(float(v) for v in centre_site_m), yaw_deg=float(yaw_deg),
                      pitch_deg=float(pitch_deg), pixel_pitch_mm=pitch_mm, **extra)


def aimed_paper_camera(name: str, paper: PaperIntrinsics, size_px: tuple[int, int], centre_site_m: tuple,
                       aim_site_m: tuple, **extra) -> CameraSpec:
    """``paper_camera`` at ``centre_site_m`` whose optical axis passes through ``aim_site_m`` (site, m): yaw
    = azimuth of the aim point from site +y towards +x, pitch = its depression below the horizon (deg)."""
    d = np.subtract(aim_site_m, centre_site_m).astype(float)
    if np.hypot(d[0], d[1]) < 1e-6:
        raise InputError(f"camera {name!r}: aim point {aim_site_m} lies straight below or above its centre")
    yaw = float(np.degrees(np.arctan2(d[0], d[1])))
    pitch = float(np.degrees(np.arctan2(-d[2], np.hypot(d[0], d[1]))))
    return paper_camera(name, paper, size_px, centre_site_m, yaw, pitch, **extra)


def paper_rig(geometry: RigGeometry, size_px: tuple[int, int], right_offset_s: float = 0.002,
              noise_dn: float = 1.8) -> tuple[CameraSpec, CameraSpec]:
    """(left, right) specs of the paper's rig: the cameras ``base_m`` apart along site x at ``height_m``,
    each turned by half the convergence towards the other; the right camera's clock leads by
    ``right_offset_s``."""
    half = geometry.convergence_deg / 2
    z = geometry.height_m
    left = paper_camera("left", rig.PAPER_LEFT, size_px, (-geometry.base_m / 2, 0.0, z), +half,
                        geometry.pitch_deg, noise_dn=noise_dn)
    right = paper_camera("right", rig.PAPER_RIGHT, size_px, (+geometry.base_m / 2, 0.0, z), -half,
                         geometry.pitch_deg, noise_dn=noise_dn, clock_offset_s=right_offset_s)
    return left, right
