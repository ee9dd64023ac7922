"""Stage ``georef``: the trajectory in WGS84 and the output CRS, control/check accuracy, RTK comparison.

Artifacts: ``trajectory.csv`` (+ ``.meta.json``, ``.geojson``, ``.kml``, ``.gpx``), ``accuracy.json``,
``point_residuals.csv``, ``plan_view.png``; with a GNSS log ``rtk/rtk_comparison.json``, ``rtk_errors.csv``,
``rtk_errors.png``. Without a geodetic frame (control in ``local-enu`` or no control at all) only the local
trajectory is written and ``georef.json`` says why.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import shutil
from pathlib import Path

import numpy as np

from georef.accuracy import point_residuals
from georef.exports import export_all, write_json
from georef.gnss.dispatch import read_log
from georef.reports import write_accuracy, write_comparison
from georef.rtk_compare import ClockUndetermined, clock_summary, compare_trajectory
from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.adjustment.coverage import tracked_point_height
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.pipeline.site import check_site_in_output_crs

log = logging.getLogger("stereotrack.georef")


def inputs(config: ProjectConfig) -> dict[str, Path]:
    return {"gnss_log": config.gnss.log} if config.gnss.log is not None else {}


def settings(config: ProjectConfig) -> dict:
    return {"output_crs": config.output.crs, "gnss": config.gnss.__dict__}


def build(ctx: StageContext, out: Path) -> dict:
    config = ctx.config
    trajectories = artifacts.trajectories(ctx)
    _, control, frame = artifacts.observations(ctx)
    local = ctx.artifact("adjust", artifacts.TRAJECTORY_LOCAL)
    shutil.copyfile(local, out / "trajectory_local.csv")
    georeferenced = frame is not None and all(t.frame_label == "local-enu" for t in trajectories)
    info = {"georeferenced": georeferenced, "frame_origin": frame.to_dict() if frame else None}
    if not georeferenced:
        info["reason"] = ("control points are in local-enu (no geodetic origin)" if frame is None
                          else "fewer than 3 usable control points: the frame is the stereo camera's")
        log.warning("trajectory not georeferenced: %s; wrote trajectory_local.csv only", info["reason"])
        (out / "georef.json").write_text(json.dumps(info, indent=1))
        return info
    if not trajectories:
        raise InputError(f"{local}: the adjustment solved no epoch (no person tracked in both cameras at the same "
                         "time, see observe/association.json); check that the videos overlap in time and show the "
                         "person, or tune [tracking]")
    if config.output.crs:
        check_site_in_output_crs(config, frame)
    plane = fit_ground_plane(np.array([cp.coords for cp in control])) if len(control) >= 3 else None
    if config.gnss.log is not None:  # first: its clock estimate times the exports when none is given
        info["rtk"] = _rtk(config, out / "rtk", trajectories, frame)
    t0, t0_source = export_start_time(config, info.get("rtk"))
    paths = export_all(out, trajectories, frame, config.output.crs, t0_utc=t0,
                       extra_metadata={"tracked_point": tracked_point_height(
                           trajectories, plane, artifacts.target_point(ctx)), "t0_utc_source": t0_source})
    info["files"] = sorted(p.name for p in paths.values())
    info["accuracy"] = _accuracy(ctx, out, control, trajectories)
    (out / "georef.json").write_text(json.dumps(info, indent=1))
    return info


def export_start_time(config: ProjectConfig, rtk: dict | None) -> tuple[dt.datetime | None, str | None]:
    """UTC of video t = 0 for the exports' times (GPX, KML, CSV): ``[gnss] video_start_utc`` when given, else
    the RTK comparison's estimate on a UTC log (its σ is in georef/rtk), else None (the exports carry video
    seconds only). Returns the time and where it came from."""
    given = video_start_utc(config)
    if given is not None:
        return given, "[gnss] video_start_utc"
    if rtk and rtk.get("status") != "failed" and rtk.get("video_start_utc"):
        stamp = dt.datetime.fromisoformat(rtk["video_start_utc"].replace("Z", "+00:00"))
        return stamp, f"estimated from the GNSS log (sigma {rtk.get('clock_offset_sigma_s', float('nan')):.3f} s)"
    return None, None


def video_start_utc(config: ProjectConfig) -> dt.datetime | None:
    """UTC time of video t = 0 from ``[gnss] video_start_utc`` (None when not given)."""
    text = config.gnss.video_start_utc
    if text is None:
        return None
    try:
        start = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as exc:
        raise InputError(f"{config.source}: [gnss] video_start_utc = {text!r} is not an ISO time like "
                         "2026-05-04T10:15:00Z") from exc
    if start.tzinfo is None:
        raise InputError(f"{config.source}: [gnss] video_start_utc = {text!r} has no time zone; add Z for UTC")
    return start.astimezone(dt.UTC)


def _accuracy(ctx: StageContext, out: Path, control, trajectories) -> dict:
    surveyed = {cp.id: cp for cp in control}
    rows = [r for r in artifacts.points(ctx) if r["role"] in ("control", "check") and r["id"] in surveyed]
    if not rows:
        return {"n": 0}
    est = np.array([[float(r["e_m"]), float(r["n_m"]), float(r["u_m"])] for r in rows])
    sig = np.array([[float(r["sigma_e_m"]), float(r["sigma_n_m"]), float(r["sigma_u_m"])] for r in rows])
    cov = np.stack([np.diag(s**2) for s in sig]) if np.all(np.isfinite(sig)) else None
    sur = np.array([surveyed[r["id"]].coords for r in rows])
    survey_sigma = np.array([surveyed[r["id"]].sigma_m for r in rows])
    res = point_residuals([r["id"] for r in rows], [r["role"] for r in rows], est, sur, cov, survey_sigma)
    write_accuracy(out, res, sur, trajectories)
    report = json.loads((out / "accuracy.json").read_text())
    return {k: report[k] for k in report if k != "points"}


def _rtk(config: ProjectConfig, out: Path, trajectories, frame) -> dict:
    """The RTK comparison, or — when the clock offset cannot be estimated — a record of why not: the rest of the
    stage (trajectory, exports, accuracy) stands either way, the failure is a warning and is shown in the
    summary and the report (``rtk/rtk_comparison.json`` with ``status: failed``)."""
    gnss = config.gnss
    try:
        log_data = read_log(gnss.log, gpx_track=gnss.gpx_track)
    except InputError as exc:
        raise InputError(f"{exc}; give a valid NMEA, RTKLIB .pos, CSV or GPX log as [gnss] log, or remove the key"
                         ) from exc
    if not trajectories:
        raise InputError(f"{gnss.log}: no trajectory to compare with (no target was tracked in both cameras)")
    start = video_start_utc(config)
    prior = start.timestamp() if start is not None else None
    accel = config.adjustment.motion_sigma_mps2 or 0.5
    extra = {"log": str(gnss.log), "log_counts": log_data.counts(), "log_skipped": log_data.skipped}
    if not any(len(t.t_s) >= 2 for t in trajectories):  # a motion to time the log by needs two epochs of a track
        return _rtk_failed(out, "no track has two or more epochs to compare the log with", extra)
    try:
        comparison = compare_trajectory(trajectories, log_data, frame, clock_offset_s=gnss.clock_offset_s,
                                        lever_arm_up_m=gnss.antenna_height_m,
                                        lever_forward_left_m=(gnss.antenna_forward_m, gnss.antenna_left_m),
                                        lever_sigma_m=gnss.antenna_horizontal_sigma_m,
                                        bias_sigma_m=gnss.position_bias_sigma_m, accel_sigma_mps2=accel,
                                        prior_offset_s=prior,
                                        max_clock_offset_s=gnss.max_clock_offset_s if prior is not None else None)
    except ClockUndetermined as exc:
        return _rtk_failed(out, str(exc), {"clock": clock_summary(exc.estimate), **extra})
    if log_data.time_scale in ("UTC", "GPST"):
        extra[f"video_start_{log_data.time_scale.lower()}"] = _iso(comparison.clock_offset_s)
    if start is not None:  # the video's own clock, as [gnss] video_start_utc says, against the log's
        extra["video_clock_start_utc"] = _iso(start.timestamp())
        extra["video_clock_error_s"] = comparison.clock_offset_s - start.timestamp()
        extra["video_clock_error_scale"] = f"{log_data.time_scale} - UTC"
    write_comparison(out, comparison, extra=extra)
    return {**comparison.summary(), **{k: v for k, v in extra.items() if k.startswith("video_")}}


def _rtk_failed(out: Path, reason: str, extra: dict) -> dict:
    """Record why the RTK comparison was not done (``rtk/rtk_comparison.json``, a warning); the stage stands."""
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "rtk_comparison.json", {"status": "failed", "reason": reason, **extra})
    log.warning("RTK comparison not done: %s", reason)
    return {"status": "failed", "reason": reason}


def _iso(seconds: float) -> str:
    """POSIX-style seconds of the log's time scale as an ISO time, to the millisecond."""
    stamp = dt.datetime.fromtimestamp(seconds, tz=dt.UTC)
    return stamp.isoformat(timespec="milliseconds").replace("+00:00", "Z")
