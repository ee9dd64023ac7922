"""Stereo calibration: the rigid transform between two calibrated cameras, its σ and epipolar error.

``calibrate_stereo`` detects the board in synchronized pairs and runs ``cv2.stereoCalibrateExtended`` with the
intrinsics held fixed by default. σ of the extrinsics comes from the Gauss-Newton normal matrix of the same
problem (board poses + relative pose), with the intrinsics' own σ propagated into it (consider covariance):
``Σ = s² H_ee⁻¹ + A Σ_int Aᵀ`` with ``A = -H_ee⁻¹ H_ei`` (the first term at least the sandwich estimate).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np

from photogrammetry.calibration.boards import BoardSpec, parse_board
from photogrammetry.calibration.detect import DETECTORS, Detection, detect_board
from photogrammetry.calibration.mono import board_hint, intrinsic_covariance
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.errors import InputError, OptimizationError

log = logging.getLogger(__name__)

FEW_PAIRS_WARNING = 5
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
EXTRINSIC_NAMES = ("rx", "ry", "rz", "tx", "ty", "tz")


@dataclass(frozen=True)
class StereoOptions:
    """How to calibrate the pair.

    Attributes:
        fix_intrinsics: hold both cameras' intrinsics (default); else refine them from the pairs too.
        detector, subpix_half_window: as in ``CalibrationOptions``.
        require_board_everywhere: a pair where either image lacks the board is an error (else skipped).
    """

    fix_intrinsics: bool = True
    detector: str = "auto"
    subpix_half_window: int | None = None
    require_board_everywhere: bool = True

    def __post_init__(self) -> None:
        if self.detector not in DETECTORS:
            raise InputError(f"detector {self.detector!r} unknown; expected one of {DETECTORS}")


@dataclass(frozen=True)
class Rectification:
    """``cv2.stereoRectify`` output: R1, R2 (3, 3), P1, P2 (3, 4), Q (4, 4), valid ROIs (x, y, w, h) px."""

    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    roi_left: tuple[int, int, int, int]
    roi_right: tuple[int, int, int, int]
    alpha: float


def detect_pairs(pairs: Sequence[tuple[str, np.ndarray, np.ndarray]], board: BoardSpec, left: Calibration,
                 right: Calibration, options: StereoOptions) -> list[tuple[str, Detection, Detection]]:
    """Detect the board in both images of every pair and keep the points seen in both.

    Raises InputError on image sizes that differ from the calibrations, a missing board (strict), or no
    usable pair.
    """
    if not pairs:
        raise InputError("no stereo pairs given; pass --stereo-left and --stereo-right globs")
    out = []
    for name, img_l, img_r in pairs:
        for img, cal in ((img_l, left), (img_r, right)):
            h, w = np.asarray(img).shape[:2]
            if (w, h) != cal.camera.size:
                raise InputError(f"{name}: {cal.camera.name} image is {w}x{h} but its calibration is "
                                 f"{cal.camera.width_px}x{cal.camera.height_px}; use images from the same camera mode")
        det_l = detect_board(img_l, board, options.detector, options.subpix_half_window)
        det_r = detect_board(img_r, board, options.detector, options.subpix_half_window)
        if det_l is None or det_r is None:
            side = "left" if det_l is None else "right"
            if options.require_board_everywhere:
                raise InputError(f"{name}: board {board.spec} not found in the {side} image; {board_hint(board)}, "
                                 "or allow skipping (--skip-missing, or [board] skip_missing = true)")
            log.warning("%s: board not found in the %s image; pair skipped", name, side)
            continue
        common, il, ir = np.intersect1d(det_l.ids, det_r.ids, return_indices=True)
        if common.size < 4:
            log.warning("%s: only %d board points seen in both images; pair skipped", name, common.size)
            continue
        out.append((name, _subset(det_l, il), _subset(det_r, ir)))
    if not out:
        raise InputError(f"{pairs[0][0]}: no pair shows the board {board.spec} in both images; {board_hint(board)}")
    if is_point_symmetric(board):
        out = resolve_symmetric_order(out, left, right)
    if len(out) < FEW_PAIRS_WARNING:
        log.warning("only %d stereo pairs used (fewer than %d); the baseline is weakly determined", len(out),
                    FEW_PAIRS_WARNING)
    return out


def is_point_symmetric(board: BoardSpec) -> bool:
    """True when a detector may number the board's points from either end (a 180-degree ambiguity).

    Chessboards with COLS+ROWS even (e.g. 13x9: the two end squares share a colour) and symmetric circle
    grids; the two cameras of a pair may then disagree, which ``resolve_symmetric_order`` repairs.
    """
    return (board.kind == "chessboard" and (board.cols + board.rows) % 2 == 0) or board.kind == "circles"


def resolve_symmetric_order(found: list[tuple[str, Detection, Detection]], left: Calibration, right: Calibration,
                            max_disagreement_deg: float = 10.0) -> list[tuple[str, Detection, Detection]]:
    """Reverse the right image's point order where that makes the pair agree with the others.

    For every pair the relative rotation right-from-left is computed from single-image poses (PnP with the
    known intrinsics) with the right points as detected and reversed; the rotation that most pairs share
    (within ``max_disagreement_deg``) is the reference and each pair keeps the order closest to it.
    """
    options = []
    for _, dl, dr in found:
        R_l = _pnp_rotation(left, dl)
        flipped = Detection(dr.ids, dr.object_points_m, dr.image_points_px[::-1].copy(), dr.method)
        options.append([(cand, _pnp_rotation(right, cand) @ R_l.T) for cand in (dr, flipped)])
    limit = np.radians(max_disagreement_deg)
    candidates = [R for pair in options for _, R in pair]
    support = [sum(min(_angle(R, Rp) for _, Rp in pair) < limit for pair in options) for R in candidates]
    reference = candidates[int(np.argmax(support))]
    out = []
    for (name, dl, dr), pair in zip(found, options):
        best = min(pair, key=lambda option: _angle(option[1], reference))[0]
        if best is not dr:
            log.info("%s: right-image point order reversed to match the left (symmetric board)", name)
        out.append((name, dl, best))
    return out


def _pnp_rotation(cal: Calibration, det: Detection) -> np.ndarray:
    ok, rvec, tvec = cv2.solvePnP(det.object_points_m, det.image_points_px, cal.camera.K, cal.camera.dist,
                                  flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise OptimizationError("solvePnP failed on a stereo calibration view")
    rvec, _ = cv2.solvePnPRefineLM(det.object_points_m, det.image_points_px, cal.camera.K, cal.camera.dist, rvec,
                                   tvec)
    return cv2.Rodrigues(rvec)[0]


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.linalg.norm(cv2.Rodrigues(Ra @ Rb.T)[0]))


def calibrate_stereo(left: Calibration, right: Calibration, pairs: Sequence[tuple[str, np.ndarray, np.ndarray]],
                     board: BoardSpec | str, options: StereoOptions | None = None) -> StereoCalibration:
    """Relative orientation of ``right`` with respect to ``left`` from ``(name, left image, right image)`` pairs.

    Returns a StereoCalibration (R, t in metres, RMS, RMS epipolar error, σ of rx ry rz [rad] tx ty tz [m]).
    The per-pair corners and residuals go into each camera's ``provenance["stereo"]``.
    """
    board = parse_board(board)
    options = options or StereoOptions()
    found = detect_pairs(pairs, board, left, right, options)
    return stereo_from_detections(left, right, found, options)


def stereo_from_detections(left: Calibration, right: Calibration,
                           found: Sequence[tuple[str, Detection, Detection]],
                           options: StereoOptions) -> StereoCalibration:
    """The stereo fit on detections already made."""
    obj = [d.object_points_m.astype(np.float32).reshape(-1, 1, 3) for _, d, _ in found]
    img_l = [d.image_points_px.astype(np.float32).reshape(-1, 1, 2) for _, d, _ in found]
    img_r = [d.image_points_px.astype(np.float32).reshape(-1, 1, 2) for _, _, d in found]
    flags = cv2.CALIB_FIX_INTRINSIC if options.fix_intrinsics else cv2.CALIB_USE_INTRINSIC_GUESS
    n_dist = max(left.camera.dist.size, right.camera.dist.size)
    if not options.fix_intrinsics and n_dist > 5:
        flags |= cv2.CALIB_RATIONAL_MODEL | (cv2.CALIB_THIN_PRISM_MODEL if n_dist >= 12 else 0)
    K1, D1 = left.camera.K.copy(), left.camera.dist.copy()
    K2, D2 = right.camera.K.copy(), right.camera.dist.copy()
    try:
        rms, K1, D1, K2, D2, R, T, _, F, rvecs, tvecs, per_view = cv2.stereoCalibrateExtended(
            obj, img_l, img_r, K1, D1, K2, D2, left.camera.size, np.eye(3), np.zeros((3, 1)),
            flags=flags, criteria=_CRITERIA)
    except cv2.error as exc:
        raise OptimizationError(f"cv2.stereoCalibrate failed on {len(found)} pairs: "
                                f"{str(exc).strip().splitlines()[-1]}") from exc
    if not options.fix_intrinsics:
        left, right = _refined(left, K1, D1), _refined(right, K2, D2)
    R = np.asarray(R, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64).ravel()
    rvecs = [np.ravel(r).astype(float) for r in rvecs]
    tvecs = [np.ravel(t).astype(float) for t in tvecs]
    per_view = np.asarray(per_view, dtype=np.float64).reshape(-1, 2)
    distances = epipolar_distances(left, right, F, [d for _, d, _ in found], [d for _, _, d in found])
    std = extrinsic_std(left, right, R, T, found, rvecs, tvecs)
    names = tuple(n for n, _, _ in found)
    left = _with_stereo_provenance(left, found, 1, per_view[:, 0], distances, rms)
    right = _with_stereo_provenance(right, found, 2, per_view[:, 1], distances, rms)
    return StereoCalibration(left=left, right=right, R_right_left=_orthonormal(R), t_right_left_m=T, rms_px=rms,
                             epipolar_error_px=float(np.sqrt(np.mean(np.square(distances)))), pairs=names, std=std)


def epipolar_distances(left: Calibration, right: Calibration, F: np.ndarray, det_left: Sequence[Detection],
                       det_right: Sequence[Detection]) -> np.ndarray:
    """(2 N,) distances (px) of every undistorted corner to the epipolar line of its partner (both images).

    The mean over both images of a point times two is the "average epipolar error" of OpenCV's
    ``stereo_calib`` sample.
    """
    out = []
    for dl, dr in zip(det_left, det_right):
        ul = _undistort_px(left, dl.image_points_px)
        ur = _undistort_px(right, dr.image_points_px)
        lines_r = cv2.computeCorrespondEpilines(ul.reshape(-1, 1, 2), 1, F).reshape(-1, 3)
        lines_l = cv2.computeCorrespondEpilines(ur.reshape(-1, 1, 2), 2, F).reshape(-1, 3)
        out.append(np.abs(np.sum(lines_r[:, :2] * ur, axis=1) + lines_r[:, 2]))
        out.append(np.abs(np.sum(lines_l[:, :2] * ul, axis=1) + lines_l[:, 2]))
    return np.concatenate(out)


def extrinsic_std(left: Calibration, right: Calibration, R: np.ndarray, T: np.ndarray,
                  found: Sequence[tuple[str, Detection, Detection]], rvecs: Sequence[np.ndarray],
                  tvecs: Sequence[np.ndarray]) -> dict[str, float]:
    """1-σ of the relative pose (rotation vector rx ry rz in rad, translation tx ty tz in m).

    Gauss-Newton on residuals of both cameras with parameters (board pose per pair, relative pose); the
    measurement part is the larger (per parameter) of s² H⁻¹ (s² from the fit) and the point-wise sandwich
    estimate, which stays honest when the noise differs between views; the intrinsics' covariance
    (``intrinsic_covariance``, independent between the cameras) is propagated through the implicit-function
    sensitivity of the extrinsics. With ``fix_intrinsics`` off this is conservative (the pairs also refine
    the intrinsics).
    """
    om = cv2.Rodrigues(_orthonormal(R))[0].ravel()
    n = len(found)
    n_e = 6 * n + 6
    rows_e, rows_i, res = [], [], []
    int_cols_l, cov_l = _intrinsic_columns(left)
    int_cols_r, cov_r = _intrinsic_columns(right)
    n_l = len(int_cols_l)
    n_i = n_l + len(int_cols_r)
    for k, (_, dl, dr) in enumerate(found):
        uv_l, J_l = cv2.projectPoints(dl.object_points_m, rvecs[k], tvecs[k], left.camera.K, left.camera.dist)
        J_l = np.asarray(J_l)
        block = np.zeros((J_l.shape[0], n_e))
        block[:, 6 * k : 6 * k + 6] = J_l[:, :6]
        rows_e.append(block)
        bi = np.zeros((J_l.shape[0], n_i))
        bi[:, :n_l] = J_l[:, int_cols_l]
        rows_i.append(bi)
        res.append((uv_l.reshape(-1, 2) - dl.image_points_px).ravel())
        r3, t3, dr3dr1, dr3dt1, dr3dr2, dr3dt2, dt3dr1, dt3dt1, dt3dr2, dt3dt2 = cv2.composeRT(
            rvecs[k], tvecs[k], om, T)
        uv_r, J_r = cv2.projectPoints(dr.object_points_m, r3, t3, right.camera.K, right.camera.dist)
        J_r = np.asarray(J_r)
        Jr_r, Jr_t = J_r[:, :3], J_r[:, 3:6]
        block = np.zeros((J_r.shape[0], n_e))
        block[:, 6 * k : 6 * k + 3] = Jr_r @ dr3dr1 + Jr_t @ dt3dr1
        block[:, 6 * k + 3 : 6 * k + 6] = Jr_r @ dr3dt1 + Jr_t @ dt3dt1
        block[:, 6 * n : 6 * n + 3] = Jr_r @ dr3dr2 + Jr_t @ dt3dr2
        block[:, 6 * n + 3 :] = Jr_r @ dr3dt2 + Jr_t @ dt3dt2
        rows_e.append(block)
        bi = np.zeros((J_r.shape[0], n_i))
        bi[:, n_l:] = J_r[:, int_cols_r]
        rows_i.append(bi)
        res.append((uv_r.reshape(-1, 2) - dr.image_points_px).ravel())
    J_e, J_i, r = np.vstack(rows_e), np.vstack(rows_i), np.concatenate(res)
    dof = max(r.size - n_e, 1)
    s2 = float(r @ r) / dof
    H_ee = J_e.T @ J_e
    try:
        H_inv = np.linalg.inv(H_ee)
    except np.linalg.LinAlgError as exc:
        raise OptimizationError("stereo normal matrix is singular (board poses degenerate?)") from exc
    # measurement part: the larger of the classical s² H⁻¹ and the heteroscedasticity-robust sandwich
    # H⁻¹ (Σ_points J_pᵀ r_p r_pᵀ J_p) H⁻¹ (far boards and steep views are noisier than the average)
    per_point = (J_e * r[:, None]).reshape(-1, 2, n_e).sum(axis=1)
    sandwich = H_inv @ (per_point.T @ per_point) @ H_inv * (r.size / dof)
    var = np.maximum(s2 * np.diag(H_inv), np.diag(sandwich))
    if n_i:
        A = -H_inv @ (J_e.T @ J_i)
        cov_int = np.zeros((n_i, n_i))
        cov_int[:n_l, :n_l], cov_int[n_l:, n_l:] = cov_l, cov_r
        var = var + np.diag(A @ cov_int @ A.T)
    sigma = np.sqrt(np.clip(var[6 * n :], 0, None))
    return {name: float(s) for name, s in zip(EXTRINSIC_NAMES, sigma)}


def rectify_stereo(stereo: StereoCalibration, alpha: float = 0.0) -> Rectification:
    """``cv2.stereoRectify`` of a calibrated pair (alpha 0 = only valid pixels, 1 = all pixels)."""
    cam_l, cam_r = stereo.left.camera, stereo.right.camera
    R1, R2, P1, P2, Q, roi1, roi2 = cv2.stereoRectify(
        cam_l.K, cam_l.dist, cam_r.K, cam_r.dist, cam_l.size, stereo.R_right_left, stereo.t_right_left_m.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY, alpha=float(alpha))
    return Rectification(np.asarray(R1), np.asarray(R2), np.asarray(P1), np.asarray(P2), np.asarray(Q),
                         tuple(int(x) for x in roi1), tuple(int(x) for x in roi2), float(alpha))


def _intrinsic_columns(cal: Calibration) -> tuple[list[int], np.ndarray]:
    """Columns of projectPoints' Jacobian (fx fy cx cy dist...) of the non-fixed intrinsics, and their covariance."""
    names, cov = intrinsic_covariance(cal)
    keep = [i for i in range(len(names)) if cov[i, i] > 0]
    return [6 + i for i in keep], cov[np.ix_(keep, keep)]


def _undistort_px(cal: Calibration, uv: np.ndarray) -> np.ndarray:
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    K, dist = cal.camera.K, cal.camera.dist
    return cv2.undistortPoints(uv.reshape(-1, 1, 2), K, dist, None, K, None, criteria).reshape(-1, 2)


def _refined(cal: Calibration, K: np.ndarray, dist: np.ndarray) -> Calibration:
    cam = cal.camera
    return replace(cal, camera=CameraModel(cam.name, cam.width_px, cam.height_px, K, np.ravel(dist)[: cam.dist.size]))


def _subset(d: Detection, index: np.ndarray) -> Detection:
    return Detection(d.ids[index], d.object_points_m[index], d.image_points_px[index], d.method)


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def _with_stereo_provenance(cal: Calibration, found: Sequence[tuple[str, Detection, Detection]], side: int,
                            per_pair_rms: np.ndarray, distances: np.ndarray, rms: float) -> Calibration:
    stereo = {
        "rms_px": float(rms),
        "epipolar_mean_px": float(np.mean(distances)),
        "pairs": [
            {"name": name, "method": (dl if side == 1 else dr).method, "ids": (dl if side == 1 else dr).ids.tolist(),
             "image_points_px": (dl if side == 1 else dr).image_points_px.tolist(), "rms_px": float(e)}
            for (name, dl, dr), e in zip(found, per_pair_rms)
        ],
    }
    return replace(cal, provenance={**cal.provenance, "stereo": stereo})
