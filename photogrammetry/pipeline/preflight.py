"""Read and validate every input file of a job before the long stages run (``stereotrack check``, ``run``).

Principle: a mistake that a few seconds of reading can find must not cost the minutes of tracking before the
stage that would find it. Checked here, each as the stage itself would check it (same messages): the board spec;
the tracker settings of [tracking]; each video opens and decodes a frame; the control points (columns, values,
CRS area of use, duplicates, swapped axes, geometry) and their marks (camera names, ids); the timestamps file
(header, numbers); the GNSS log (readable, recorded at the site, heights in the control points' datum); the
output CRS covering the site. Errors raise one InputError line naming the file and the fix; warnings are returned
as :class:`georef.sanity.Finding`.
"""

from __future__ import annotations

import numpy as np

from georef.control_io import read_control_csv, read_marks_csv
from georef.crs import LOCAL_ENU
from georef.gnss.dispatch import read_log
from georef.gnss.log import GnssLog
from georef.sanity import (
    Finding,
    check_control_points,
    check_gnss_near_site,
    check_height_datum,
    enu_of_points,
    geoid_separation_m,
    raise_on_errors,
)
from photogrammetry.calibration.boards import parse_board
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.pipeline.site import check_site_in_output_crs
from photogrammetry.pipeline.stage_track import tracker_settings
from photogrammetry.pipeline.timestamps import frame_times
from photogrammetry.points import ControlPoint


def preflight(config: ProjectConfig) -> list[Finding]:
    """Validate every input file of ``config`` (the module docstring's list); returns the warnings."""
    try:
        parse_board(config.board.spec)
    except InputError as exc:
        raise InputError(f"{config.source}: [board] spec: {exc}") from exc
    tracker_settings(config.tracking, config.source)  # [tracking]'s tracker settings, by name and type
    for cam in config.cameras.values():
        _probe_video(cam.video)
    findings: list[Finding] = []
    points = _control(config, findings)
    if config.stereo.timestamps is not None:
        for name in config.camera_names:
            frame_times(config, name, 0, 0.0)  # header and numbers (the frame count is the track stage's)
    if config.gnss.log is not None:  # before the output CRS: the log names the likely cause
        log = read_gnss_log(config)
        if points and points[0].crs != LOCAL_ENU:
            findings += gnss_findings(config, points, log)
    if points and points[0].crs != LOCAL_ENU:
        check_site_in_output_crs(config, enu_of_points(points)[1])
    return findings


def _probe_video(path) -> None:
    """Open the video and decode its first frame (the track stage's reader and messages)."""
    from tracking.errors import InputError as TrackingInputError
    from tracking.video import VideoReader

    try:
        VideoReader(str(path)).close()
    except TrackingInputError as exc:
        raise InputError(str(exc)) from exc


def read_gnss_log(config: ProjectConfig) -> GnssLog:
    """The project's GNSS log; an unreadable one raises the georef stage's message."""
    try:
        return read_log(config.gnss.log, gpx_track=config.gnss.gpx_track)
    except InputError as exc:
        raise InputError(f"{exc}; give a valid NMEA, RTKLIB .pos, CSV or GPX log as [gnss] log, or remove the key"
                         ) from exc


def gnss_findings(config: ProjectConfig, points: list[ControlPoint], log: GnssLog) -> list[Finding]:
    """The GNSS log against the control points: recorded at the site (error), heights in one datum."""
    name = config.gnss.log.name
    alternatives = [config.output.crs] if config.output.crs else []
    far = check_gnss_near_site(points, log.lonlath, name, alternatives=alternatives)
    raise_on_errors(far, f"{config.control.points}")
    sep = log.geoid_separation_m()
    if sep is None and len(log):
        lon, lat = np.nanmedian(log.lonlath[:, :2], axis=0)
        sep = geoid_separation_m(float(lon), float(lat))
    height = check_height_datum(points, log.lonlath, name, sep)
    raise_on_errors(height, f"{config.control.points}")
    return height


def _control(config: ProjectConfig, findings: list[Finding]) -> list[ControlPoint]:
    section = config.control
    if section is None:
        return []
    points = read_control_csv(section.points, section.crs)
    if section.crs != LOCAL_ENU:
        found = check_control_points(points)
        raise_on_errors(found, str(section.points))
        findings += [f for f in found if f.severity != "error"]
    names = config.camera_names
    marks = read_marks_csv(section.marks)
    unknown_cams = sorted({m.camera for m in marks} - set(names))
    if unknown_cams:
        raise InputError(f"{section.marks}: camera(s) {unknown_cams} are not in [cameras] ({list(names)}); "
                         "rename them in the marks file or add a [cameras.NAME] section")
    unknown_ids = sorted({m.id for m in marks} - {p.id for p in points})
    if unknown_ids:
        raise InputError(f"{section.marks}: mark(s) of {unknown_ids} have no surveyed point in "
                         f"{section.points}; fix the ids or add the points")
    return points
