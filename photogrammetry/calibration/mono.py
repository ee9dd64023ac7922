"""Single-camera calibration: OpenCV's Brown model (or rational / thin-prism) with σ per parameter.

``calibrate_camera`` detects the board in every view, runs ``cv2.calibrateCameraExtended``, drops outlier
views one at a time (logging why), and returns a ``Calibration`` whose ``provenance`` holds everything needed
to redo the fit from the file alone (flags, image size, corner ids and pixels per view, board spec).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from photogrammetry.calibration.boards import BoardSpec, parse_board
from photogrammetry.calibration.detect import DETECTORS, Detection, detect_board
from photogrammetry.camera import DISTORTION_NAMES, Calibration, CameraModel
from photogrammetry.errors import InputError, OptimizationError

log = logging.getLogger(__name__)

MODELS = {  # model name -> (flags, number of distortion coefficients)
    "standard": (0, 5),
    "fix_k3": (cv2.CALIB_FIX_K3, 5),
    "rational": (cv2.CALIB_RATIONAL_MODEL, 8),
    "thin_prism": (cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL, 12),
}
MIN_VIEWS = 3
FEW_VIEWS_WARNING = 6
COVERAGE_GRID = (8, 6)  # cells across, down
POOR_COVERAGE = 0.5  # fraction of cells with at least one corner below which we warn
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
_STD_ORDER = ("fx", "fy", "cx", "cy") + DISTORTION_NAMES[:14]


@dataclass(frozen=True)
class CalibrationOptions:
    """How to calibrate one camera.

    Attributes:
        model: ``"standard"`` (k1 k2 p1 p2 k3), ``"fix_k3"``, ``"rational"`` (8) or ``"thin_prism"`` (12).
        fix_aspect: hold fy/fx at its initial value (1, or the guess's ratio).
        fix_principal_point: hold (cx, cy) at the image centre.
        zero_tangent: hold p1 = p2 = 0.
        detector: chessboard detector, see ``detect.DETECTORS``.
        subpix_half_window: ``cornerSubPix`` half window (px) for the classic detector; None = from the
            corner spacing (at most 5, an 11x11 window). OpenCV's calibration sample uses 11 (23x23).
        reject_outliers: drop views whose RMS exceeds ``outlier_factor`` x the median view RMS and
            ``outlier_min_px`` (one at a time, worst first, while more than ``min_views`` remain).
        require_board_everywhere: an image without the board is an error (else it is skipped and logged).
        min_views: fewest usable views accepted.
        pixel_pitch_mm / sensor_width_mm: sensor geometry for photogrammetric units (either one).
    """

    model: str = "standard"
    fix_aspect: bool = False
    fix_principal_point: bool = False
    zero_tangent: bool = False
    detector: str = "auto"
    subpix_half_window: int | None = None
    reject_outliers: bool = True
    outlier_factor: float = 3.0
    outlier_min_px: float = 0.5
    require_board_everywhere: bool = True
    min_views: int = MIN_VIEWS
    pixel_pitch_mm: float | None = None
    sensor_width_mm: float | None = None

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise InputError(f"calibration model {self.model!r} unknown; expected one of {sorted(MODELS)}")
        if self.detector not in DETECTORS:
            raise InputError(f"detector {self.detector!r} unknown; expected one of {DETECTORS}")
        if self.min_views < MIN_VIEWS:
            raise InputError(f"min_views must be >= {MIN_VIEWS}, got {self.min_views}")

    @property
    def flags(self) -> int:
        flags = MODELS[self.model][0]
        if self.fix_aspect:
            flags |= cv2.CALIB_FIX_ASPECT_RATIO
        if self.fix_principal_point:
            flags |= cv2.CALIB_FIX_PRINCIPAL_POINT
        if self.zero_tangent:
            flags |= cv2.CALIB_ZERO_TANGENT_DIST
        return flags

    def pitch_mm(self, width_px: int) -> float | None:
        if self.pixel_pitch_mm is not None:
            return float(self.pixel_pitch_mm)
        if self.sensor_width_mm is not None:
            return float(self.sensor_width_mm) / width_px
        return None


def flag_names(flags: int) -> list[str]:
    """Names of the ``cv2.CALIB_*`` bits set in ``flags`` (for reports)."""
    names = ("FIX_ASPECT_RATIO", "FIX_PRINCIPAL_POINT", "ZERO_TANGENT_DIST", "FIX_K3", "RATIONAL_MODEL",
             "THIN_PRISM_MODEL", "FIX_INTRINSIC", "USE_INTRINSIC_GUESS", "SAME_FOCAL_LENGTH", "FIX_K4", "FIX_K5")
    return [n for n in names if flags & getattr(cv2, f"CALIB_{n}")]


def board_hint(board: BoardSpec) -> str:
    """A short reminder of what the board's numbers count."""
    if board.kind == "chessboard":
        return (f"{board.cols}x{board.rows} counts INNER corners (a board of {board.cols + 1}x{board.rows + 1} "
                "squares); check the board spec (--board, or [board] spec in a project) or remove the image")
    if board.kind == "charuco":
        return f"{board.cols}x{board.rows} counts squares; check the dictionary {board.dictionary} and the board spec"
    return f"{board.cols}x{board.rows} counts circles per row x rows; check the board spec"


def detect_views(images: Sequence[tuple[str, np.ndarray]], board: BoardSpec, options: CalibrationOptions,
                 ) -> tuple[tuple[int, int], list[tuple[str, Detection]], list[tuple[str, str]]]:
    """Check image sizes and detect the board in every view.

    Returns ((width, height), [(name, Detection)], [(name, reason)] for views without the board).
    Raises InputError on no images, mixed sizes, a board missing in every image, or (strict) in one image.
    """
    if not images:
        raise InputError("no calibration images given; pass an image glob or a video")
    first = images[0][0]
    h0, w0 = np.asarray(images[0][1]).shape[:2]
    size = (int(w0), int(h0))
    found: list[tuple[str, Detection]] = []
    missing: list[tuple[str, str]] = []
    for name, image in images:
        h, w = np.asarray(image).shape[:2]
        if (w, h) != size:
            raise InputError(f"{name}: image is {w}x{h} but {first} is {size[0]}x{size[1]}; "
                             "calibrate each camera from images of one size")
        detection = detect_board(image, board, options.detector, options.subpix_half_window)
        if detection is None:
            missing.append((name, f"board {board.spec} not found"))
        else:
            found.append((name, detection))
    if not found:
        raise InputError(f"{images[0][0]}: board {board.spec} not found in any of the {len(images)} images; "
                         f"{board_hint(board)}")
    if missing and options.require_board_everywhere:
        raise InputError(f"{missing[0][0]}: board {board.spec} not found ({len(missing)} of {len(images)} "
                         f"images); {board_hint(board)}, or allow skipping (--skip-missing, or [board] "
                         "skip_missing = true)")
    for name, reason in missing:
        log.warning("%s: %s; view skipped", name, reason)
    if len(found) < options.min_views:
        raise InputError(f"{found[0][0]}: only {len(found)} usable view(s) of board {board.spec}, need at least "
                         f"{options.min_views}; add images showing the whole board")
    return size, found, missing


def calibrate_camera(images: Sequence[tuple[str, np.ndarray]], board: BoardSpec | str,
                     options: CalibrationOptions | None = None, name: str = "camera") -> Calibration:
    """Calibrate one camera from ``(view name, image)`` pairs showing ``board``.

    Returns a Calibration with σ per parameter, per-view RMS, rejected views with reasons and provenance.
    Raises InputError for unusable input (see ``detect_views``), OptimizationError when OpenCV fails.
    """
    board = parse_board(board)
    options = options or CalibrationOptions()
    size, found, missing = detect_views(images, board, options)
    return calibrate_from_detections(found, board, size, options, name, rejected=missing)


def calibrate_from_detections(found: Sequence[tuple[str, Detection]], board: BoardSpec, size: tuple[int, int],
                              options: CalibrationOptions, name: str = "camera",
                              rejected: Sequence[tuple[str, str]] = ()) -> Calibration:
    """The fit itself, on detections already made (``size`` = (width, height) px)."""
    views = list(found)
    rejected = list(rejected)
    while True:
        fit = _fit(views, size, options)
        per_view = fit["per_view_rms_px"]
        median = float(np.median(per_view))
        worst = int(np.argmax(per_view))
        limit = max(options.outlier_factor * median, options.outlier_min_px)
        if not options.reject_outliers or per_view[worst] <= limit or len(views) <= options.min_views:
            break
        reason = f"outlier: view RMS {per_view[worst]:.3f} px > {limit:.3f} px ({options.outlier_factor:g} x median)"
        log.warning("%s: %s; view rejected", views[worst][0], reason)
        rejected.append((views[worst][0], reason))
        del views[worst]
    coverage = coverage_map([d.image_points_px for _, d in views], size)
    warnings = _warnings(len(views), coverage)
    for text in warnings:
        log.warning("%s: %s", name, text)
    camera = CameraModel(name, size[0], size[1], fit["K"], fit["dist"])
    provenance = {
        "software": f"opencv {cv2.__version__}",
        "flags": int(options.flags),
        "flag_names": flag_names(options.flags),
        "options": asdict(options),
        "image_size_px": [int(size[0]), int(size[1])],
        "board_object_points_m": board.object_points().tolist(),
        "views": [
            {"name": view_name, "method": d.method, "ids": d.ids.tolist(),
             "image_points_px": d.image_points_px.tolist(), "rvec": rvec.tolist(), "tvec_m": tvec.tolist(),
             "rms_px": rms}
            for (view_name, d), rvec, tvec, rms in zip(views, fit["rvecs"], fit["tvecs"], per_view)
        ],
        "coverage": {"grid": list(COVERAGE_GRID), "fraction": coverage_fraction(coverage),
                     "counts": coverage.tolist()},
        "warnings": warnings,
    }
    return Calibration(
        camera=camera, std=fit["std"], rms_px=fit["rms_px"], per_view_rms_px=tuple(per_view),
        views=tuple(v for v, _ in views), board=board.spec, rejected_views=tuple(rejected),
        pixel_pitch_mm=options.pitch_mm(size[0]), provenance=provenance,
    )


def refit_from_provenance(calibration: Calibration) -> Calibration:
    """Redo a calibration from the corners stored in its provenance (same flags, same views)."""
    prov = calibration.provenance
    try:
        board = parse_board(calibration.board)
        obj = np.asarray(prov["board_object_points_m"], dtype=np.float64)
        found = [
            (v["name"], Detection(np.asarray(v["ids"], dtype=np.int64), obj[np.asarray(v["ids"], dtype=np.int64)],
                                  np.asarray(v["image_points_px"], dtype=np.float64), v["method"]))
            for v in prov["views"]
        ]
        options = CalibrationOptions(**{**prov["options"], "reject_outliers": False})
        size = (int(prov["image_size_px"][0]), int(prov["image_size_px"][1]))
    except (KeyError, TypeError, IndexError) as exc:
        raise InputError(f"calibration {calibration.camera.name!r}: provenance lacks the corners to refit "
                         f"({exc})") from exc
    return calibrate_from_detections(found, board, size, options, calibration.camera.name,
                                     rejected=calibration.rejected_views)


def intrinsic_covariance(calibration: Calibration) -> tuple[tuple[str, ...], np.ndarray]:
    """Full covariance of the free intrinsics (names as in ``Calibration.std``) from the stored corners.

    Rebuilds the Gauss-Newton normal matrix of the fit (board poses + intrinsics) at the stored solution,
    eliminates the poses (Schur complement) and scales by the residual variance. Parameters held fixed
    are left out; with a fixed aspect ratio fx and fy move together (their covariance is then rank one).
    Falls back to ``diag(std²)`` when the provenance holds no corners (e.g. an imported file).
    """
    cam = calibration.camera
    names = ("fx", "fy", "cx", "cy", *DISTORTION_NAMES[: cam.dist.size])
    prov = calibration.provenance
    views = prov.get("views") or []
    if not views or "rvec" not in views[0] or "board_object_points_m" not in prov:
        return names, np.diag([calibration.std.get(n, 0.0) ** 2 for n in names])
    flags = int(prov.get("flags", 0))
    obj_all = np.asarray(prov["board_object_points_m"], dtype=np.float64)
    fixed = _fixed_names(flags, cam.dist.size)
    free = [i for i, n in enumerate(names) if n not in fixed]
    tie = bool(flags & cv2.CALIB_FIX_ASPECT_RATIO)
    cols = [i for i in free if not (tie and names[i] == "fy")]
    n_v, n_i = len(views), len(cols)
    blocks, res = [], []
    for k, view in enumerate(views):
        ids = np.asarray(view["ids"], dtype=np.int64)
        uv, J = cv2.projectPoints(obj_all[ids], np.asarray(view["rvec"]), np.asarray(view["tvec_m"]), cam.K, cam.dist)
        J = np.asarray(J)
        J_int = J[:, [6 + i for i in cols]]
        if tie:  # d/dfx with fy = a fx
            J_int[:, cols.index(0)] += J[:, 7] * cam.fy / cam.fx
        row = np.zeros((J.shape[0], 6 * n_v + n_i))
        row[:, 6 * k : 6 * k + 6] = J[:, :6]
        row[:, 6 * n_v :] = J_int
        blocks.append(row)
        res.append((uv.reshape(-1, 2) - np.asarray(view["image_points_px"])).ravel())
    J_all, r = np.vstack(blocks), np.concatenate(res)
    s2 = float(r @ r) / max(r.size - J_all.shape[1], 1)
    try:
        cov_all = s2 * np.linalg.inv(J_all.T @ J_all)
    except np.linalg.LinAlgError as exc:
        raise OptimizationError(f"camera {cam.name!r}: singular normal matrix when recomputing σ") from exc
    cov_free = cov_all[6 * n_v :, 6 * n_v :]
    # expand to all names: fixed parameters 0, a tied fy = a fx
    T = np.zeros((len(names), n_i))
    for j, i in enumerate(cols):
        T[i, j] = 1.0
    if tie:
        T[1, cols.index(0)] = cam.fy / cam.fx
    return names, T @ cov_free @ T.T


def _fixed_names(flags: int, n_dist: int) -> set[str]:
    fixed = set()
    if flags & cv2.CALIB_FIX_PRINCIPAL_POINT:
        fixed |= {"cx", "cy"}
    if flags & cv2.CALIB_ZERO_TANGENT_DIST:
        fixed |= {"p1", "p2"}
    for bit, name in ((cv2.CALIB_FIX_K1, "k1"), (cv2.CALIB_FIX_K2, "k2"), (cv2.CALIB_FIX_K3, "k3"),
                      (cv2.CALIB_FIX_K4, "k4"), (cv2.CALIB_FIX_K5, "k5"), (cv2.CALIB_FIX_K6, "k6")):
        if flags & bit:
            fixed.add(name)
    if n_dist >= 12 and flags & cv2.CALIB_FIX_S1_S2_S3_S4:
        fixed |= {"s1", "s2", "s3", "s4"}
    return fixed


def _fit(views: list[tuple[str, Detection]], size: tuple[int, int], options: CalibrationOptions) -> dict:
    obj = [d.object_points_m.astype(np.float32).reshape(-1, 1, 3) for _, d in views]
    img = [d.image_points_px.astype(np.float32).reshape(-1, 1, 2) for _, d in views]
    n_dist = MODELS[options.model][1]
    K0 = np.array([[1.0, 0, (size[0] - 1) / 2], [0, 1.0, (size[1] - 1) / 2], [0, 0, 1]])
    flags = options.flags
    try:
        rms, K, dist, rvecs, tvecs, std_int, _, per_view = cv2.calibrateCameraExtended(
            obj, img, size, K0, np.zeros(n_dist), flags=flags, criteria=_CRITERIA)
    except cv2.error as exc:
        raise OptimizationError(f"cv2.calibrateCameraExtended failed on {len(views)} views: "
                                f"{str(exc).strip().splitlines()[-1]}") from exc
    dist = np.asarray(dist, dtype=np.float64).ravel()[:n_dist]
    std_int = np.nan_to_num(np.asarray(std_int, dtype=np.float64).ravel(), nan=0.0)
    std = {key: float(std_int[i]) for i, key in enumerate(_STD_ORDER[: 4 + n_dist]) if i < std_int.size}
    if options.fix_aspect:  # OpenCV frees one focal length and ties the other to it
        sigma_f = max(std["fx"] * K[1, 1] / K[0, 0], std["fy"])
        std["fx"], std["fy"] = sigma_f * K[0, 0] / K[1, 1], sigma_f
    if not np.all(np.isfinite(K)) or not np.all(np.isfinite(dist)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise OptimizationError(f"calibration diverged on {len(views)} views (K = {K.tolist()})")
    return {"rms_px": float(rms), "K": K, "dist": dist, "std": std,
            "rvecs": [np.ravel(r).astype(float) for r in rvecs], "tvecs": [np.ravel(t).astype(float) for t in tvecs],
            "per_view_rms_px": [float(x) for x in np.ravel(per_view)]}


def coverage_map(image_points: Sequence[np.ndarray], size: tuple[int, int],
                 grid: tuple[int, int] = COVERAGE_GRID) -> np.ndarray:
    """(rows, cols) counts of corners per image cell; ``size`` = (width, height) px."""
    counts = np.zeros((grid[1], grid[0]), dtype=np.int64)
    for pts in image_points:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        col = np.clip((pts[:, 0] / size[0] * grid[0]).astype(int), 0, grid[0] - 1)
        row = np.clip((pts[:, 1] / size[1] * grid[1]).astype(int), 0, grid[1] - 1)
        np.add.at(counts, (row, col), 1)
    return counts


def coverage_fraction(counts: np.ndarray) -> float:
    """Fraction of coverage cells holding at least one corner."""
    return float(np.count_nonzero(counts) / counts.size)


def _warnings(n_views: int, coverage: np.ndarray) -> list[str]:
    out = []
    if n_views < FEW_VIEWS_WARNING:
        out.append(f"only {n_views} views used (fewer than {FEW_VIEWS_WARNING}); σ and distortion are weakly "
                   "determined, add views at varied tilts")
    fraction = coverage_fraction(coverage)
    if fraction < POOR_COVERAGE:
        out.append(f"poor coverage: corners fall in {fraction:.0%} of the image cells; move the board into the "
                   "corners and edges, where distortion is largest")
    return out
