"""A seeded synthetic copy of the paper's stereo rig with exact truth (reusable by any test or benchmark).

Geometry (local ENU, metres): two 1024x768 cameras, f ≈ 1300 px, 3 m above the ground, 2 m apart along east,
each yawed 10° towards the other (20° convergence) and pitched 8° down, looking north. Two straight tracks
(reference point 1 m above the ground) walk east-west at 6 m and 10 m north of the baseline; control points
on the ground and on a wall, tie points on the ground and the wall. ``make_rig`` gives truth; ``observe``
draws noisy pixels (target, tie and control rows of one ``Observations`` table).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.association import target_id
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint
from photogrammetry.poses import invert, matrix_from_rotation_translation

CAMERAS = ("left", "right")
WIDTH, HEIGHT = 1024, 768


@dataclass(frozen=True)
class TrackTruth:
    """Truth of one walking track: (N,) times, frames and (N, 3) ENU positions of the reference point."""

    track_id: int
    t_s: np.ndarray
    frame: np.ndarray
    xyz_m: np.ndarray


@dataclass(frozen=True)
class SyntheticRig:
    """Exact truth of the rig: calibrations, poses (T_cam_world), control, tie points and tracks."""

    calibrations: dict[str, Calibration]
    T_cam_world: dict[str, np.ndarray]
    control_xyz_m: dict[str, np.ndarray]
    control_sigma_m: float
    tie_xyz_m: dict[str, np.ndarray]
    tracks: tuple[TrackTruth, ...]

    @property
    def stereo(self) -> StereoCalibration:
        T_rl = self.T_cam_world["right"] @ invert(self.T_cam_world["left"])
        return StereoCalibration(
            self.calibrations["left"], self.calibrations["right"], T_rl[:3, :3], T_rl[:3, 3], rms_px=0.3,
            std={"rx": 2e-4, "ry": 2e-4, "rz": 2e-4, "tx": 2e-3, "ty": 2e-3, "tz": 2e-3},
        )

    def project(self, camera: str, xyz_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) distorted pixels of world points and a (N,) bool mask of those inside the image, in front."""
        T = self.T_cam_world[camera]
        pc = xyz_m @ T[:3, :3].T + T[:3, 3]
        front = pc[:, 2] > 0.1
        uv = np.full((len(xyz_m), 2), np.nan)
        if front.any():
            uv[front] = self.calibrations[camera].camera.project(pc[front])
        inside = front & (uv[:, 0] >= 0) & (uv[:, 0] <= WIDTH - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= HEIGHT - 1)
        return uv, inside

    def control_points(self, rng: np.random.Generator | None = None, check_ids: tuple[str, ...] = ()) -> list:
        """ControlPoint list in local ENU; with ``rng`` the coordinates carry survey noise of σ."""
        out = []
        for pid, xyz in self.control_xyz_m.items():
            noise = rng.normal(0, self.control_sigma_m, 3) if rng is not None else np.zeros(3)
            role = "check" if pid in check_ids else "control"
            out.append(ControlPoint(pid, xyz + noise, "local-enu", np.full(3, self.control_sigma_m), role))
        return out


def _camera(name: str, fx: float, cx: float, cy: float, dist: tuple[float, ...]) -> Calibration:
    K = np.array([[fx, 0.0, cx], [0.0, fx * 1.0005, cy], [0.0, 0.0, 1.0]])
    model = CameraModel(name, WIDTH, HEIGHT, K, np.array(dist))
    std = {"fx": 1.0, "fy": 1.0, "cx": 0.8, "cy": 0.8, "k1": 1e-3, "k2": 2e-3, "p1": 1e-4, "p2": 1e-4, "k3": 3e-3}
    return Calibration(model, std, rms_px=0.3, board="synthetic")


def _T_cam_world(centre: np.ndarray, yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """Camera looking north (+y), yawed about up (positive = towards east) and pitched down."""
    R_world_cam0 = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # columns: cam x, y, z in ENU
    yaw, pitch = np.radians(yaw_deg), np.radians(pitch_deg)
    Rz = np.array([[np.cos(-yaw), -np.sin(-yaw), 0], [np.sin(-yaw), np.cos(-yaw), 0], [0, 0, 1.0]])
    Rx = np.array([[1.0, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]])
    R_world_cam = Rz @ R_world_cam0 @ Rx.T
    return invert(matrix_from_rotation_translation(R_world_cam, centre))


def make_rig(
    n_epochs: int = 80,
    seed: int = 0,
    n_control: int = 12,
    control_sigma_m: float = 0.005,
    n_tie: int = 60,
    fps: float = 10.0,
    speed_m_s: float = 1.2,
    k3: float = -0.02,
    smooth_turns: bool = False,
) -> SyntheticRig:
    """Build the rig; each track walks back and forth along its line (9 m long) for ``n_epochs`` epochs.

    ``smooth_turns``: a sinusoidal speed profile (bounded acceleration ≈ 0.8 m/s²) instead of instant reversals.
    """
    rng = np.random.default_rng(seed)
    cams = {
        "left": _camera("left", 1300.0, 515.0, 381.0, (-0.12, 0.08, 1e-4, -2e-4, k3)),
        "right": _camera("right", 1296.0, 509.0, 387.0, (-0.11, 0.07, -1e-4, 1e-4, k3)),
    }
    poses = {
        "left": _T_cam_world(np.array([-1.0, 0.0, 3.0]), 10.0, 8.0),
        "right": _T_cam_world(np.array([1.0, 0.0, 3.0]), -10.0, 8.0),
    }
    rig0 = SyntheticRig(cams, poses, {}, control_sigma_m, {}, ())
    control = _visible_points(rig0, rng, n_control, "C", wall_fraction=0.3)
    tie = _visible_points(rig0, rng, n_tie, "T", wall_fraction=0.5)
    tracks = []
    for track_id, north in ((1, 10.0), (2, 6.0)):
        t = np.arange(n_epochs) / fps + 0.013 * track_id
        if smooth_turns:
            east = -4.5 * np.cos(np.pi * t * speed_m_s / 9.0)
        else:
            s = (t * speed_m_s) % 18.0
            east = np.where(s < 9.0, -4.5 + s, 13.5 - s)
        wobble = 0.05 * np.sin(2 * np.pi * 0.4 * t)
        xyz = np.column_stack([east, north + wobble, np.full_like(t, 1.0)])
        tracks.append(TrackTruth(track_id, t, np.arange(n_epochs), xyz))
    return SyntheticRig(cams, poses, control, control_sigma_m, tie, tuple(tracks))


def _visible_points(rig: SyntheticRig, rng, n: int, prefix: str, wall_fraction: float) -> dict[str, np.ndarray]:
    """n points visible in both cameras: on the ground (u = 0, 4-14 m north) or on a wall at 16 m north."""
    out: dict[str, np.ndarray] = {}
    while len(out) < n:
        if rng.random() < wall_fraction:
            p = np.array([rng.uniform(-4, 4), 16.0, rng.uniform(0.2, 4.0)])
        else:
            p = np.array([rng.uniform(-4, 4), rng.uniform(4.0, 14.0), 0.0])
        if all(rig.project(c, p[None])[1][0] for c in CAMERAS):
            out[f"{prefix}{len(out) + 1:02d}"] = p
    return out


def observe(
    rig: SyntheticRig,
    rng: np.random.Generator,
    sigma_target_px: float = 0.5,
    sigma_tie_px: float = 0.5,
    sigma_control_px: float = 0.5,
    tracks: tuple[int, ...] | None = None,
    target_offsets_m: dict[tuple[str, int], np.ndarray] | None = None,
) -> Observations:
    """Noisy pixel observations of everything visible: targets per epoch, tie and control points once.

    ``target_offsets_m[(camera, track_id)]``: (N, 3) world offsets (m) added to that track's points before that
    camera images them (a silhouette centroid that is not the image of the body point)."""
    rows: list[tuple] = []
    for kind, points, sigma in (("control", rig.control_xyz_m, sigma_control_px), ("tie", rig.tie_xyz_m, sigma_tie_px)):
        ids = list(points)
        xyz = np.array([points[i] for i in ids]).reshape(-1, 3)
        for cam in CAMERAS:
            uv, ok = rig.project(cam, xyz)
            uv = uv + rng.normal(0, sigma, uv.shape)
            rows += [(cam, -1, 0.0, ids[j], kind, uv[j, 0], uv[j, 1], sigma) for j in np.flatnonzero(ok)]
    for tr in rig.tracks:
        if tracks is not None and tr.track_id not in tracks:
            continue
        for cam in CAMERAS:
            shift = (target_offsets_m or {}).get((cam, tr.track_id))
            uv, ok = rig.project(cam, tr.xyz_m if shift is None else tr.xyz_m + shift)
            uv = uv + rng.normal(0, sigma_target_px, uv.shape)
            for j in np.flatnonzero(ok):
                pid = target_id(tr.track_id, tr.t_s[j])
                t = float(tr.t_s[j])
                rows.append((cam, int(tr.frame[j]), t, pid, "target", uv[j, 0], uv[j, 1], sigma_target_px))
    return Observations.from_rows(CAMERAS, rows)


def straight_walk(t_s: np.ndarray, start_m, velocity_m_s) -> np.ndarray:
    """(N, 3) ENU positions (m) of a walker at ``start_m`` moving at ``velocity_m_s`` at times ``t_s``."""
    return np.asarray(start_m, float) + np.outer(t_s, velocity_m_s)


def pacing_walk(t_s: np.ndarray, start_m, velocity_m_s, period_s: float) -> np.ndarray:
    """(N, 3) ENU positions (m) of a walker pacing back and forth along ``velocity_m_s`` about ``start_m``: its
    velocity is ``velocity_m_s`` · cos(2π t / period), so it turns round every half period."""
    phase = 2 * np.pi * np.asarray(t_s, float) / period_s
    return np.asarray(start_m, float) + np.outer(np.sin(phase) * period_s / (2 * np.pi), velocity_m_s)


def walk(t_s: np.ndarray, start_m, velocity_m_s, period_s: float | None = None) -> np.ndarray:
    """``straight_walk``, or ``pacing_walk`` with ``period_s``."""
    return straight_walk(t_s, start_m, velocity_m_s) if period_s is None else \
        pacing_walk(t_s, start_m, velocity_m_s, period_s)


def walker_tracks(rig: SyntheticRig, cam: str, walkers, offset_s: float, rng, fps: float = 25.0,
                  seconds: float = 6.0, sigma_px: float = 0.3, period_s: float | None = None):
    """One camera's tracks (``CameraTracks``) of ``walkers`` ((start, velocity) each; track ids 1, 2, …), straight
    or pacing with ``period_s`` (``walk``): rows stamped k / fps, the camera exposing at stamp + ``offset_s``, pixel
    noise σ ``sigma_px``."""
    from photogrammetry.association import CameraTracks

    t = np.arange(int(seconds * fps)) / fps
    frames, stamps, ids, uv = [], [], [], []
    for tid, (start, vel) in enumerate(walkers, start=1):
        p, ok = rig.project(cam, walk(t + offset_s, start, vel, period_s))
        frames.append(np.arange(len(t))[ok])
        stamps.append(t[ok])
        ids.append(np.full(ok.sum(), tid))
        uv.append(p[ok] + rng.normal(0, sigma_px, (ok.sum(), 2)))
    uv = np.concatenate(uv)
    return CameraTracks(cam, np.concatenate(frames), np.concatenate(stamps), np.concatenate(ids), uv,
                        np.broadcast_to(sigma_px**2 * np.eye(2), (len(uv), 2, 2)))
