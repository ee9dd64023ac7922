"""stereotrack's calibration JSON: one file for a camera or a stereo pair, with provenance.

Schema (``"format": "stereotrack-calibration", "version": 1``)::

    {"format": ..., "version": 1,
     "cameras": {"<name>": {"width_px", "height_px", "K" (3x3), "dist" (n), "std" {param: σ}, "rms_px",
                            "per_view_rms_px" [..], "views" [..], "board", "rejected_views" [[view, reason]],
                            "pixel_pitch_mm" | null, "provenance" {...}}},
     "stereo": null | {"left", "right" (camera names), "R_right_left" (3x3), "t_right_left_m" (3),
                       "baseline_m", "rms_px", "epipolar_error_px", "pairs" [..], "std" {rx..tz}},
     "rectification": null | {"R1", "R2", "P1", "P2", "Q", "roi_left", "roi_right", "alpha"}}

Lengths in metres, pixels in px, rotations as matrices. Writes are atomic.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from photogrammetry.atomic import atomic_write_text
from photogrammetry.calibration.stereo import Rectification
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.errors import InputError

FORMAT = "stereotrack-calibration"
VERSION = 1


def calibration_to_dict(calibration: Calibration) -> dict[str, Any]:
    """One camera's entry of the ``cameras`` table."""
    cam = calibration.camera
    return {
        "width_px": cam.width_px, "height_px": cam.height_px, "K": cam.K.tolist(), "dist": cam.dist.tolist(),
        "std": dict(calibration.std), "rms_px": calibration.rms_px,
        "per_view_rms_px": list(calibration.per_view_rms_px), "views": list(calibration.views),
        "board": calibration.board, "rejected_views": [list(r) for r in calibration.rejected_views],
        "pixel_pitch_mm": calibration.pixel_pitch_mm, "provenance": calibration.provenance,
    }


def calibration_from_dict(name: str, data: dict[str, Any], source: str = "calibration") -> Calibration:
    """Inverse of ``calibration_to_dict``; InputError naming ``source`` and the missing key."""
    try:
        camera = CameraModel(name, data["width_px"], data["height_px"], data["K"], data["dist"])
        return Calibration(
            camera=camera, std=data.get("std", {}), rms_px=data.get("rms_px", 0.0),
            per_view_rms_px=tuple(data.get("per_view_rms_px", ())), views=tuple(data.get("views", ())),
            board=data.get("board", ""), rejected_views=tuple(tuple(r) for r in data.get("rejected_views", ())),
            pixel_pitch_mm=data.get("pixel_pitch_mm"), provenance=data.get("provenance", {}),
        )
    except KeyError as exc:
        raise InputError(f"{source}: camera {name!r} lacks the key {exc.args[0]!r}") from exc


def to_document(calibration: Calibration | StereoCalibration, rectification: Rectification | None = None,
                ) -> dict[str, Any]:
    """The whole JSON document for one camera or a stereo pair."""
    if isinstance(calibration, StereoCalibration):
        s = calibration
        if s.left.camera.name == s.right.camera.name:
            raise InputError(f"stereo cameras need distinct names, both are {s.left.camera.name!r}")
        cameras = {s.left.camera.name: calibration_to_dict(s.left), s.right.camera.name: calibration_to_dict(s.right)}
        stereo = {
            "left": s.left.camera.name, "right": s.right.camera.name, "R_right_left": s.R_right_left.tolist(),
            "t_right_left_m": s.t_right_left_m.tolist(), "baseline_m": s.baseline_m, "rms_px": s.rms_px,
            "epipolar_error_px": None if math.isnan(s.epipolar_error_px) else s.epipolar_error_px,
            "pairs": list(s.pairs), "std": dict(s.std),
        }
    elif isinstance(calibration, Calibration):
        cameras, stereo = {calibration.camera.name: calibration_to_dict(calibration)}, None
    else:
        raise InputError(f"cannot save a {type(calibration).__name__} as a calibration")
    rect = None
    if rectification is not None:
        r = rectification
        rect = {"R1": r.R1.tolist(), "R2": r.R2.tolist(), "P1": r.P1.tolist(), "P2": r.P2.tolist(),
                "Q": r.Q.tolist(), "roi_left": list(r.roi_left), "roi_right": list(r.roi_right), "alpha": r.alpha}
    return {"format": FORMAT, "version": VERSION, "cameras": cameras, "stereo": stereo, "rectification": rect}


def from_document(doc: dict[str, Any], source: str = "calibration") -> tuple[
        Calibration | StereoCalibration, Rectification | None]:
    """Parse a document written by ``to_document``."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{source}: not a stereotrack calibration file (no \"format\": \"{FORMAT}\")")
    if doc.get("version") != VERSION:
        raise InputError(f"{source}: calibration file version {doc.get('version')!r}; this program reads {VERSION}")
    cameras = {name: calibration_from_dict(name, data, source) for name, data in (doc.get("cameras") or {}).items()}
    if not cameras:
        raise InputError(f"{source}: the file holds no camera")
    rect = None
    if doc.get("rectification"):
        r = doc["rectification"]
        rect = Rectification(*(np.asarray(r[k], dtype=np.float64) for k in ("R1", "R2", "P1", "P2", "Q")),
                             tuple(r["roi_left"]), tuple(r["roi_right"]), float(r["alpha"]))
    st = doc.get("stereo")
    if not st:
        if len(cameras) != 1:
            raise InputError(f"{source}: {len(cameras)} cameras but no stereo section")
        return next(iter(cameras.values())), rect
    try:
        left, right = cameras[st["left"]], cameras[st["right"]]
        epi = st.get("epipolar_error_px")
        stereo = StereoCalibration(left=left, right=right, R_right_left=st["R_right_left"],
                                   t_right_left_m=st["t_right_left_m"], rms_px=st["rms_px"],
                                   epipolar_error_px=float("nan") if epi is None else epi,
                                   pairs=tuple(st.get("pairs", ())), std=st.get("std", {}))
    except KeyError as exc:
        raise InputError(f"{source}: stereo section lacks or names an unknown {exc.args[0]!r}") from exc
    return stereo, rect


def save_calibration(path: str | os.PathLike, calibration: Calibration | StereoCalibration,
                     rectification: Rectification | None = None) -> None:
    """Write the calibration JSON atomically."""
    text = json.dumps(to_document(calibration, rectification), indent=1, allow_nan=False)
    atomic_write_text(path, text + "\n")


def load_calibration(path: str | os.PathLike) -> Calibration | StereoCalibration:
    """Read a calibration JSON written by ``save_calibration``."""
    return load_calibration_with_rectification(path)[0]


def load_calibration_with_rectification(path: str | os.PathLike) -> tuple[
        Calibration | StereoCalibration, Rectification | None]:
    """Read a calibration JSON and its rectification (None when absent)."""
    try:
        with open(path, encoding="utf-8") as handle:
            doc = json.load(handle)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}); rewrite or recalibrate") from exc
    return from_document(doc, str(path))
