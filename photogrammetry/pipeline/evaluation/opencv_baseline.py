"""The baseline a user could assemble from OpenCV alone, with a *perfect* tracker, on a rendered scene.

Steps (the scene folder's ``project.toml`` names the inputs; the first two cameras are the pair):
1. ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix`` on each camera's calibration images (the board of
   ``board.txt``: ``chessboard:COLSxROWS:SQUARE``, inner corners), ``cv2.calibrateCamera`` (default model
   k1 k2 p1 p2 k3). The sub-pixel half-window is OpenCV's usual 11 px, smaller when the board's squares are
   smaller than 2.5× that in the image. A board not found is looked for again in the image upscaled 2× and
   3× (small images), the corners then refined at the original scale.
2. ``cv2.stereoCalibrate`` (intrinsics fixed) on the stereo pairs. A 180°-symmetric board can be detected in
   opposite corner orders in the two images of a pair; when the first→last corner directions of the two
   views disagree the second view's order is reversed.
3. ``cv2.solvePnP`` (SQPNP, then ``solvePnPRefineLM``) of each camera on the control points: ids with
   ``role == control`` in ``gcp/gcp_enu.csv`` (local ENU metres, the truth frame) and their marks in
   ``gcp/gcp_pixels.csv``.
4. ``cv2.undistortPoints`` + ``cv2.triangulatePoints`` (DLT) of the *true* mask centroids (px, distorted) at
   every epoch where the person is wholly inside both images (``coverage.wholly_visible``), pairing each
   first-camera frame with the second camera's frame nearest in time (within half a frame period).

The positions are scored against the true reference point at the first camera's epoch time (ENU m). Two
pose sets are triangulated: ``pnp`` (each camera's own PnP pose, the main result) and ``stereo`` (the first
camera's PnP pose and the stereo calibration's relative pose).
"""

from __future__ import annotations

import csv
import glob
import tomllib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.pipeline.evaluation.coverage import wholly_visible
from photogrammetry.pipeline.evaluation.trajectory_score import TruthPaths

SUBPIX_HALF_WINDOW_PX = 11
DETECT_SCALES = (1, 2, 3)  # a board too small for findChessboardCorners is looked for again upscaled (cubic)


@dataclass(frozen=True)
class BaselineCamera:
    """OpenCV's estimate of one camera: K (3, 3), dist (5,), world→camera rvec/tvec (ENU m), RMS (px)."""

    K: np.ndarray
    dist: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray
    calib_rms_px: float
    pnp_rms_px: float
    n_images: int
    n_control: int

    def projection(self) -> np.ndarray:
        """(3, 4) [R | t] of normalised (undistorted) image coordinates."""
        return np.hstack([cv2.Rodrigues(self.rvec)[0], self.tvec.reshape(3, 1)])


@dataclass(frozen=True)
class BaselineResult:
    """Per triangulated epoch (N): person, first-camera frame and time, position and true point (ENU m);
    ``stereo_enu_m`` from the stereo-calibration pose of the second camera; plus calibration facts."""

    person: np.ndarray
    frame: np.ndarray
    t_s: np.ndarray
    enu_m: np.ndarray
    stereo_enu_m: np.ndarray
    truth_enu_m: np.ndarray
    cameras: dict[str, BaselineCamera]
    stereo_rms_px: float
    stereo_vs_pnp_deg: float

    @property
    def error_m(self) -> np.ndarray:
        return self.enu_m - self.truth_enu_m


def _board(root: Path, project: dict) -> tuple[int, int, float]:
    path = root / "board.txt"
    spec = path.read_text(encoding="utf-8").strip() if path.is_file() else project.get("board", {}).get("spec", "")
    parts = spec.split(":")
    if len(parts) != 3 or parts[0] != "chessboard":
        raise InputError(f"{root}: the OpenCV baseline needs a chessboard board spec, got {spec!r}")
    cols, rows = (int(v) for v in parts[1].lower().split("x"))
    square = parts[2].lower()
    size_m = float(square[:-2]) / 1000 if square.endswith("mm") else float(square.rstrip("m"))
    return cols, rows, size_m


def _corners(path: str, pattern: tuple[int, int]) -> tuple[np.ndarray | None, tuple[int, int]]:
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: not an image")
    size = (img.shape[1], img.shape[0])
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    for scale in DETECT_SCALES:
        big = img if scale == 1 else cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        ok, pts = cv2.findChessboardCorners(big, pattern, flags=flags)
        if ok:
            pts = ((pts + 0.5) / scale - 0.5).astype(np.float32)  # pixel centres at integers at every scale
            break
    else:
        return None, size
    grid = pts.reshape(pattern[1], pattern[0], 2)
    spacing = min(np.linalg.norm(np.diff(grid, axis=0), axis=2).min(),
                  np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
    half = int(np.clip(spacing / 2.5, 2, SUBPIX_HALF_WINDOW_PX))
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    return cv2.cornerSubPix(img, pts, (half, half), (-1, -1), crit), size


def _object_points(cols: int, rows: int, square_m: float) -> np.ndarray:
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    return obj


def _read_csv(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


def _pnp(K, dist, obj: np.ndarray, img: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    if len(obj) < 4:
        raise InputError(f"solvePnP needs >= 4 control points with marks, got {len(obj)}")
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise InputError("solvePnP failed on the control points")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj = cv2.projectPoints(obj, rvec, tvec, K, dist)[0].reshape(-1, 2)
    return rvec.reshape(3), tvec.reshape(3), float(np.sqrt(np.mean(np.sum((proj - img) ** 2, axis=1))))


def _triangulate(a: BaselineCamera, b: BaselineCamera, Pb: np.ndarray, uv_a: np.ndarray, uv_b: np.ndarray):
    na = cv2.undistortPoints(uv_a.reshape(-1, 1, 2), a.K, a.dist).reshape(-1, 2)
    nb = cv2.undistortPoints(uv_b.reshape(-1, 1, 2), b.K, b.dist).reshape(-1, 2)
    X = cv2.triangulatePoints(a.projection(), Pb, na.T, nb.T)
    return (X[:3] / X[3]).T


def opencv_baseline(scene_root: Path | str, masks: dict[str, np.ndarray], fps: float,
                    paths: TruthPaths) -> BaselineResult:
    """Run the OpenCV-only chain of the module docstring on a scene folder; InputError when it cannot."""
    root = Path(scene_root)
    project = tomllib.loads((root / "project.toml").read_text(encoding="utf-8"))
    names = list(project["cameras"])[:2]
    if len(names) < 2:
        raise InputError(f"{root}: the OpenCV baseline needs two cameras")
    cols, rows, square = _board(root, project)
    obj = _object_points(cols, rows, square)

    enu = {r["id"]: np.array([float(r["e"]), float(r["n"]), float(r["u"])])
           for r in _read_csv(root / "gcp" / "gcp_enu.csv") if r.get("role", "control") == "control"}
    marks = _read_csv(root / "gcp" / "gcp_pixels.csv")
    cams: dict[str, BaselineCamera] = {}
    for name in names:
        files = sorted(glob.glob(str(root / project["cameras"][name]["calibration"])))
        found = [_corners(f, (cols, rows)) for f in files]
        pts = [p for p, _ in found if p is not None]
        if len(pts) < 3:
            raise InputError(f"{root}: camera {name}: the chessboard was found in {len(pts)} images (< 3)")
        size = found[0][1]
        rms, K, dist, _, _ = cv2.calibrateCamera([obj] * len(pts), pts, size, None, None)
        mine = [m for m in marks if m["camera"] == name and m["id"] in enu]
        o = np.array([enu[m["id"]] for m in mine], np.float64).reshape(-1, 3)
        i = np.array([[float(m["u"]), float(m["v"])] for m in mine], np.float64).reshape(-1, 2)
        rvec, tvec, pnp_rms = _pnp(K, dist, o, i)
        cams[name] = BaselineCamera(K, dist.reshape(-1), rvec, tvec, float(rms), pnp_rms, len(pts), len(o))

    a, b = (cams[n] for n in names)
    left = sorted(glob.glob(str(root / project["stereo"]["pairs_left"])))
    right = sorted(glob.glob(str(root / project["stereo"]["pairs_right"])))
    pl, pr = [], []
    for fl, fr in zip(left, right):
        ca, _ = _corners(fl, (cols, rows))
        cb, _ = _corners(fr, (cols, rows))
        if ca is None or cb is None:
            continue
        if np.dot(ca[-1, 0] - ca[0, 0], cb[-1, 0] - cb[0, 0]) < 0:
            cb = cb[::-1].copy()
        pl.append(ca)
        pr.append(cb)
    if len(pl) < 3:
        raise InputError(f"{root}: the chessboard was found in both images of {len(pl)} stereo pairs (< 3)")
    stereo_rms, *_, R_ab, T_ab, _, _ = cv2.stereoCalibrate(
        [obj] * len(pl), pl, pr, a.K, a.dist, b.K, b.dist, size, flags=cv2.CALIB_FIX_INTRINSIC)
    Ra, Rb = cv2.Rodrigues(a.rvec)[0], cv2.Rodrigues(b.rvec)[0]
    R_pnp = Rb @ Ra.T
    angle = float(np.degrees(np.linalg.norm(cv2.Rodrigues(R_ab @ R_pnp.T)[0])))
    Pb_stereo = np.hstack([R_ab @ Ra, (R_ab @ a.tvec.reshape(3, 1) + T_ab.reshape(3, 1))])

    whole = wholly_visible(masks)
    tol = 0.5 / fps
    per = {"person": [], "frame": [], "t_s": [], "uv_a": [], "uv_b": []}
    for person in np.unique(masks["track_id"]):
        sa = (masks["track_id"] == person) & (masks["camera"] == names[0]) & whole
        sb = (masks["track_id"] == person) & (masks["camera"] == names[1]) & whole
        tb = masks["t_s"][sb]
        if not len(tb):
            continue
        for idx in np.flatnonzero(sa):
            j = int(np.argmin(np.abs(tb - masks["t_s"][idx])))
            if abs(tb[j] - masks["t_s"][idx]) > tol:
                continue
            jb = np.flatnonzero(sb)[j]
            per["person"].append(int(person))
            per["frame"].append(int(masks["frame"][idx]))
            per["t_s"].append(float(masks["t_s"][idx]))
            per["uv_a"].append([masks["centroid_u"][idx], masks["centroid_v"][idx]])
            per["uv_b"].append([masks["centroid_u"][jb], masks["centroid_v"][jb]])
    n = len(per["t_s"])
    uv_a = np.array(per["uv_a"], np.float64).reshape(-1, 2)
    uv_b = np.array(per["uv_b"], np.float64).reshape(-1, 2)
    person = np.array(per["person"], np.int64)
    t = np.array(per["t_s"], np.float64)
    if n:
        X = _triangulate(a, b, b.projection(), uv_a, uv_b)
        Xs = _triangulate(a, b, Pb_stereo, uv_a, uv_b)
        truth = np.stack([paths.at(int(p), np.array([tt]))[0] for p, tt in zip(person, t)])
    else:
        X = Xs = truth = np.zeros((0, 3))
    return BaselineResult(person, np.array(per["frame"], np.int64), t, X, Xs, truth, cams, float(stereo_rms), angle)
