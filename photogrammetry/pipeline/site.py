"""Checks of the site against the job's coordinate systems (before anything is adjusted or exported)."""

from __future__ import annotations

from georef.crs import parse_crs
from georef.local_frame import LocalFrame
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError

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
