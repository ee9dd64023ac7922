"""Synthetic calibration data with known truth: board poses, noisy projected corners, rendered board images."""

from __future__ import annotations

import cv2
import numpy as np

from photogrammetry.calibration.boards import BoardSpec, parse_board
from photogrammetry.calibration.detect import Detection
from photogrammetry.camera import CameraModel

BOARD = parse_board("chessboard:9x6:80mm")
# the paper's rig: 1024x768, f ≈ 1300 px, 2 m base, 20° convergence
TRUE_LEFT = CameraModel("left", 1024, 768, [[1310.0, 0, 518.3], [0, 1308.2, 377.9], [0, 0, 1]],
                        [-0.11, 0.09, 4e-4, -3e-4, 0.0])
TRUE_RIGHT = CameraModel("right", 1024, 768, [[1296.0, 0, 507.1], [0, 1297.5, 391.2], [0, 0, 1]],
                         [-0.13, 0.12, -2e-4, 5e-4, 0.0])
_R_CONV, _ = cv2.Rodrigues(np.array([0.004, np.radians(20.0), 0.003]))
TRUE_R_RIGHT_LEFT = _R_CONV
# right camera 2 m to the right of the left camera (in the left frame), rotated 20° towards it
_C_RIGHT_IN_LEFT = np.array([2.0, 0.01, 0.02])
TRUE_T_RIGHT_LEFT = -TRUE_R_RIGHT_LEFT @ _C_RIGHT_IN_LEFT


def board_poses(rng: np.random.Generator, n: int, board: BoardSpec = BOARD,
                distance_m: tuple[float, float] = (1.8, 3.2),
                centre_left: np.ndarray | None = None, spread_m: float = 0.45, max_tilt_deg: float = 35.0,
                ) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` (rvec, tvec) board poses in the left camera frame, tilted up to ±max_tilt_deg, spread over the view."""
    size = np.array([board.cols - 1, board.rows - 1]) * board.square_m
    poses = []
    for _ in range(n):
        z = rng.uniform(*distance_m)
        tilt = np.radians(rng.uniform(-max_tilt_deg, max_tilt_deg, size=2))
        R, _ = cv2.Rodrigues(np.array([tilt[0], tilt[1], rng.uniform(-0.3, 0.3)]))
        centre = np.array([rng.uniform(-spread_m, spread_m) * z, rng.uniform(-0.3, 0.3) * z, z])
        if centre_left is not None:
            centre = centre_left + np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5)])
        t = centre - R @ np.array([size[0] / 2, size[1] / 2, 0.0])
        poses.append((cv2.Rodrigues(R)[0].ravel(), t))
    return poses


def project_detection(camera: CameraModel, board: BoardSpec, rvec: np.ndarray, tvec: np.ndarray,
                      rng: np.random.Generator, noise_px: float) -> Detection | None:
    """Board corners projected through ``camera`` with Gaussian noise; None when any falls outside."""
    obj = board.object_points()
    uv, _ = cv2.projectPoints(obj, rvec, tvec, camera.K, camera.dist)
    uv = uv.reshape(-1, 2) + rng.normal(0, noise_px, size=(obj.shape[0], 2))
    R, _ = cv2.Rodrigues(rvec)
    z = (obj @ R.T + tvec)[:, 2]
    inside = (uv[:, 0] > 5) & (uv[:, 0] < camera.width_px - 5) & (uv[:, 1] > 5) & (uv[:, 1] < camera.height_px - 5)
    if not inside.all() or (z <= 0).any():
        return None
    return Detection(np.arange(obj.shape[0]), obj, uv, "synthetic")


def mono_detections(seed: int, n_views: int = 20, noise_px: float = 0.3, camera: CameraModel = TRUE_LEFT):
    """``n_views`` noisy synthetic detections of BOARD in ``camera`` (board close, tilted up to ±50°)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n_views:
        rvec, tvec = board_poses(rng, 1, distance_m=(1.0, 1.9), spread_m=0.35, max_tilt_deg=50.0)[0]
        det = project_detection(camera, BOARD, rvec, tvec, rng, noise_px)
        if det is not None:
            out.append((f"view{len(out):02d}", det))
    return out


def stereo_detections(seed: int, n_pairs: int = 15, noise_px: float = 0.3):
    """Synchronized noisy detections of BOARD seen by TRUE_LEFT and TRUE_RIGHT (the 2 m rig)."""
    rng = np.random.default_rng(seed)
    out = []
    centre = np.array([1.0, 0.0, 5.0])  # in front of both cameras
    while len(out) < n_pairs:
        rvec, tvec = board_poses(rng, 1, centre_left=centre)[0]
        R_l, _ = cv2.Rodrigues(rvec)
        R_r = TRUE_R_RIGHT_LEFT @ R_l
        t_r = TRUE_R_RIGHT_LEFT @ tvec + TRUE_T_RIGHT_LEFT
        dl = project_detection(TRUE_LEFT, BOARD, rvec, tvec, rng, noise_px)
        dr = project_detection(TRUE_RIGHT, BOARD, cv2.Rodrigues(R_r)[0].ravel(), t_r, rng, noise_px)
        if dl is not None and dr is not None:
            out.append((f"pair{len(out):02d}", dl, dr))
    return out


def chessboard_texture(board: BoardSpec, px_per_square: int = 24) -> tuple[np.ndarray, float]:
    """Texture image of a chessboard with a one-square white margin; returns (image, metres at pixel 0)."""
    n_x, n_y = board.cols + 1, board.rows + 1
    img = np.full(((n_y + 2) * px_per_square, (n_x + 2) * px_per_square), 255, np.uint8)
    for j in range(n_y):
        for i in range(n_x):
            if (i + j) % 2 == 0:  # the square left-above inner corner 0 is dark; so is the first inner square
                y0, x0 = (j + 1) * px_per_square, (i + 1) * px_per_square
                img[y0 : y0 + px_per_square, x0 : x0 + px_per_square] = 30
    return img, -2 * board.square_m  # texture pixel 0 sits two squares before inner corner 0


_RAYS: dict[tuple, np.ndarray] = {}


def _rays(camera: CameraModel) -> np.ndarray:
    """(H*W, 3) undistorted ray directions (z = 1) of every pixel, cached per camera."""
    key = (camera.size, camera.K.tobytes(), camera.dist.tobytes())
    if key not in _RAYS:
        w, h = camera.size
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        rays = camera.normalized_from_pixels(np.column_stack([u.ravel(), v.ravel()]))
        _RAYS[key] = np.column_stack([rays, np.ones(rays.shape[0])])
    return _RAYS[key]


def render_board(camera: CameraModel, board: BoardSpec, rvec: np.ndarray, tvec: np.ndarray,
                 texture: np.ndarray | None = None, origin_m: float | None = None, m_per_px: float | None = None,
                 ) -> np.ndarray:
    """Gray image of the board seen by ``camera`` (distortion included) on a mid-gray background."""
    if texture is None:
        texture, origin_m = chessboard_texture(board)
        m_per_px = board.square_m / 24
    w, h = camera.size
    d = _rays(camera)
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))
    d_b = d @ R  # R^T d, rows
    o_b = -R.T @ np.asarray(tvec, dtype=np.float64)
    lam = -o_b[2] / d_b[:, 2]
    p = o_b + lam[:, None] * d_b
    map_x = ((p[:, 0] - origin_m) / m_per_px - 0.5).reshape(h, w).astype(np.float32)
    map_y = ((p[:, 1] - origin_m) / m_per_px - 0.5).reshape(h, w).astype(np.float32)
    img = cv2.remap(texture, map_x, map_y, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=128)
    return cv2.GaussianBlur(img, (3, 3), 0.6)


# a small 640x480 rig for rendered stereo tests: 12 cm base, 5° convergence
SMALL_LEFT = CameraModel("left", 640, 480, [[560.0, 0, 322.0], [0, 561.0, 236.0], [0, 0, 1]], [-0.2, 0.08, 0, 0, 0])
SMALL_RIGHT = CameraModel("right", 640, 480, [[555.0, 0, 318.0], [0, 556.0, 242.0], [0, 0, 1]],
                          [-0.18, 0.06, 0, 0, 0])
SMALL_R, _ = cv2.Rodrigues(np.array([0.002, np.radians(5.0), -0.003]))
SMALL_T = -SMALL_R @ np.array([0.12, 0.0, 0.0])
