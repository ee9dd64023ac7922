"""The site's control points in the job's local frame, and checks of the site against its coordinate systems
(before anything is adjusted or exported)."""

from __future__ import annotations

import logging

from georef.control_io import read_control_csv
from georef.crs import LOCAL_ENU, parse_crs
from georef.local_frame import LocalFrame, local_control_points
from georef.sanity import Finding, check_control_points, enu_of_points, raise_on_errors
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.points import ControlPoint

AREA_MARGIN_DEG = 1.0  # tolerance around a CRS's area of use (a site just across a border is still fine)


def check_site_in_output_crs(config: ProjectConfig, frame: LocalFrame) -> None:
    """The output CRS must be known and cover the site (a site outside it: lat/lon swapped, or the wrong CRS)."""
    if config.output.crs is None:
        return
    key = f"{config.source}: [output] crs"
    crs = parse_crs(config.output.crs, key)
    area = crs.area_of_use
    if area is None:
        return
    lat, lon, margin = frame.lat_deg, frame.lon_deg, AREA_MARGIN_DEG
    west, east = area.west - margin, area.east + margin
    inside_lon = west <= lon <= east if area.west <= area.east else (lon >= west or lon <= east)  # across 180°
    if not (area.south - margin <= lat <= area.north + margin and inside_lon):
        points = config.control.points if config.control is not None else key
        bounds = f"lat {area.south:g}..{area.north:g}, lon {area.west:g}..{area.east:g}"
        raise InputError(f"{points}: the control points lie at lat {lat:.5f}, lon {lon:.5f}, outside the area of "
                         f"use of [output] crs {config.output.crs} ({bounds}); are the lat/lon columns swapped, "
                         "or is a CRS wrong?")


def control_points_local(config: ProjectConfig, log: logging.Logger
                         ) -> tuple[list[ControlPoint], LocalFrame | None, list[Finding]]:
    """The project's control points in the local ENU frame anchored at their mean (m), that frame (None when
    they are given in ``local-enu``) and the checks' warnings (logged on ``log``); raises InputError on a
    check's error (swapped columns, duplicates, a CRS that does not fit)."""
    section = config.control
    points = read_control_csv(section.points, section.crs)
    if section.crs == LOCAL_ENU:
        return points, None, []
    findings = check_control_points(points)
    for f in findings:
        if f.severity != "error":
            log.warning("%s: %s", section.points, f.message)
    raise_on_errors(findings, str(section.points))
    _, frame = enu_of_points(points)
    return local_control_points(points, frame), frame, [f for f in findings if f.severity != "error"]
