"""Find a calibration board in one image: chessboard corners, ChArUco corners or circle-grid centres.

Chessboards use ``findChessboardCorners`` + ``cornerSubPix`` and fall back to ``findChessboardCornersSB``
(sector-based) when that fails. Measured on the demo scene's ray-traced views (truth known), cornerSubPix
corners were unbiased (0.05-0.09 px RMS against the true projection in every view) while the sector-based
corners were biased by up to 0.25 px in strongly tilted views, which cost 0.19° of stereo rotation and 10 mm
of a 2 m baseline (0.04° and 1.7 mm with cornerSubPix); on OpenCV's real 9x6 images cornerSubPix also
gave the lower RMS (0.20 vs 0.24 px). The corner order is made canonical (the first inner square is
the dark one) so that the two cameras of a stereo rig number the corners alike. ChArUco uses
``cv2.aruco.CharucoDetector`` and ``board.matchImagePoints`` (partial boards are fine). Circle grids use
``findCirclesGrid`` (with the clustering variant as fallback).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from photogrammetry.calibration.boards import BoardSpec

DETECTORS = ("auto", "sb", "classic")
MIN_CHARUCO_CORNERS = 6
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)


@dataclass(frozen=True)
class Detection:
    """The board as seen in one image.

    Attributes:
        ids: (N,) indices of the detected points into ``board.object_points()``.
        object_points_m: (N, 3) board-frame coordinates of those points (m).
        image_points_px: (N, 2) their pixel positions (distorted, OpenCV pixel convention).
        method: which detector found them (``"sb"``, ``"classic"``, ``"charuco"``, ``"circles"``, ...).
    """

    ids: np.ndarray
    object_points_m: np.ndarray
    image_points_px: np.ndarray
    method: str

    @property
    def n_points(self) -> int:
        return int(self.ids.shape[0])


def to_gray(image: np.ndarray) -> np.ndarray:
    """8-bit single-channel view of an image (BGR, BGRA, gray; 16-bit scaled down)."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        scale = 255.0 / max(float(img.max()), 1.0)
        img = np.clip(img.astype(np.float64) * scale, 0, 255).astype(np.uint8)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim == 3 and img.shape[2] == 1:
        return img[:, :, 0]
    return img


def detect_board(image: np.ndarray, board: BoardSpec, detector: str = "auto",
                 subpix_half_window: int | None = None) -> Detection | None:
    """Detect ``board`` in ``image`` ((H, W) or (H, W, 3) array); None when it is not found.

    ``detector`` (chessboards only): ``"auto"`` = classic, then sector-based, then classic on a 2x upscaled
    image (narrow squares of steeply tilted boards), ``"sb"`` = sector-based
    only, ``"classic"`` = ``findChessboardCorners`` + ``cornerSubPix`` only (OpenCV's calibration sample);
    ``subpix_half_window`` is cornerSubPix's half window (None = a fifth of the corner spacing, 2-8 px).
    """
    gray = to_gray(image)
    if board.kind == "chessboard":
        return _detect_chessboard(gray, board, detector, subpix_half_window)
    if board.kind == "charuco":
        return _detect_charuco(gray, board)
    return _detect_circles(gray, board)


def _detect_chessboard(gray: np.ndarray, board: BoardSpec, detector: str,
                       subpix_half_window: int | None) -> Detection | None:
    corners, method = None, ""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    if detector in ("auto", "classic"):
        ok, found = cv2.findChessboardCorners(gray, board.pattern_size, flags)
        if ok:
            half = subpix_half_window or _subpix_half_window(found.reshape(-1, 2), board.cols)
            refined = cv2.cornerSubPix(gray, found.astype(np.float32), (half, half), (-1, -1), _SUBPIX_CRITERIA)
            corners, method = refined.reshape(-1, 2).astype(np.float64), "classic"
    if corners is None and detector in ("auto", "sb"):
        ok, found = cv2.findChessboardCornersSB(gray, board.pattern_size, cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            corners, method = found.reshape(-1, 2).astype(np.float64), "sb"
    if corners is None and detector == "auto":  # narrow squares (steep tilt): find on a 2x upscaled image
        up = cv2.resize(gray, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
        ok, found = cv2.findChessboardCorners(up, board.pattern_size, flags)
        if ok:
            coarse = ((found.reshape(-1, 2) - 0.5) / 2.0).astype(np.float32)  # pixel centres: x_up = 2 x + 0.5
            half = subpix_half_window or _subpix_half_window(coarse, board.cols)
            refined = cv2.cornerSubPix(gray, coarse.reshape(-1, 1, 2), (half, half), (-1, -1), _SUBPIX_CRITERIA)
            corners, method = refined.reshape(-1, 2).astype(np.float64), "classic-x2"
    if corners is None:
        return None
    corners = _canonical_chessboard_order(gray, corners, board.cols)
    ids = np.arange(board.n_points)
    return Detection(ids, board.object_points(), corners, method)


SUBPIX_SPACING_FRACTION = 0.2  # cornerSubPix half window as a fraction of the corner spacing in the image
SUBPIX_MAX_HALF = 8  # measured against ray-traced truth (docstring); OpenCV's recipe uses 11


def _subpix_half_window(corners: np.ndarray, cols: int) -> int:
    """cornerSubPix's half window from the board's scale in this image: a fifth of the corner spacing (the
    smaller of the median spacings along the rows and down the columns), 2 to 8 px.

    Principle: the window should hold as much of the corner's gradient field as possible without reaching
    into the neighbouring corners' (blur and perspective spread them), which pull the estimate. Measured on
    OpenCV's real 640x480 9x6 sets (spacing 32-46 px, this rule: 6-9 px), mono RMS left / right: fixed 5 px
    (the former cap) 0.196 / 0.207 px, this rule 0.182 / 0.189 px; a quarter of the spacing 0.178 / 0.221 px,
    a fixed 11 px 0.234 px with a view rejected (left). Against the truth of the demo scene's ray-traced views
    (5 seeds, paper-track1, 1024x768), worst principal-point error / worst |error/σ|: former rule 1.02 px /
    3.35, this rule capped at 8 px 0.93 px / 2.84, capped at 11 px (OpenCV's recipe) 1.05 px / 2.88; hence
    the cap of 8 (a 1280x720 board with 40 px squares gets it; #21 found 11 px better than 5 px there by RMS,
    which the truth here does not confirm beyond 8)."""
    grid = corners.reshape(-1, cols, 2)
    along = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))
    down = float(np.median(np.linalg.norm(np.diff(grid, axis=0), axis=2))) if grid.shape[0] > 1 else along
    return int(np.clip(round(SUBPIX_SPACING_FRACTION * min(along, down)), 2, SUBPIX_MAX_HALF))


def _canonical_chessboard_order(gray: np.ndarray, corners: np.ndarray, cols: int) -> np.ndarray:
    """Reverse the order when the inner square next to the first corner is light (180-degree ambiguity).

    For boards whose first and last inner squares differ in colour (COLS+ROWS odd, e.g. 9x6) this makes the
    numbering independent of the detector and of the camera; for symmetric boards it is left unchanged
    (``stereo.resolve_symmetric_order`` makes the two cameras of a pair agree instead).
    """
    rows = corners.shape[0] // cols
    if (cols + rows) % 2 == 0:
        return corners

    def square_value(c0: np.ndarray, c1: np.ndarray, c2: np.ndarray, c3: np.ndarray) -> float:
        centre = (c0 + c1 + c2 + c3) / 4.0
        u = int(np.clip(round(centre[0]), 0, gray.shape[1] - 1))
        v = int(np.clip(round(centre[1]), 0, gray.shape[0] - 1))
        return float(gray[max(v - 1, 0) : v + 2, max(u - 1, 0) : u + 2].mean())

    first = square_value(corners[0], corners[1], corners[cols], corners[cols + 1])
    last = square_value(corners[-1], corners[-2], corners[-1 - cols], corners[-2 - cols])
    return corners[::-1].copy() if first > last else corners


def _detect_charuco(gray: np.ndarray, board: BoardSpec) -> Detection | None:
    cv_board = board.charuco_board()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(cv_board).detectBoard(gray)
    if ids is None or len(ids) < MIN_CHARUCO_CORNERS:
        return None
    obj, img = cv_board.matchImagePoints(corners, ids)
    ids = np.asarray(ids, dtype=np.int64).ravel()
    order = np.argsort(ids)
    return Detection(
        ids[order],
        np.asarray(obj, dtype=np.float64).reshape(-1, 3)[order],
        np.asarray(img, dtype=np.float64).reshape(-1, 2)[order],
        "charuco",
    )


def _detect_circles(gray: np.ndarray, board: BoardSpec) -> Detection | None:
    base = cv2.CALIB_CB_ASYMMETRIC_GRID if board.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    for flags, method in ((base, "circles"), (base | cv2.CALIB_CB_CLUSTERING, "circles-clustering")):
        for img in (gray, 255 - gray):
            ok, centres = cv2.findCirclesGrid(img, board.pattern_size, None, flags)
            if ok:
                ids = np.arange(board.n_points)
                return Detection(ids, board.object_points(), centres.reshape(-1, 2).astype(np.float64), method)
    return None
