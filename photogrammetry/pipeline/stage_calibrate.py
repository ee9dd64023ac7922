"""Stage ``calibrate``: each camera's intrinsics (or its calibration file) and the stereo pair.

Artifacts: ``<camera>.json`` per camera, ``stereo.json`` (when synchronized pairs are given),
``calibration.png`` (per-view residuals and corner coverage), ``table1.txt`` (the paper's Table 1).
"""

from __future__ import annotations

import glob
import logging
from pathlib import Path

from photogrammetry.calibration.boards import parse_board
from photogrammetry.calibration.figures import save_calibration_figure
from photogrammetry.calibration.interop import read_calibration_file
from photogrammetry.calibration.io_json import save_calibration
from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera
from photogrammetry.calibration.photogrammetric import format_table1, photogrammetric_parameters
from photogrammetry.calibration.stereo import StereoOptions, calibrate_stereo
from photogrammetry.calibration.views import load_pairs, load_views
from photogrammetry.camera import Calibration, StereoCalibration
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext

log = logging.getLogger("stereotrack.calibrate")


def inputs(config: ProjectConfig) -> dict[str, list[Path]]:
    files: dict[str, list[Path]] = {}
    for name, cam in config.cameras.items():
        files[f"calibration:{name}"] = (cam.calibration_images() if cam.calibration_kind() == "images"
                                        else [Path(cam.calibration)])
    for key, pattern in (("pairs_left", config.stereo.pairs_left), ("pairs_right", config.stereo.pairs_right)):
        if pattern:
            files[key] = sorted(Path(p) for p in glob.glob(pattern))
    return files


def settings(config: ProjectConfig) -> dict:
    return {"board": config.board.spec, "skip_missing": config.board.skip_missing,
            "pitch": {n: c.pixel_pitch_mm for n, c in config.cameras.items()}}


def build(ctx: StageContext, out: Path) -> dict:
    config = ctx.config
    try:
        board = parse_board(config.board.spec)
    except InputError as exc:
        raise InputError(f"{config.source}: [board] spec: {exc}") from exc
    calibrations: dict[str, Calibration] = {}
    for name, cam in config.cameras.items():
        if cam.calibration_kind() == "file":
            try:
                loaded = read_calibration_file(cam.calibration, name)
            except InputError as exc:
                raise InputError(f"{exc}; point [cameras.{name}] calibration at a calibration file written by "
                                 "`stereotrack calibrate` (or OpenCV YAML), or at calibration images") from exc
            if isinstance(loaded, StereoCalibration):
                loaded = loaded.left if loaded.left.camera.name == name else loaded.right
            calibrations[name] = loaded
        else:
            log.info("calibrating camera %s from %s", name, cam.calibration)
            views = load_views(cam.calibration, board)
            options = CalibrationOptions(pixel_pitch_mm=cam.pixel_pitch_mm,
                                         require_board_everywhere=not config.board.skip_missing)
            try:
                calibrations[name] = calibrate_camera(views, board, options, name=name)
            except InputError as exc:
                raise InputError(f"{config.source}: [cameras.{name}] calibration with [board] spec "
                                 f"{config.board.spec!r}: {exc}") from exc
        save_calibration(out / artifacts.CALIBRATION.format(camera=name), calibrations[name])
    summary: dict = {"cameras": {n: {"rms_px": c.rms_px, "fx_px": c.camera.fx, "fy_px": c.camera.fy,
                                     "views": len(c.views), "rejected": len(c.rejected_views)}
                                 for n, c in calibrations.items()}}
    stereo = _stereo(config, board, calibrations)
    if stereo is not None:
        save_calibration(out / artifacts.STEREO, stereo)
        summary["stereo"] = {"rms_px": stereo.rms_px, "baseline_m": stereo.baseline_m,
                             "epipolar_error_px": stereo.epipolar_error_px, "pairs": len(stereo.pairs)}
    with_views = [c for c in calibrations.values() if c.per_view_rms_px]
    if with_views:
        save_calibration_figure(out / "calibration.png", with_views)
    pitched = {n: c for n, c in calibrations.items() if (config.cameras[n].pixel_pitch_mm or c.pixel_pitch_mm)}
    if pitched:
        rows = [photogrammetric_parameters(c, config.cameras[n].pixel_pitch_mm) for n, c in pitched.items()]
        (out / "table1.txt").write_text(format_table1(rows) + "\n", encoding="utf-8")
    else:
        log.info("no pixel pitch given: Table 1 (c, x0, y0 in mm) skipped; set [cameras.X] pixel_pitch_mm")
    return summary


def _stereo(config: ProjectConfig, board, calibrations: dict[str, Calibration]) -> StereoCalibration | None:
    if not config.stereo.pairs_left:
        return None
    left_name, right_name = config.camera_names[:2]
    pairs = load_pairs(config.stereo.pairs_left, config.stereo.pairs_right, board)
    log.info("stereo calibration from %d pairs", len(pairs))
    options = StereoOptions(require_board_everywhere=not config.board.skip_missing)
    try:
        return calibrate_stereo(calibrations[left_name], calibrations[right_name], pairs, board, options)
    except InputError as exc:
        raise InputError(f"{config.source}: [stereo] pairs with [board] spec {config.board.spec!r}: {exc}") from exc
