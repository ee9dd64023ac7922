"""Chessboard calibration views, ray cast through each camera's true distortion.

Board frame: origin at the first inner corner, x along the ``cols`` inner corners, y along the ``rows``,
z = x × y (pointing away from a camera that sees the printed side); inner corner (i, j) is at
``(i * square_m, j * square_m, 0)``, i.e. OpenCV's object points in ``findChessboardCorners`` order for a
board seen upright. The printed area has (cols + 1) x (rows + 1) squares and a one-square white margin.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.poses import matrix_from_rotation_translation
from photogrammetry.scene import raycast
from photogrammetry.scene.rig import RayGrid

BOARD_WHITE, BOARD_BLACK = 0.80, 0.04


@dataclass(frozen=True)
class BoardSpec:
    """A chessboard: ``cols`` x ``rows`` inner corners, ``square_m`` side (m)."""

    cols: int = 9
    rows: int = 6
    square_m: float = 0.08

    @property
    def spec(self) -> str:
        return f"chessboard:{self.cols}x{self.rows}:{self.square_m * 1000:g}mm"

    def object_points(self) -> np.ndarray:
        """(cols*rows, 3) inner corners in the board frame (m), row-major (x fastest)."""
        jj, ii = np.mgrid[0:self.rows, 0:self.cols]
        return np.stack([ii.ravel() * self.square_m, jj.ravel() * self.square_m, np.zeros(ii.size)], axis=1)

    def outline(self) -> np.ndarray:
        """(4, 3) corners of the printed plate including the white margin (board frame, m)."""
        s = self.square_m
        x0, x1, y0, y1 = -2 * s, (self.cols + 1) * s, -2 * s, (self.rows + 1) * s
        return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)

    @property
    def centre(self) -> np.ndarray:
        return np.array([(self.cols - 1) / 2 * self.square_m, (self.rows - 1) / 2 * self.square_m, 0.0])


def parse_board(spec: str) -> BoardSpec:
    """Parse ``chessboard:COLSxROWS:SIZEmm``; raises InputError on another form."""
    m = re.fullmatch(r"chessboard:(\d+)x(\d+):([0-9.]+)mm", spec.strip())
    if not m:
        raise InputError(f"board spec {spec!r}: expected chessboard:COLSxROWS:SIZEmm, e.g. chessboard:9x6:80mm")
    return BoardSpec(int(m.group(1)), int(m.group(2)), float(m.group(3)) / 1000.0)


def board_albedo(board: BoardSpec, xb: np.ndarray, yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(albedo, on_board mask) for board-frame coordinates (m) of (hk, wk) supersample grids.

    Inside the squares the checker is box-filtered over each sample's footprint (from the finite
    differences of the board coordinates between neighbouring samples), so square edges and inner corners
    are anti-aliased analytically rather than by the sample count alone.
    """
    s = board.square_m
    on = (xb >= -2 * s) & (xb <= (board.cols + 1) * s) & (yb >= -2 * s) & (yb <= (board.rows + 1) * s)
    px, py = xb / s + 1.0, yb / s + 1.0  # square units, squares 0..cols x 0..rows
    wx, wy = np.minimum(_footprint(px), 0.5), np.minimum(_footprint(py), 0.5)

    def tri(p, w):  # box-filtered square wave in -1..1 (+1 on even squares)
        lo = np.abs(np.mod((p - 0.5 * w) * 0.5, 1.0) - 0.5)
        hi = np.abs(np.mod((p + 0.5 * w) * 0.5, 1.0) - 0.5)
        return 2.0 * (lo - hi) / w

    black = 0.5 + 0.5 * tri(px, wx) * tri(py, wy)  # 1 where (ix + iy) is even
    squares = (px >= 0) & (px <= board.cols + 1) & (py >= 0) & (py <= board.rows + 1)
    albedo = np.where(squares, BOARD_WHITE + (BOARD_BLACK - BOARD_WHITE) * black, BOARD_WHITE)
    return albedo, on


def _footprint(p: np.ndarray) -> np.ndarray:
    """Per-sample footprint of a coordinate grid (hk, wk): the larger forward difference to a neighbour."""
    dx = np.abs(np.diff(p, axis=1, append=p[:, -1:]))
    dx[:, -1] = dx[:, -2] if p.shape[1] > 1 else 1.0
    dy = np.abs(np.diff(p, axis=0, append=p[-1:, :]))
    dy[-1, :] = dy[-2, :] if p.shape[0] > 1 else 1.0
    return np.maximum(dx, dy) + 1e-6


def R_from_euler(rx: float, ry: float, rz: float) -> np.ndarray:
    """(3, 3) rotation ``Rx(rx) @ Ry(ry) @ Rz(rz)`` (radians)."""
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def fits(camera: CameraModel, T_cam_board: np.ndarray, board: BoardSpec, margin_px: float) -> bool:
    """True when the whole plate (with its margin) is >= 0.3 m in front of the camera and inside the image
    by ``margin_px``."""
    pts = board.outline() @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]
    if np.any(pts[:, 2] < 0.3):
        return False
    uv = camera.project(pts)
    return bool(np.all(uv >= margin_px) and np.all(uv[:, 0] <= camera.width_px - 1 - margin_px)
                and np.all(uv[:, 1] <= camera.height_px - 1 - margin_px))


def single_camera_poses(camera: CameraModel, board: BoardSpec, n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``n`` board poses ``T_cam_board`` spread over the image: aims on a 3 x 3 grid (then random), each
    tilted 15-60° about a direction that cycles through 8 azimuths, placed as close as the whole plate
    fits inside the image (8 px margin).

    Distances scale with the camera: they run over 1.2-5 times the distance at which the plate spans the
    image width (``f * plate width / W``), so the board fills a like part of any image at any focal length.
    """
    aims = [(fx, fy) for fy in (0.25, 0.5, 0.75) for fx in (0.22, 0.5, 0.78)]
    outline = board.outline()
    span_m = camera.fx * float(np.ptp(outline[:, 0])) / camera.width_px
    distances = np.geomspace(1.2, 5.0, 40) * span_m
    poses = []
    k = 0
    while len(poses) < n:
        fx, fy = aims[k % len(aims)] if k < 2 * len(aims) else tuple(rng.uniform(0.2, 0.8, 2))
        azimuth = np.pi / 4 * ((k * 3) % 8) + rng.uniform(-0.2, 0.2)
        tilt = np.radians(rng.uniform(15, 55) if k % 2 else rng.uniform(40, 60))
        k += 1
        uv = np.array([[fx * (camera.width_px - 1), fy * (camera.height_px - 1)]])
        ray = np.append(camera.normalized_from_pixels(uv)[0], 1.0)
        R = R_from_euler(tilt * np.cos(azimuth), tilt * np.sin(azimuth), np.radians(rng.uniform(-20, 20)))
        for dist in distances:
            t = ray / np.linalg.norm(ray) * dist - R @ board.centre
            T = matrix_from_rotation_translation(R, t)
            if fits(camera, T, board, 8.0):
                poses.append(T)
                break
        if k > 10 * n:
            raise RuntimeError(f"could not place calibration boards inside the {camera.name} image")
    return poses


def _board_rect(camera: CameraModel, T_cam_board: np.ndarray, board: BoardSpec) -> tuple[int, int, int, int]:
    """Pixel rect (u0, v0, u1, v1) (exclusive end, clamped, 3 px margin) holding the board's plate."""
    pts = board.outline() @ T_cam_board[:3, :3].T + T_cam_board[:3, 3]
    uv = camera.project(pts)
    u0 = int(max(0, np.floor(uv[:, 0].min()) - 3))
    v0 = int(max(0, np.floor(uv[:, 1].min()) - 3))
    u1 = int(min(camera.width_px, np.ceil(uv[:, 0].max()) + 4))
    v1 = int(min(camera.height_px, np.ceil(uv[:, 1].max()) + 4))
    return u0, v0, u1, v1


def backdrop(grid: RayGrid, seed: int) -> np.ndarray:
    """(H, W) linear radiance of the textured wall 6 m behind the hand-held calibration boards."""
    k = grid.supersample
    d = grid.dirs_cam[k // 2::k, k // 2::k].reshape(-1, 3).astype(np.float64)
    far = 6.0 / d[:, 2]
    rad = 0.18 + 0.10 * raycast.fractal_noise(far * d[:, 0], far * d[:, 1], 0.4, 3, seed)
    return rad.reshape(grid.camera.height_px, grid.camera.width_px).astype(np.float32)


def _board_coords(dirs_cam: np.ndarray, T_cam_board: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xb, yb, t) for unit camera-frame rays (hk, wk, 3): board-plane coordinates (m) of each ray's hit and
    its distance (m; inf behind the camera), via the plane's homography ``[r1 r2 t]^-1``."""
    G = np.linalg.inv(np.column_stack([T_cam_board[:3, 0], T_cam_board[:3, 1], T_cam_board[:3, 3]]))
    h = dirs_cam @ G.T.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / h[..., 2]
    t = np.where(inv > 0, inv, np.inf)
    return h[..., 0] * inv, h[..., 1] * inv, t


def render_board_view(grid: RayGrid, T_cam_board: np.ndarray, board: BoardSpec, background: np.ndarray) -> np.ndarray:
    """(H, W) linear radiance of a hand-held board at ``T_cam_board`` in front of ``background`` (H, W)."""
    k = grid.supersample
    u0, v0, u1, v1 = _board_rect(grid.camera, T_cam_board, board)
    d = grid.dirs_cam[v0 * k:v1 * k, u0 * k:u1 * k]
    xb, yb, tb = _board_coords(d, T_cam_board)
    albedo, on = board_albedo(board, xb, yb)
    on &= np.isfinite(tb)
    bg = np.repeat(np.repeat(background[v0:v1, u0:u1], k, axis=0), k, axis=1)
    rad = np.where(on, albedo * (0.95 + 0.05 * d[..., 0]), bg)
    out = background.copy()
    out[v0:v1, u0:u1] = rad.reshape(v1 - v0, k, u1 - u0, k).mean(axis=(1, 3))
    return out


def composite_board(grid: RayGrid, t_static: np.ndarray, rgb_static: np.ndarray, static_linear: np.ndarray,
                    T_cam_board: np.ndarray, board: BoardSpec) -> np.ndarray:
    """Linear (H, W, 3) image of the static scene (``static_linear``) with a board at ``T_cam_board`` in front
    of it. ``t_static`` (H*K, W*K) distances and ``rgb_static`` (H*K, W*K, 3) radiance of the static scene."""
    k = grid.supersample
    u0, v0, u1, v1 = _board_rect(grid.camera, T_cam_board, board)
    xb, yb, tb = _board_coords(grid.dirs_cam[v0 * k:v1 * k, u0 * k:u1 * k], T_cam_board)
    albedo, on = board_albedo(board, xb, yb)
    front = on & (tb < t_static[v0 * k:v1 * k, u0 * k:u1 * k])
    rgb = np.where(front[..., None], (albedo * 0.9)[..., None], rgb_static[v0 * k:v1 * k, u0 * k:u1 * k])
    out = static_linear.copy()
    out[v0:v1, u0:u1] = rgb.reshape(v1 - v0, k, u1 - u0, k, 3).mean(axis=(1, 3))
    return out
