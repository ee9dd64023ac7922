"""Calibration files of other programs: OpenCV FileStorage YAML, the thesis JSON, COLMAP cameras.txt, anipose TOML.

Conventions on import/export:
- OpenCV YAML: one camera as written by OpenCV's calibration sample (``camera_matrix``,
  ``distortion_coefficients``, ``image_width``/``image_height``, ``avg_reprojection_error``); a pair as
  written by ``stereo_calib`` (``M1 D1 M2 D2 R T``, plus our ``image_width``/``image_height``); T in metres
  unless ``translation_unit_m`` says otherwise.
- Thesis JSON (JankaSvK/thesis): per camera ``camera_matrix``, ``distortion_coeffs`` (1x5); stereo
  ``rotation_matrix``, ``translation_vector`` in millimetres, ``essential_matrix``, ``fundamental_matrix``,
  ``reprojection_error``; the image size is not in the files (the thesis used 640x480).
- COLMAP ``cameras.txt``: pixel centres at +0.5 (cx_colmap = cx_opencv + 0.5); models PINHOLE,
  SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV.
- aniposelib TOML: ``[cam_N]`` with ``name``, ``size``, ``matrix``, ``distortions``, ``rotation`` (Rodrigues) and
  ``translation`` of ``T_cam_world`` with the left camera as the world; we write metres and
  ``[metadata] units = "m"``, and read ``units`` ("m", "mm", "cm"; default mm as anipose users usually give
  the board in mm).
"""

from __future__ import annotations

import json
import os
import tempfile
import tomllib
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.atomic import atomic_write_text, public_mode
from photogrammetry.calibration.io_json import FORMAT, load_calibration
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.cameras_io.colmap import camera_from_colmap, camera_lines, colmap_camera_line
from photogrammetry.errors import InputError

_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}


# ----------------------------------------------------------------------------------------------- OpenCV YAML
def write_opencv_yaml(path: str | os.PathLike, calibration: Calibration | StereoCalibration) -> None:
    """Write OpenCV FileStorage YAML (atomically, via a temp file in the same folder)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".yml", dir=path.parent)
    os.fchmod(fd, public_mode())
    os.close(fd)
    try:
        fs = cv2.FileStorage(tmp, cv2.FILE_STORAGE_WRITE)
        if isinstance(calibration, StereoCalibration):
            s = calibration
            fs.write("image_width", s.left.camera.width_px)
            fs.write("image_height", s.left.camera.height_px)
            fs.write("image_width_right", s.right.camera.width_px)
            fs.write("image_height_right", s.right.camera.height_px)
            for key, value in (("M1", s.left.camera.K), ("D1", s.left.camera.dist), ("M2", s.right.camera.K),
                               ("D2", s.right.camera.dist), ("R", s.R_right_left),
                               ("T", s.t_right_left_m.reshape(3, 1))):
                fs.write(key, np.asarray(value, dtype=np.float64).reshape(value.shape[0], -1))
            fs.write("rms", s.rms_px)
        else:
            cal = calibration
            fs.write("image_width", cal.camera.width_px)
            fs.write("image_height", cal.camera.height_px)
            fs.write("camera_matrix", cal.camera.K)
            fs.write("distortion_coefficients", cal.camera.dist.reshape(-1, 1))
            fs.write("avg_reprojection_error", cal.rms_px)
            if cal.per_view_rms_px:
                fs.write("per_view_reprojection_errors", np.asarray(cal.per_view_rms_px).reshape(-1, 1))
            if cal.board:
                fs.write("board", cal.board)
        fs.release()
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_opencv_yaml(path: str | os.PathLike, name: str = "camera", right_name: str = "right",
                     translation_unit_m: float = 1.0, size_px: tuple[int, int] | None = None,
                     ) -> Calibration | StereoCalibration:
    """Read a one-camera (``camera_matrix``) or stereo (``M1 .. T``) OpenCV FileStorage file.

    ``size_px`` (width, height) supplies the image size when the file lacks ``image_width``/``image_height``
    (as ``stereo_calib``'s ``intrinsics.yml`` does).
    """
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        raise InputError(f"{path}: cannot open as OpenCV FileStorage (YAML/XML)")
    try:
        width, height = _fs_int(fs, "image_width"), _fs_int(fs, "image_height")
        if (width is None or height is None) and size_px is not None:
            width, height = int(size_px[0]), int(size_px[1])
        if width is None or height is None:
            raise InputError(f"{path}: image_width/image_height missing; add them (the image size in px)")
        if not fs.getNode("M1").empty():
            if fs.getNode("R").empty() or fs.getNode("T").empty():
                raise InputError(f"{path}: holds the intrinsics M1 D1 M2 D2 but no R, T (stereo_calib writes those "
                                 "to extrinsics.yml); merge them into one file")
            left = Calibration(CameraModel("left" if name == "camera" else name, width, height,
                                           _fs_mat(fs, "M1", path), _fs_mat(fs, "D1", path).ravel()), {}, 0.0)
            wr = _fs_int(fs, "image_width_right") or width
            hr = _fs_int(fs, "image_height_right") or height
            right = Calibration(CameraModel(right_name, wr, hr, _fs_mat(fs, "M2", path),
                                            _fs_mat(fs, "D2", path).ravel()), {}, 0.0)
            rms = fs.getNode("rms")
            return StereoCalibration(left, right, _fs_mat(fs, "R", path),
                                     _fs_mat(fs, "T", path).ravel() * translation_unit_m,
                                     0.0 if rms.empty() else rms.real())
        K = _fs_mat(fs, "camera_matrix", path)
        dist = _fs_mat(fs, "distortion_coefficients", path).ravel()
        rms_node, per_view = fs.getNode("avg_reprojection_error"), fs.getNode("per_view_reprojection_errors")
        board = fs.getNode("board")
        return Calibration(
            CameraModel(name, width, height, K, dist), {}, 0.0 if rms_node.empty() else rms_node.real(),
            per_view_rms_px=() if per_view.empty() else tuple(per_view.mat().ravel()),
            board="" if board.empty() else board.string(),
        )
    finally:
        fs.release()


def _fs_int(fs: cv2.FileStorage, key: str) -> int | None:
    node = fs.getNode(key)
    return None if node.empty() else int(node.real())


def _fs_mat(fs: cv2.FileStorage, key: str, path) -> np.ndarray:
    node = fs.getNode(key)
    mat = None if node.empty() else node.mat()
    if mat is None:
        raise InputError(f"{path}: matrix {key!r} missing")
    return np.asarray(mat, dtype=np.float64)


# ------------------------------------------------------------------------------------------------ thesis JSON
def write_thesis_camera(path: str | os.PathLike, calibration: Calibration) -> None:
    """Per-camera thesis JSON (``camera_matrix``, ``distortion_coeffs`` 1x5, null rotation/translation)."""
    dist = np.zeros(5)
    dist[: min(5, calibration.camera.dist.size)] = calibration.camera.dist[:5]
    doc = {"rotation_vec": None, "camera_matrix": calibration.camera.K.tolist(), "translation_vec": None,
           "distortion_coeffs": [dist.tolist()]}
    atomic_write_text(path, json.dumps(doc))


def read_thesis_camera(path: str | os.PathLike, name: str, width_px: int = 640, height_px: int = 480) -> Calibration:
    """Read a per-camera thesis JSON (the image size is not stored; the thesis used 640x480)."""
    doc = _read_json(path)
    try:
        camera = CameraModel(name, width_px, height_px, doc["camera_matrix"], np.ravel(doc["distortion_coeffs"]))
    except KeyError as exc:
        raise InputError(f"{path}: thesis camera JSON lacks {exc.args[0]!r}") from exc
    return Calibration(camera, {}, 0.0)


def write_thesis_stereo(path: str | os.PathLike, stereo: StereoCalibration) -> None:
    """Stereo thesis JSON: R, T (mm), E, F (F[2,2] = 1) and the stereo RMS."""
    R, T_mm = stereo.R_right_left, stereo.t_right_left_m * 1e3
    E = _skew(T_mm) @ R
    F = np.linalg.inv(stereo.right.camera.K).T @ E @ np.linalg.inv(stereo.left.camera.K)
    F = F / F[2, 2] if abs(F[2, 2]) > 1e-15 else F
    doc = {"essential_matrix": E.tolist(), "fundamental_matrix": F.tolist(), "rotation_matrix": R.tolist(),
           "reprojection_error": stereo.rms_px, "translation_vector": T_mm.reshape(3, 1).tolist()}
    atomic_write_text(path, json.dumps(doc))


def read_thesis_stereo(path: str | os.PathLike, left: Calibration, right: Calibration) -> StereoCalibration:
    """Read a stereo thesis JSON (translation in mm) for the two cameras read with ``read_thesis_camera``."""
    doc = _read_json(path)
    try:
        return StereoCalibration(left, right, doc["rotation_matrix"], np.ravel(doc["translation_vector"]) * 1e-3,
                                 float(doc["reprojection_error"]))
    except KeyError as exc:
        raise InputError(f"{path}: thesis stereo JSON lacks {exc.args[0]!r}") from exc


def _skew(t: np.ndarray) -> np.ndarray:
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


# -------------------------------------------------------------------------------------------- COLMAP cameras
def write_colmap_cameras(path: str | os.PathLike, calibrations: Sequence[Calibration]) -> None:
    """COLMAP ``cameras.txt`` (camera ids 1..n in order); thin-prism/tilted models have no COLMAP twin."""
    lines = ["# Camera list with one line of data per camera:",
             "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]", f"# Number of cameras: {len(calibrations)}"]
    lines += [colmap_camera_line(cam_id, cal.camera) for cam_id, cal in enumerate(calibrations, start=1)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_colmap_cameras(path: str | os.PathLike, names: Sequence[str] | None = None) -> list[Calibration]:
    """Read COLMAP ``cameras.txt``; cameras are named ``names[i]`` or ``camera<ID>``."""
    out = []
    for i, (cam_id, model, width, height, p, where) in enumerate(camera_lines(path)):
        name = names[i] if names is not None and i < len(names) else f"camera{cam_id}"
        out.append(Calibration(camera_from_colmap(model, width, height, p, name, where), {}, 0.0))
    if not out:
        raise InputError(f"{path}: no camera line found")
    return out


# --------------------------------------------------------------------------------------------- anipose TOML
def write_anipose_toml(path: str | os.PathLike, stereo: StereoCalibration) -> None:
    """aniposelib camera-group TOML: cam_0 = left at the origin, cam_1 = right; translations in metres."""
    rvec = cv2.Rodrigues(stereo.R_right_left)[0].ravel()
    blocks = []
    for index, (cal, rot, trans) in enumerate(((stereo.left, np.zeros(3), np.zeros(3)),
                                               (stereo.right, rvec, stereo.t_right_left_m))):
        cam = cal.camera
        blocks.append("\n".join([
            f"[cam_{index}]", f"name = {json.dumps(cam.name)}", f"size = {_toml_list([cam.width_px, cam.height_px])}",
            "matrix = [" + ", ".join(_toml_list(row) for row in cam.K) + "]",
            f"distortions = {_toml_list(cam.dist)}", f"rotation = {_toml_list(rot)}",
            f"translation = {_toml_list(trans)}"]))
    blocks.append(f"[metadata]\nadjusted = false\nerror = {float(stereo.rms_px)!r}\nunits = \"m\"")
    atomic_write_text(path, "\n\n".join(blocks) + "\n")


def read_anipose_toml(path: str | os.PathLike) -> StereoCalibration:
    """Read the first two cameras of an aniposelib TOML as a stereo pair (right relative to left)."""
    try:
        with open(path, "rb") as handle:
            doc = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from exc
    cams = sorted((k for k in doc if k.startswith("cam_")), key=lambda k: int(k.split("_")[1]))
    if len(cams) < 2:
        raise InputError(f"{path}: an anipose calibration with at least two [cam_N] tables is needed")
    unit = _UNITS.get(str(doc.get("metadata", {}).get("units", "mm")), None)
    if unit is None:
        raise InputError(f"{path}: [metadata] units must be one of {sorted(_UNITS)}")
    cals, poses = [], []
    for key in cams[:2]:
        c = doc[key]
        try:
            cam = CameraModel(str(c.get("name", key)), int(c["size"][0]), int(c["size"][1]), c["matrix"],
                              np.ravel(c["distortions"]))
            R = cv2.Rodrigues(np.asarray(c["rotation"], dtype=np.float64))[0]
            poses.append((R, np.asarray(c["translation"], dtype=np.float64) * unit))
        except KeyError as exc:
            raise InputError(f"{path}: [{key}] lacks {exc.args[0]!r}") from exc
        cals.append(Calibration(cam, {}, 0.0))
    (R0, t0), (R1, t1) = poses
    R = R1 @ R0.T
    error = doc.get("metadata", {}).get("error", 0.0)
    return StereoCalibration(cals[0], cals[1], R, t1 - R @ t0, float(error or 0.0))


def _toml_list(values) -> str:
    return "[" + ", ".join(repr(float(v)) if not isinstance(v, int) else str(v) for v in values) + "]"


# --------------------------------------------------------------------------------------------------- dispatch
def read_calibration_file(path: str | os.PathLike, name: str = "camera") -> Calibration | StereoCalibration:
    """Read any supported calibration file by its suffix (.json ours or thesis, .yml/.yaml/.xml, .toml, .txt)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: calibration file not found")
    suffix = path.suffix.lower()
    if suffix == ".json":
        doc = _read_json(path)
        if isinstance(doc, dict) and doc.get("format") == FORMAT:
            return load_calibration(path)
        if isinstance(doc, dict) and "camera_matrix" in doc:
            return read_thesis_camera(path, name)
        if isinstance(doc, dict) and "rotation_matrix" in doc and "translation_vector" in doc:
            return _thesis_stereo_with_cameras(path)
        raise InputError(f"{path}: JSON is neither a stereotrack calibration nor a thesis camera or stereo file")
    if suffix in (".yml", ".yaml", ".xml"):
        return read_opencv_yaml(path, name)
    if suffix == ".toml":
        return read_anipose_toml(path)
    if suffix == ".txt":
        cams = read_colmap_cameras(path, [name])
        return cams[0]
    raise InputError(f"{path}: unknown calibration file type {suffix!r}; use .json, .yml, .toml or COLMAP .txt")


def _thesis_stereo_with_cameras(path: Path) -> StereoCalibration:
    """A thesis stereo JSON (R, T, E, F only) with its cameras from the thesis layout: ``<dir>/stereo_calib_results/
    <id>.json`` beside ``<dir>/1/<id>.json`` (left) and ``<dir>/2/<id>.json`` (right)."""
    cams = [path.parent.parent / side / path.name for side in ("1", "2")]
    missing = [str(c) for c in cams if not c.is_file()]
    if missing:
        raise InputError(f"{path}: a thesis stereo JSON holds no intrinsics and its camera files {missing} are "
                         "missing (the thesis layout: ../1/<id>.json left, ../2/<id>.json right)")
    return read_thesis_stereo(path, read_thesis_camera(cams[0], "left"), read_thesis_camera(cams[1], "right"))


def _read_json(path) -> dict:
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
