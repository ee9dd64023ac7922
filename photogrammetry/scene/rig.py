"""The demo scene's stereo rig: true intrinsics (the paper's Table 1), poses, per-pixel rays.

Frames: the *site* frame S has x along the base (to the right when looking at the courtyard), y forward
(horizontal viewing direction), z up, origin on the ground below the middle of the base; the *world*
frame is local ENU (x east, y north, z up) with the same origin, the site's y axis pointing to azimuth
``heading_deg`` (clockwise from north). Camera frames are OpenCV's (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.poses import camera_centre_m, invert, matrix_from_rotation_translation

NOMINAL_SIZE_PX = (1024, 768)
PIXEL_PITCH_MM = 0.0044
"""Sensor pixel pitch (mm/px) used to convert the paper's millimetre intrinsics to pixels."""


@dataclass(frozen=True)
class PaperIntrinsics:
    """One camera of the paper's Table 1 (PhotoModeler model, millimetres).

    Attributes:
        c_mm: camera constant; x0_mm, y0_mm: principal point; K1 (mm^-2), K2 (mm^-4): radial terms of
        PhotoModeler's *correction* ``x_u = x_d (1 + K1 r_d^2 + K2 r_d^4)``; p1, p2: OpenCV tangential
        terms (not in the table; small values so the model has them).
    """

    c_mm: float
    x0_mm: float
    y0_mm: float
    K1: float
    K2: float
    p1: float
    p2: float


PAPER_LEFT = PaperIntrinsics(5.79, 3.03, 2.09, 7.282e-3, 2.444e-4, 2.1e-4, -1.3e-4)
PAPER_RIGHT = PaperIntrinsics(5.73, 3.06, 2.22, 8.988e-3, 4.328e-4, -1.5e-4, 2.4e-4)
_MEAN_X0_MM = (PAPER_LEFT.x0_mm + PAPER_RIGHT.x0_mm) / 2
_MEAN_Y0_MM = (PAPER_LEFT.y0_mm + PAPER_RIGHT.y0_mm) / 2


def opencv_radial_from_photomodeler(c_mm: float, K1: float, K2: float, r_max: float = 0.6) -> tuple[float, float]:
    """OpenCV (k1, k2) of the forward model ``x_d = x_u (1 + k1 r_u^2 + k2 r_u^4)`` (normalised units)
    fitted by least squares to the inverse of PhotoModeler's correction over r_d in [0, r_max]."""
    a, b = K1 * c_mm**2, K2 * c_mm**4
    r_d = np.linspace(1e-3, r_max, 400)
    r_u = r_d * (1 + a * r_d**2 + b * r_d**4)
    A = np.stack([r_u**2, r_u**4], axis=1)
    (k1, k2), *_ = np.linalg.lstsq(A, r_d / r_u - 1.0, rcond=None)
    return float(k1), float(k2)


def intrinsics_from_paper(p: PaperIntrinsics, size_px: tuple[int, int] = NOMINAL_SIZE_PX
                          ) -> tuple[float, tuple[float, float], tuple[float, float, float, float], float]:
    """(f_px, (cx, cy) px, OpenCV (k1, k2, p1, p2), pixel pitch mm) of one paper camera at ``size_px``.

    The sensor keeps the paper's width: pixels scale with ``width / 1024`` (pitch and focal length in px
    scale with it); the principal point keeps its offset from the image centre in mm, so any aspect
    (4:3, 16:9) crops or extends the sensor vertically. Raises InputError for a non-positive size.
    """
    width, height = (int(v) for v in size_px)
    if width <= 0 or height <= 0:
        raise InputError(f"image size {width}x{height}: width and height must be positive")
    s = width / NOMINAL_SIZE_PX[0]
    pitch_mm = PIXEL_PITCH_MM / s
    cx = (width - 1) / 2 + (p.x0_mm - _MEAN_X0_MM) / pitch_mm
    cy = (height - 1) / 2 + (p.y0_mm - _MEAN_Y0_MM) / pitch_mm
    k1, k2 = opencv_radial_from_photomodeler(p.c_mm, p.K1, p.K2)
    return p.c_mm / pitch_mm, (cx, cy), (k1, k2, p.p1, p.p2), pitch_mm


def camera_from_paper(name: str, p: PaperIntrinsics, size_px: tuple[int, int] = NOMINAL_SIZE_PX) -> CameraModel:
    """The true CameraModel of one paper camera at ``size_px`` (see ``intrinsics_from_paper``)."""
    f, (cx, cy), dist, _ = intrinsics_from_paper(p, size_px)
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return CameraModel(name, int(size_px[0]), int(size_px[1]), K, np.array([*dist, 0.0]))


@dataclass(frozen=True)
class RigGeometry:
    """Placement of the two cameras (site frame, metres and degrees).

    Attributes:
        base_m: distance between the projection centres (along site x).
        height_m: height of the projection centres above the ground.
        convergence_deg: total toe-in (each camera turns half of it towards the other).
        pitch_deg: depression of both optical axes below the horizon.
        heading_deg: azimuth of the site's forward axis (clockwise from north).
    """

    base_m: float = 2.0
    height_m: float = 4.5
    convergence_deg: float = 20.0
    pitch_deg: float = 25.0
    heading_deg: float = 32.0


def T_cam_site(centre_site_m: np.ndarray, yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """(4, 4) pose of a camera at ``centre_site_m`` (3,) whose axis has azimuth ``yaw_deg`` from site +y
    towards +x and depression ``pitch_deg``, turned by ``roll_deg`` about its optical axis; maps site points
    into the camera frame.

    Roll turns the camera body clockwise as seen from behind it (its x axis towards its y axis, i.e. the
    image's right edge down), so the scene appears turned counter-clockwise in the image.
    """
    yaw, pitch, roll = np.radians(yaw_deg), np.radians(pitch_deg), np.radians(roll_deg)
    forward = np.array([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), -np.sin(pitch)])
    level_right = np.array([np.cos(yaw), -np.sin(yaw), 0.0])
    level_down = np.cross(forward, level_right)
    right = np.cos(roll) * level_right + np.sin(roll) * level_down
    down = np.cross(forward, right)
    R_site_cam = np.stack([right, down, forward], axis=1)
    return invert(matrix_from_rotation_translation(R_site_cam, np.asarray(centre_site_m, dtype=float)))


def T_site_world(heading_deg: float) -> np.ndarray:
    """(4, 4) transform from local ENU (world) into the site frame (same origin, rotated about z)."""
    a = np.radians(heading_deg)
    # site axes expressed in ENU: x_site -> azimuth heading+90, y_site -> azimuth heading
    R_world_site = np.array([[np.cos(a), np.sin(a), 0.0], [-np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return matrix_from_rotation_translation(R_world_site.T, np.zeros(3))


def rig_poses_site(rig: RigGeometry) -> tuple[np.ndarray, np.ndarray]:
    """``(T_cam_site_left, T_cam_site_right)`` of the installed rig."""
    half = rig.convergence_deg / 2
    left = T_cam_site(np.array([-rig.base_m / 2, 0.0, rig.height_m]), +half, rig.pitch_deg)
    right = T_cam_site(np.array([+rig.base_m / 2, 0.0, rig.height_m]), -half, rig.pitch_deg)
    return left, right


@dataclass(frozen=True)
class RayGrid:
    """Unit ray directions of every supersample of a camera's image, in the camera frame.

    Attributes:
        camera: the camera the rays belong to.
        supersample: K, samples per pixel side (K*K per pixel, on a regular sub-pixel grid).
        dirs_cam: (H*K, W*K, 3) float32 unit directions; sample (i, j) of pixel (u, v) is at
            row ``v*K + i``, column ``u*K + j``, pixel position ``(u + (j+0.5)/K - 0.5, v + (i+0.5)/K - 0.5)``.
    """

    camera: CameraModel
    supersample: int
    dirs_cam: np.ndarray

    def in_frame(self, T_cam_frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(origin (3,), dirs (H*K, W*K, 3) float32) of the rays in the frame ``T_cam_frame`` maps from."""
        R_frame_cam = T_cam_frame[:3, :3].T.astype(np.float32)
        return camera_centre_m(T_cam_frame), self.dirs_cam @ R_frame_cam.T


def ray_grid(camera: CameraModel, supersample: int, knot_px: float = 2.0) -> RayGrid:
    """Rays of every supersample through the full distortion model.

    The distortion is inverted exactly (``cv2.undistortPoints`` iterated to 1e-12) on knots every
    ``knot_px`` pixels and interpolated bicubically in between (separable Catmull-Rom); reprojecting the
    rays with the camera model reproduces the sample positions to < 1e-4 px (tested).
    """
    if int(supersample) != supersample or not 1 <= supersample <= 8:
        raise InputError(f"supersample must be an integer in 1..8, got {supersample!r}")
    k = int(supersample)
    offs = (np.arange(k) + 0.5) / k - 0.5
    us = (np.arange(camera.width_px)[:, None] + offs[None, :]).ravel()
    vs = (np.arange(camera.height_px)[:, None] + offs[None, :]).ravel()
    ku = np.arange(us[0] - 2 * knot_px, us[-1] + 3 * knot_px, knot_px)
    kv = np.arange(vs[0] - 2 * knot_px, vs[-1] + 3 * knot_px, knot_px)
    uu, vv = np.meshgrid(ku, kv)
    pts = np.stack([uu, vv], axis=-1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    knots = cv2.undistortPoints(pts, camera.K, camera.dist, None, None, None, criteria).reshape(kv.size, ku.size, 2)
    wu, iu = _catmull_rom_weights(us, ku[0], knot_px)
    wv, iv = _catmull_rom_weights(vs, kv[0], knot_px)
    rows = np.einsum("vj,vjuc->vuc", wv, knots[iv])  # (len(vs), len(ku), 2)
    xy = np.einsum("uj,vujc->vuc", wu, rows[:, iu])  # (len(vs), len(us), 2)
    dirs = np.concatenate([xy, np.ones(xy.shape[:2] + (1,))], axis=2)
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    return RayGrid(camera, k, dirs.astype(np.float32))


def _catmull_rom_weights(x: np.ndarray, x0: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(weights (N, 4), knot indices (N, 4)) of cubic Catmull-Rom interpolation at ``x`` on knots x0 + i*step."""
    g = (x - x0) / step
    i = np.floor(g).astype(np.int64)
    t = g - i
    w = np.stack([(-t**3 + 2 * t**2 - t) / 2, (3 * t**3 - 5 * t**2 + 2) / 2, (-3 * t**3 + 4 * t**2 + t) / 2,
                  (t**3 - t**2) / 2], axis=1)
    return w, i[:, None] + np.arange(-1, 3)[None, :]
