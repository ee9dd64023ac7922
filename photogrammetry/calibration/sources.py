"""Calibrate from what a project file names: per camera an image glob, a video or a calibration file.

``calibrate_sources`` is the one function behind ``stereotrack calibrate`` and the pipeline's calibrate stage.
"""

from __future__ import annotations

import logging
from pathlib import Path

from photogrammetry.calibration.boards import BoardSpec, parse_board
from photogrammetry.calibration.interop import read_calibration_file
from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera
from photogrammetry.calibration.stereo import StereoOptions, calibrate_stereo
from photogrammetry.calibration.views import load_pairs, load_views
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.errors import InputError

log = logging.getLogger(__name__)

CALIBRATION_FILE_SUFFIXES = (".json", ".yml", ".yaml", ".xml", ".toml", ".txt")


def is_calibration_file(source: str) -> bool:
    return Path(source).suffix.lower() in CALIBRATION_FILE_SUFFIXES


def camera_calibration(source: str, board: BoardSpec | str, name: str, options: CalibrationOptions | None = None,
                       n_frames: int = 20) -> Calibration:
    """One camera from an image glob, a video (``n_frames`` picked) or a calibration file (renamed ``name``)."""
    board = parse_board(board)
    options = options or CalibrationOptions()
    if is_calibration_file(source):
        loaded = read_calibration_file(source, name)
        if isinstance(loaded, StereoCalibration):
            loaded = loaded.left if name != loaded.right.camera.name else loaded.right
        cam = loaded.camera
        log.info("%s: calibration of %s read from file", source, name)
        return Calibration(CameraModel(name, cam.width_px, cam.height_px, cam.K, cam.dist), loaded.std,
                           loaded.rms_px, loaded.per_view_rms_px, loaded.views, loaded.board, loaded.rejected_views,
                           loaded.pixel_pitch_mm, loaded.provenance)
    views = load_views(source, board, n_frames=n_frames, detector=options.detector)
    return calibrate_camera(views, board, options, name)


def calibrate_sources(board: BoardSpec | str, left: str, right: str | None = None, stereo_left: str | None = None,
                      stereo_right: str | None = None, options: CalibrationOptions | None = None,
                      stereo_options: StereoOptions | None = None, n_frames: int = 20,
                      names: tuple[str, str] = ("left", "right")) -> Calibration | StereoCalibration:
    """A camera (``right`` None) or a stereo pair from path-level sources.

    Stereo pairs come from ``stereo_left``/``stereo_right`` (globs or videos) or, when those are absent, from
    ``left``/``right`` themselves (same count and order). A stereotrack JSON holding a stereo calibration
    given as ``left`` with no ``right`` is returned as is. Everything is computed before anything is
    returned, so a failure leaves no partial result. Raises InputError on unusable input.
    """
    board = parse_board(board)
    options = options or CalibrationOptions()
    if bool(stereo_left) != bool(stereo_right):
        raise InputError("stereo pairs need both the left and the right glob (--stereo-left and --stereo-right)")
    if right is None:
        if stereo_left:
            raise InputError("stereo pairs given without the right camera's calibration source (--right)")
        if is_calibration_file(left):
            loaded = read_calibration_file(left, names[0])
            if isinstance(loaded, StereoCalibration):
                return loaded
        return camera_calibration(left, board, names[0], options, n_frames)
    pair_l, pair_r = stereo_left or left, stereo_right or right
    if is_calibration_file(pair_l) or is_calibration_file(pair_r):
        raise InputError(f"{pair_l}: stereo pairs must be images or videos; give --stereo-left/--stereo-right "
                         "when the cameras come from calibration files")
    stereo_options = stereo_options or StereoOptions(detector=options.detector,
                                                     subpix_half_window=options.subpix_half_window,
                                                     require_board_everywhere=options.require_board_everywhere)
    pairs = load_pairs(pair_l, pair_r, board, n_frames=n_frames, detector=options.detector)
    cal_l = camera_calibration(left, board, names[0], options, n_frames)
    cal_r = camera_calibration(right, board, names[1], options, n_frames)
    return calibrate_stereo(cal_l, cal_r, pairs, board, stereo_options)
