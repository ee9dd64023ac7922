"""``stereotrack calibrate``: calibrate one camera or a stereo pair from board images or videos."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.calibration.boards import parse_board
from photogrammetry.calibration.io_json import save_calibration
from photogrammetry.calibration.mono import MODELS, CalibrationOptions
from photogrammetry.calibration.photogrammetric import format_table1, photogrammetric_parameters
from photogrammetry.calibration.sources import calibrate_sources
from photogrammetry.calibration.stereo import StereoOptions, rectify_stereo
from photogrammetry.camera import Calibration, StereoCalibration
from photogrammetry.errors import InputError

NAME = "calibrate"
HELP = "calibrate a camera or a stereo pair from chessboard/ChArUco/circle-grid images or videos"
EXAMPLE = ("stereotrack calibrate --board chessboard:9x6:25mm --left 'calib/left*.jpg' "
           "--right 'calib/right*.jpg' --out calibration.json")


def add_arguments(parser) -> None:
    parser.add_argument("--board", required=True, help="board spec, e.g. chessboard:9x6:25mm (inner corners)")
    parser.add_argument("--left", required=True, help="left (or only) camera: image glob, video or calibration file")
    parser.add_argument("--right", help="right camera: image glob, video or calibration file")
    parser.add_argument("--stereo-left", help="left images of synchronized pairs (default: --left)")
    parser.add_argument("--stereo-right", help="right images of synchronized pairs (default: --right)")
    parser.add_argument("--out", required=True, type=Path, help="calibration JSON to write")
    parser.add_argument("--model", choices=sorted(MODELS), default="standard", help="distortion model")
    parser.add_argument("--fix-aspect", action="store_true", help="hold fy/fx = 1")
    parser.add_argument("--fix-principal-point", action="store_true", help="hold (cx, cy) at the image centre")
    parser.add_argument("--zero-tangent", action="store_true", help="hold p1 = p2 = 0")
    parser.add_argument("--detector", choices=("auto", "sb", "classic"), default="auto",
                        help="chessboard detector (classic = OpenCV sample's findChessboardCorners+cornerSubPix)")
    parser.add_argument("--subpix-window", type=int, help="cornerSubPix half window in px (classic detector)")
    parser.add_argument("--no-reject", action="store_true", help="keep outlier views")
    parser.add_argument("--skip-missing", action="store_true", help="skip images without the board")
    parser.add_argument("--frames", type=int, default=20, help="frames to pick from a video (default 20)")
    parser.add_argument("--pixel-pitch-mm", type=float, help="sensor pixel pitch (mm) for c/x0/y0 in mm")
    parser.add_argument("--sensor-width-mm", type=float, help="sensor width (mm), alternative to the pitch")
    parser.add_argument("--free-intrinsics", action="store_true", help="refine intrinsics in the stereo fit")
    parser.add_argument("--rectify", type=float, metavar="ALPHA", help="also store stereo rectification")
    parser.add_argument("--figure", type=Path, help="write per-view residuals + coverage map PNG here")
    parser.add_argument("--export", help="also write other formats beside --out, comma-separated: "
                                         + ", ".join(EXPORTS) + " (e.g. --export opencv-yaml,colmap)")


EXPORTS = ("opencv-yaml", "colmap", "anipose", "thesis")


def export_names(text: str | None) -> list[str]:
    """The formats of ``--export`` (comma-separated), each one of ``EXPORTS``; raises InputError naming a bad one."""
    names = [t.strip().lower() for t in (text or "").split(",") if t.strip()]
    bad = [n for n in names if n not in EXPORTS]
    if bad:
        raise InputError(f"--export {text}: unknown format(s) {bad}; expected some of {', '.join(EXPORTS)}")
    return names


def write_exports(out: Path, result: Calibration | StereoCalibration, names: list[str]) -> list[Path]:
    """Write ``result`` in each format of ``names`` beside ``out`` (``<stem>.yml``, ``<stem>_cameras.txt``,
    ``<stem>_anipose.toml``, ``<stem>_thesis_<camera>.json`` + ``<stem>_thesis_stereo.json``); returns the paths.
    anipose needs a stereo pair (InputError otherwise)."""
    from photogrammetry.calibration import interop

    stereo = isinstance(result, StereoCalibration)
    cams = [result.left, result.right] if stereo else [result]
    base = out.with_suffix("")
    written: list[Path] = []
    for name in names:
        if name == "opencv-yaml":
            written.append(base.with_name(base.name + ".yml"))
            interop.write_opencv_yaml(written[-1], result)
        elif name == "colmap":
            written.append(base.with_name(base.name + "_cameras.txt"))
            interop.write_colmap_cameras(written[-1], cams)
        elif name == "anipose":
            if not stereo:
                raise InputError("--export anipose: an anipose camera group needs a stereo pair (give --right)")
            written.append(base.with_name(base.name + "_anipose.toml"))
            interop.write_anipose_toml(written[-1], result)
        elif name == "thesis":
            for cal in cams:
                written.append(base.with_name(f"{base.name}_thesis_{cal.camera.name}.json"))
                interop.write_thesis_camera(written[-1], cal)
            if stereo:
                written.append(base.with_name(base.name + "_thesis_stereo.json"))
                interop.write_thesis_stereo(written[-1], result)
    return written


def run(args) -> int:
    board = parse_board(args.board)
    exports = export_names(args.export)
    if args.frames < 3:
        raise InputError(f"--frames {args.frames}: need at least 3")
    if not args.out.parent.is_dir():
        raise InputError(f"{args.out}: the folder {args.out.parent} does not exist; create it first")
    options = CalibrationOptions(
        model=args.model, fix_aspect=args.fix_aspect, fix_principal_point=args.fix_principal_point,
        zero_tangent=args.zero_tangent, detector=args.detector, subpix_half_window=args.subpix_window,
        reject_outliers=not args.no_reject, require_board_everywhere=not args.skip_missing,
        pixel_pitch_mm=args.pixel_pitch_mm, sensor_width_mm=args.sensor_width_mm)
    stereo_options = StereoOptions(fix_intrinsics=not args.free_intrinsics, detector=args.detector,
                                   subpix_half_window=args.subpix_window,
                                   require_board_everywhere=not args.skip_missing)
    result = calibrate_sources(board, args.left, args.right, args.stereo_left, args.stereo_right, options,
                               stereo_options, n_frames=args.frames)
    if "anipose" in exports and not isinstance(result, StereoCalibration):  # before anything is written
        raise InputError("--export anipose: an anipose camera group needs a stereo pair (give --right)")
    rect = None
    if args.rectify is not None:
        if not isinstance(result, StereoCalibration):
            raise InputError("--rectify needs a stereo pair (--right)")
        rect = rectify_stereo(result, args.rectify)
    save_calibration(args.out, result, rect)
    cams = [result.left, result.right] if isinstance(result, StereoCalibration) else [result]
    if args.figure:
        from photogrammetry.calibration.figures import save_calibration_figure

        save_calibration_figure(args.figure, cams)
    extra = write_exports(args.out, result, exports)
    print(summary(result, args.pixel_pitch_mm, args.sensor_width_mm))
    print(f"wrote {args.out}" + (f" and {args.figure}" if args.figure else "")
          + "".join(f", {p}" for p in extra))
    return 0


def summary(result: Calibration | StereoCalibration, pixel_pitch_mm: float | None = None,
            sensor_width_mm: float | None = None) -> str:
    """A Table 1-style text summary of the calibration (pixels, and millimetres when the pitch is known)."""
    cams = [result.left, result.right] if isinstance(result, StereoCalibration) else [result]
    lines = [f"{'camera':<8}{'fx':>16}{'fy':>16}{'cx':>14}{'cy':>14}{'k1':>18}{'k2':>18}{'RMS px':>8}  views"]
    for cal in cams:
        cam, s = cal.camera, cal.std
        lines.append(
            f"{cam.name:<8}{_pm(cam.fx, s.get('fx'), 2):>16}{_pm(cam.fy, s.get('fy'), 2):>16}"
            f"{_pm(cam.cx, s.get('cx'), 2):>14}{_pm(cam.cy, s.get('cy'), 2):>14}"
            f"{_pm(cam.distortion('k1'), s.get('k1'), 4):>18}{_pm(cam.distortion('k2'), s.get('k2'), 4):>18}"
            f"{cal.rms_px:>8.3f}  {len(cal.views)} used, {len(cal.rejected_views)} rejected")
        for view, reason in cal.rejected_views:
            lines.append(f"  rejected {view}: {reason}")
        for warning in cal.provenance.get("warnings", []):
            lines.append(f"  warning: {warning}")
    if pixel_pitch_mm or sensor_width_mm or all(c.pixel_pitch_mm for c in cams):
        rows = [photogrammetric_parameters(c, pixel_pitch_mm, sensor_width_mm) for c in cams]
        lines += ["", "photogrammetric units (as the paper's Table 1):", format_table1(rows)]
    if isinstance(result, StereoCalibration):
        angles = np.degrees(cv2.Rodrigues(result.R_right_left)[0].ravel())
        sb = result.std
        base_sigma = math.sqrt(sum((result.t_right_left_m[i] / result.baseline_m * sb.get(k, 0.0)) ** 2
                                   for i, k in enumerate(("tx", "ty", "tz"))))
        lines += ["", f"stereo: baseline {result.baseline_m * 1e3:.2f} mm (σ {base_sigma * 1e3:.2f}), "
                      f"T = {np.round(result.t_right_left_m * 1e3, 2).tolist()} mm, "
                      f"rotation vector {np.round(angles, 3).tolist()} deg, RMS {result.rms_px:.3f} px, "
                      f"epipolar RMS {result.epipolar_error_px:.3f} px, {len(result.pairs)} pairs"]
    return "\n".join(lines)


def _pm(value: float, sigma: float | None, digits: int) -> str:
    return f"{value:.{digits}f}" + ("" if sigma is None else f"±{sigma:.{digits}f}")
