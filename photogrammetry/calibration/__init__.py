"""Camera calibration: boards, detection, mono and stereo fits with σ, photogrammetric units, file formats.

Entry points for the pipeline: ``calibrate_sources`` (what a project file names), ``calibrate_camera``,
``calibrate_stereo``, ``load_views``, ``load_pairs``,
``save_calibration``, ``load_calibration`` (ours) and ``read_calibration_file`` (any supported format).
"""

from photogrammetry.calibration.boards import BoardSpec, parse_board
from photogrammetry.calibration.interop import read_calibration_file
from photogrammetry.calibration.io_json import load_calibration, save_calibration
from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera
from photogrammetry.calibration.sources import calibrate_sources, camera_calibration
from photogrammetry.calibration.stereo import StereoOptions, calibrate_stereo, rectify_stereo
from photogrammetry.calibration.views import load_pairs, load_views

__all__ = [
    "BoardSpec", "CalibrationOptions", "StereoOptions", "calibrate_camera", "calibrate_sources", "calibrate_stereo",
    "camera_calibration", "load_calibration",
    "load_pairs", "load_views", "parse_board", "read_calibration_file", "rectify_stereo", "save_calibration",
]
