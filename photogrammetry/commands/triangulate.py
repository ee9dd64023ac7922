"""``stereotrack triangulate``: 3D points with σ from image points in oriented cameras (any number of views)."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.errors import InputError

NAME = "triangulate"
HELP = ("3D points with sigma from image points in 2+ oriented cameras (or one camera and a plane); cameras from "
        "stereotrack JSON, OpenCV XML/YAML, COLMAP, aniposelib TOML or KRTD")
EXAMPLE = ("stereotrack triangulate --camera left=calib.json,poses.json --camera right=calib.json,poses.json "
           "--points marks.csv --out points.csv")


def add_arguments(parser) -> None:
    parser.add_argument("--camera", action="append", required=True, metavar="NAME=FILE[,FILE]",
                        help="a camera and its file(s): stereotrack calib.json[,poses.json], OpenCV intr.yml[,extr.yml]"
                             ", COLMAP folder (NAME = image name), aniposelib .toml, .krtd; repeat per camera")
    parser.add_argument("--points", type=Path, required=True, help="CSV point_id,camera,u_px,v_px[,sigma_px]")
    parser.add_argument("--out", type=Path, required=True, help="CSV to write (and OUT.json beside it)")
    parser.add_argument("--on-plane", metavar="AXIS=VALUE",
                        help="intersect points seen by one camera with this plane (e.g. z=0, world unit)")
    parser.add_argument("--sigma-px", type=float, help="pixel sigma of points without a sigma_px value (px)")
    parser.add_argument("--unit", help="the world unit when the camera files do not state it (e.g. m for KRTD)")
    parser.add_argument("--image-size", metavar="WxH",
                        help="image size (px) for KRTD/OpenCV files without one (default: from the principal point)")


def run(args) -> int:
    import numpy as np

    from photogrammetry.cameras_io import read_camera
    from photogrammetry.commands._points_table import read_points_csv, write_points_csv
    from photogrammetry.multiview import Plane, triangulate_points

    plane = Plane.parse(args.on_plane) if args.on_plane is not None else None
    if args.sigma_px is not None and not args.sigma_px > 0:
        raise InputError(f"--sigma-px {args.sigma_px}: must be > 0 px")
    if not args.out.parent.is_dir():
        raise InputError(f"{args.out}: the folder {args.out.parent} does not exist; create it first")
    size = _size(args.image_size)
    cameras = []
    for spec in args.camera:
        name, _, files = spec.partition("=")
        if not name or not files:
            raise InputError(f"--camera {spec!r}: expected NAME=FILE[,FILE]")
        if name in [c.name for c in cameras]:
            raise InputError(f"--camera {name}: given twice")
        cameras.append(read_camera(name, [f for f in files.split(",") if f], size))
    unit = _common(cameras, "world_unit", "unit", args.unit)
    frame = _common(cameras, "world_frame", "world frame", None)
    obs = read_points_csv(args.points, [c.name for c in cameras], args.sigma_px)
    points = triangulate_points(cameras, obs, plane)
    unit_text = unit or "unstated (the camera files' own unit; give --unit)"
    frame_text = frame or "the cameras' common world frame"
    unsolved = {str(p): str(s) for p, s in zip(points.point_id, points.status) if s not in ("multi-view", "on-plane")}
    side = write_points_csv(args.out, points, frame_text, unit_text, {
        "cameras": {c.name: c.source for c in cameras}, "points_file": str(args.points),
        "plane": str(plane) if plane else None, "sigma_px_default": args.sigma_px})
    counts = {s: int(np.sum(points.status == s)) for s in ("multi-view", "on-plane")}
    on_plane = f", {counts['on-plane']} on the plane {plane}" if plane else ""
    print(f"{len(points.point_id)} points: {counts['multi-view']} from 2+ views{on_plane}")
    if unsolved:
        shown = ", ".join(f"{p} ({s})" for p, s in list(unsolved.items())[:10])
        more = f" and {len(unsolved) - 10} more" if len(unsolved) > 10 else ""
        hint = "" if plane else "; --on-plane intersects one-view points with a plane"
        print(f"{len(unsolved)} unsolved, coordinates left empty: {shown}{more}{hint}")
    solved = points.solved
    if solved.any():
        print(f"reprojection RMS per point: median {np.median(points.rms_px[solved]):.3f} px; world frame "
              f"{frame_text}, unit {unit_text}")
    print(f"wrote {args.out} and {side}")
    return 0


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise InputError(f"--image-size {text!r}: expected WIDTHxHEIGHT in px, e.g. 1920x1080") from exc
    return w, h


def _common(cameras, attr: str, what: str, given: str | None) -> str | None:
    """The one value of ``attr`` the cameras state (``given`` where none does); InputError when they differ."""
    stated = {getattr(c, attr): c.source for c in cameras if getattr(c, attr) is not None}
    if len(stated) > 1:
        raise InputError(f"the cameras are in different {what}s: " + "; ".join(f"{v} ({s})" for v, s in stated.items())
                         + "; bring them into one world frame first")
    if given is not None and stated and given not in stated:
        value, source = next(iter(stated.items()))
        raise InputError(f"--unit {given}: {source} states {what} {value}")
    return next(iter(stated), given)
