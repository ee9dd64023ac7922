"""Where the installed rig sees a hand-held board: the common view, the board's size, the stereo poses.

A person holds the board at hand height (``HOLD_Z_M``, site frame, m) somewhere every camera sees; the
board faces the middle of the rig. Any rig works (base 1–8 m, convergence 0–45°, height 3–15 m, pitch
5–60°): the common view is found by casting rays of the first camera, and the board grows with the
distance of that view so that a square keeps a like share of the image.
"""

from __future__ import annotations

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.poses import matrix_from_rotation_translation
from photogrammetry.scene import world
from photogrammetry.scene.calib_views import BoardSpec, R_from_euler, fits

HOLD_Z_M = (0.9, 1.9)
"""Height range of the board's centre above the ground (m): held up by a standing person."""
CLASSIC = BoardSpec(13, 9, 0.05)
"""The classic board (13 x 9 inner corners, 50 mm squares), used whenever it is big enough."""
SQUARE_SHARE = 0.0095
"""Smallest share of the image width a square spans at the near edge of the common view (~10 px at 1024
px, where chessboard corners are still found reliably; the paper's rig gives 1.3 % with the classic board)."""
MAX_PLATE_SHARE = 0.5
"""Largest share of an image's width or height the plate may span at the near edge of the common view (so
it fits whole, with room to move, in every camera)."""
SHRINK_TRIES = 4
NEAR_QUANTILE = 0.05
"""The near edge of the common view: this quantile of the distances of points every camera sees."""
_N_PROBES = 6000


def common_view_points(cameras: tuple[CameraModel, ...], T_cam_site: tuple[np.ndarray, ...],
                       board: BoardSpec = CLASSIC) -> np.ndarray:
    """(N, 3) site points at hand height (raised by half the plate's height for a large ``board``) that lie
    in the central 80 % of every image (a fixed probe pattern: a pure function of the rig). Empty when
    the cameras share no view at that height."""
    rng = np.random.default_rng(0)
    cam0, T0 = cameras[0], T_cam_site[0]
    uv = rng.uniform(0.1, 0.9, (_N_PROBES, 2)) * [cam0.width_px - 1, cam0.height_px - 1]
    rays_cam = np.concatenate([cam0.normalized_from_pixels(uv), np.ones((_N_PROBES, 1))], axis=1)
    R_site_cam = T0[:3, :3].T
    origin = -R_site_cam @ T0[:3, 3]
    dirs = rays_cam @ R_site_cam.T
    lift = max(0.0, float(np.ptp(board.outline()[:, 1])) / 2 + 0.2 - HOLD_Z_M[0])
    z = rng.uniform(HOLD_Z_M[0] + lift, HOLD_Z_M[1] + lift, _N_PROBES)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (z - origin[2]) / dirs[:, 2]
    ok = np.isfinite(t) & (t > 0)
    pts = origin + t[ok, None] * dirs[ok]
    for cam, T in zip(cameras, T_cam_site):
        pc = pts @ T[:3, :3].T + T[:3, 3]
        front = pc[:, 2] > 0.5
        uvc = np.full((pts.shape[0], 2), -1.0)
        uvc[front] = cam.project(pc[front])
        inside = ((uvc[:, 0] >= 0.1 * cam.width_px) & (uvc[:, 0] <= 0.9 * cam.width_px)
                  & (uvc[:, 1] >= 0.1 * cam.height_px) & (uvc[:, 1] <= 0.9 * cam.height_px))
        pts = pts[front & inside]
    return pts


def rig_centre(T_cam_site: tuple[np.ndarray, ...]) -> np.ndarray:
    """(3,) mean projection centre of the cameras (site, m)."""
    return np.mean([-T[:3, :3].T @ T[:3, 3] for T in T_cam_site], axis=0)


def choose_board(cameras: tuple[CameraModel, ...], T_cam_site: tuple[np.ndarray, ...]) -> BoardSpec:
    """The classic board, with squares resized to the rig's near common view (distance ``near``).

    Enlarged (whole centimetres) where a square would span less than ``SQUARE_SHARE`` of some camera's
    image width at ``near``; shrunk (whole millimetres) where the plate would not fit in ``MAX_PLATE_SHARE``
    of some image's width or height there (steep, low cameras see the board close up).
    """
    pts = common_view_points(cameras, T_cam_site)
    if pts.shape[0] == 0:
        return CLASSIC
    near = float(np.quantile(np.linalg.norm(pts - rig_centre(T_cam_site), axis=1), NEAR_QUANTILE))
    need = max(SQUARE_SHARE * near * c.width_px / c.fx for c in cameras)
    squares_w, squares_h = CLASSIC.cols + 3, CLASSIC.rows + 3  # printed plate incl. its margin, in squares
    cap = min(MAX_PLATE_SHARE * near * min(c.width_px / squares_w, c.height_px / squares_h) / c.fx
              for c in cameras)
    if need > CLASSIC.square_m:
        square = np.ceil(need * 100 - 1e-9) / 100
    elif cap < CLASSIC.square_m:
        square = max(0.005, np.floor(cap * 1000) / 1000)
    else:
        square = CLASSIC.square_m
    return BoardSpec(CLASSIC.cols, CLASSIC.rows, float(square))


def stereo_poses(cameras: tuple[CameraModel, ...], T_cam_site: tuple[np.ndarray, ...], board: BoardSpec, n: int,
                 rng: np.random.Generator, scene: world.StaticWorld | None = None) -> list[np.ndarray]:
    """``n`` board poses ``T_site_board`` held up in the near part of the common view (distances up to
    1.6 x its near edge), facing the rig's middle with ±18° of tilt, each whole inside every image (8 px
    margin) and, with ``scene``, hidden by no static object. Raises InputError when that fails."""
    pts = common_view_points(cameras, T_cam_site, board)
    centre = rig_centre(T_cam_site)
    if pts.shape[0] == 0:
        raise InputError("the cameras share no view at hand height (0.9-1.9 m): no stereo calibration pairs are "
                         "possible; turn the cameras towards each other or lower their pitch")
    dist = np.linalg.norm(pts - centre, axis=1)
    near = np.quantile(dist, NEAR_QUANTILE)
    pool = pts[dist <= 1.6 * near] if np.count_nonzero(dist <= 1.6 * near) >= 20 else pts
    poses: list[np.ndarray] = []
    tries = 0
    while len(poses) < n:
        tries += 1
        if tries > 400 * n:
            raise InputError(f"could not place a {board.spec} board {n} times where every camera sees it whole")
        pos = pool[rng.integers(pool.shape[0])]
        look = (centre - pos) / np.linalg.norm(centre - pos)
        zb = -look  # board z axis points away from the cameras; x roughly horizontal, y down
        xb = np.cross([0.0, 0.0, 1.0], zb)
        xb /= np.linalg.norm(xb)
        yb = np.cross(zb, xb)
        R = np.stack([xb, yb, zb], axis=1) @ R_from_euler(*np.radians(rng.uniform(-18, 18, 3) * [1, 1, 0.5]))
        T = matrix_from_rotation_translation(R, pos - R @ board.centre)
        if all(fits(c, Tc @ T, board, 8.0) for c, Tc in zip(cameras, T_cam_site)) and (
                scene is None or _unhidden(scene, T_cam_site, T, board)):
            poses.append(T)
    return poses


def _unhidden(scene: world.StaticWorld, T_cam_site: tuple[np.ndarray, ...], T_site_board: np.ndarray,
              board: BoardSpec) -> bool:
    """True when no static object lies between any camera and the plate's corners and centre."""
    pts = np.concatenate([board.outline(), board.centre[None]]) @ T_site_board[:3, :3].T + T_site_board[:3, 3]
    for T in T_cam_site:
        c = -T[:3, :3].T @ T[:3, 3]
        d = pts - c
        dist = np.linalg.norm(d, axis=1)
        t_hit, _, _ = world.intersect_static(scene, c, d / dist[:, None])
        if np.any(t_hit < dist - 1e-3):
            return False
    return True


def plan_board(cameras: tuple[CameraModel, ...], T_cam_site: tuple[np.ndarray, ...], n: int,
               rng: np.random.Generator, scene: world.StaticWorld | None = None) -> tuple[BoardSpec, list[np.ndarray]]:
    """(board, ``n`` stereo poses ``T_site_board``): ``choose_board``, its squares shrunk by a quarter (up to
    ``SHRINK_TRIES`` times) while the common view is too narrow to hold the plate whole in every camera."""
    board = choose_board(cameras, T_cam_site)
    for attempt in range(SHRINK_TRIES + 1):
        try:
            return board, stereo_poses(cameras, T_cam_site, board, n, rng, scene)
        except InputError:
            if attempt == SHRINK_TRIES or common_view_points(cameras, T_cam_site, board).shape[0] == 0:
                raise
            board = BoardSpec(board.cols, board.rows, max(0.005, float(np.floor(board.square_m * 750) / 1000)))
    raise AssertionError("unreachable")
