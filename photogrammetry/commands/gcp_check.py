"""``stereotrack gcp-check``: read a control-point file and run the sanity checks on it."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.errors import InputError

NAME = "gcp-check"
HELP = "read control points (CSV, OpenSfM gcp_list.txt, GeoJSON) and check them (swaps, duplicates, geometry)"
EXAMPLE = "stereotrack gcp-check survey/gcp.csv --crs EPSG:2100"


def add_arguments(parser) -> None:
    parser.add_argument("file", type=Path, help="control points: .csv, gcp_list.txt or .json/.geojson")
    parser.add_argument("--crs", help="CRS of a CSV file (e.g. EPSG:4979, EPSG:2100, local-enu)")
    parser.add_argument("--origin", help="lat,lon,h_ell of the local frame (GeoJSON local 'location' check)")
    parser.add_argument("--log", type=Path, help="a GNSS log of the site: is it at the points, in their height datum?")
    parser.add_argument("--gpx-track", help="the <trk> of a GPX --log holding several loggers")
    parser.add_argument("--output-crs", help="a CRS the points might be in (named when it fits the --log)")


def run(args) -> int:
    import numpy as np

    from georef.control_io import read_control_csv, read_gcp_list, read_geojson_control
    from georef.local_frame import LocalFrame
    from georef.sanity import check_agreement, check_control_points, enu_of_points, raise_on_errors

    name = args.file.name.lower()
    local = []
    frame = None
    if args.origin:
        try:
            lat, lon, h = (float(v) for v in args.origin.split(","))
        except ValueError as exc:
            raise InputError(f"--origin {args.origin!r}: expected lat,lon,h_ell (degrees, metres)") from exc
        frame = LocalFrame(lat, lon, h)
    if name.endswith((".json", ".geojson")):
        points, local = read_geojson_control(args.file)
    elif name.endswith(".txt"):
        gcp = read_gcp_list(args.file)
        points = list(gcp.points)
        print(f"{args.file}: {len(points)} points, {len(gcp.marks)} image marks in "
              f"{len({m.camera for m in gcp.marks})} images")
    else:
        if not args.crs:
            raise InputError(f"{args.file}: give the CRS of the coordinates with --crs (e.g. EPSG:4979)")
        points = read_control_csv(args.file, args.crs)
    roles = [p.role for p in points]
    print(f"{args.file}: {len(points)} points ({roles.count('control')} control, {roles.count('check')} check), "
          f"CRS {points[0].crs}")
    if points[0].crs != "local-enu":
        _print_wgs84(points)
    findings = check_control_points(points, frame)
    if args.log is not None and points[0].crs != "local-enu":
        from georef.gnss.dispatch import read_log
        from georef.sanity import check_gnss_near_site, check_height_datum, geoid_separation_m

        log = read_log(args.log, gpx_track=args.gpx_track)
        findings += check_gnss_near_site(points, log.lonlath, args.log.name,
                                         alternatives=[args.output_crs] if args.output_crs else [])
        sep = log.geoid_separation_m()
        if sep is None:
            sep = geoid_separation_m(*(float(v) for v in np.nanmedian(log.lonlath[:, :2], axis=0)))
        if not any(f.code == "gnss-far" for f in findings):
            findings += check_height_datum(points, log.lonlath, args.log.name, sep)
    if local:
        enu, frame = enu_of_points(points, frame)
        findings += check_agreement(points, enu, np.array([p.coords for p in local]))
    for f in findings:
        print(f"  {f.severity}: {f.code}: {f.message}")
    raise_on_errors(findings, str(args.file))
    print("ok" if not findings else "ok (with warnings)")
    return 0


def _print_wgs84(points) -> None:
    """Each point's WGS84 position, and whether they lie in the CRS's area of use (the first look at a CRS)."""
    import numpy as np

    from georef.crs import WGS84_3D, make_transform, parse_crs

    crs = parse_crs(points[0].crs)
    lonlath = make_transform(crs, WGS84_3D).forward(np.array([p.coords for p in points]))
    print("  WGS84 (lat, lon, h_ell):")
    for p, (lon, lat, h) in zip(points, lonlath):
        print(f"    {p.id}: {lat:.7f}, {lon:.7f}, {h:.3f} m")
    area = crs.area_of_use
    if area is None:
        print(f"  area of use: {crs.name} states none")
        return
    inside = ((area.south <= lonlath[:, 1]) & (lonlath[:, 1] <= area.north) & (area.west <= lonlath[:, 0])
              & (lonlath[:, 0] <= area.east)) if area.west <= area.east else (
        (area.south <= lonlath[:, 1]) & (lonlath[:, 1] <= area.north)
        & ((lonlath[:, 0] >= area.west) | (lonlath[:, 0] <= area.east)))
    verdict = "all inside" if inside.all() else f"{int((~inside).sum())} of {len(points)} OUTSIDE"
    print(f"  area of use of {crs.name}: {area.name} (lat {area.south:g}..{area.north:g}, lon {area.west:g}.."
          f"{area.east:g}): {verdict}")
