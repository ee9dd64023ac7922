"""The short summary printed at the end of a run, read from the artifacts (never from memory)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from photogrammetry.observe.clock_lag import clock_text as _camera_clock_line
from photogrammetry.pipeline.runner import RunSummary


def epoch_counts(output: Path) -> dict | None:
    """The epoch counts shown to the user, each read from the file that holds those epochs (None before adjust).

    Principle: a count on screen is a count of rows in an artifact, never a counter kept beside it (a counter
    of one of the solves said "0 left out" while 71 one-camera epochs had been dropped before it).
    ``solved``/``single_view``: rows of ``adjust/trajectory_local.csv`` (all / seen by one camera);
    ``left_out``: the epochs named in ``adjust/qc.json``'s three lists (one camera, no prior:
    ``epochs_left_out``; too far from a two-camera epoch: ``single_view_left_out``; σ above the limit:
    ``single_view_useless``), with the per-reason counts in ``left_out_by_reason``.
    """
    output = Path(output)
    qc = _json(output / "adjust" / "qc.json")
    traj = output / "adjust" / "trajectory_local.csv"
    if qc is None or not traj.exists():
        return None
    with traj.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    reasons = {"no prior (one camera)": len(qc.get("epochs_left_out") or []),
               "far from a two-camera epoch": len(qc.get("single_view_left_out") or []),
               "sigma above single_view_max_sigma_m": len(qc.get("single_view_useless") or [])}
    return {"solved": len(rows), "single_view": sum(r.get("n_views") == "1" for r in rows),
            "left_out": sum(reasons.values()), "left_out_by_reason": {k: v for k, v in reasons.items() if v},
            "tracks": len({r["track_id"] for r in rows})}


def identity_cuts_text(output: Path) -> str | None:
    """One line on the tracks cut before the adjustment (``observe/association.json``: jumps, switches, glitch
    rows dropped; ``photogrammetry.observe.jumps`` / ``switches``), None when nothing was cut."""
    assoc = _json(Path(output) / "observe" / "association.json") or {}
    jumps = assoc.get("jumps") or {}
    n_jump, n_switch = len(jumps.get("cuts") or []), len(assoc.get("switch_cuts") or [])
    glitches = sum((jumps.get("glitch_rows") or {}).values())
    if not (n_jump or n_switch or glitches):
        return None
    return (f"tracks cut before the adjustment: {n_jump} at a jump farther than a walker moves, {n_switch} "
            f"more in matched pairs (a switch of person, or where the partner jumped), {glitches} glitch row(s) "
            "dropped (observe/association.json)")


def camera_clock_lines(output: Path) -> list[str]:
    """One line per camera on the clock offset the observe stage estimated against the first camera without a
    timestamps file (``observe/association.json`` ``clocks``, or ``clock`` of the second camera with two;
    ``photogrammetry.observe.clock_lag``); none with a timestamps file."""
    assoc = _json(Path(output) / "observe" / "association.json") or {}
    clocks = assoc.get("clocks") or {"right": assoc.get("clock")}  # written before the per-camera key
    untimed = set(assoc.get("untimed_cameras") or ())
    return [t for t in (_camera_clock_line(c, name, name in untimed) for name, c in clocks.items()) if t]


def summary_lines(output: Path, run: RunSummary) -> list[str]:
    output = Path(output)
    lines = ["stages: " + ", ".join(f"{k} {v}" for k, v in run.actions.items()) + f" ({run.seconds:.1f} s)"]
    qc = _json(output / "adjust" / "qc.json")
    counts = epoch_counts(output)
    if qc and counts:
        why = ", ".join(f"{n} {k}" for k, n in counts["left_out_by_reason"].items())
        lines.append(f"epochs solved: {counts['solved']} ({counts['single_view']} seen by one camera, "
                     f"{counts['left_out']} left out{': ' + why if why else ''}); frame: {qc.get('frame_label')}")
        for text in (identity_cuts_text(output), *camera_clock_lines(output)):
            if text:
                lines.append(text)
        variance = qc.get("variance_factor") or {}
        if variance.get("status") in ("too large", "too small"):
            lines.append("ATTENTION: " + variance_text(variance))
    geo = _json(output / "georef" / "georef.json")
    if geo:
        acc = geo.get("accuracy") or {}
        for role in ("control", "check"):
            s = acc.get(role)
            if s:
                lines.append(f"{role} points: n={s['n']} RMSE horizontal {1e3 * s['rmse_horizontal_m']:.1f} mm, "
                             f"3D {1e3 * s['rmse_3d_m']:.1f} mm, CE90 {1e3 * s['ce90_m']:.1f} mm")
        rtk = geo.get("rtk")
        if rtk and rtk.get("status") == "failed":
            lines.append(f"vs RTK: NOT compared: {rtk.get('reason')}")
        elif rtk:
            h = rtk["horizontal"]
            lines.append(f"vs RTK: horizontal RMSE {length_text(h['rmse_m'])}, median {length_text(h['median_m'])} "
                         f"(n={h['n']}); {clock_text(rtk)}")
        if not geo.get("georeferenced"):
            lines.append("NOT georeferenced: " + geo.get("reason", ""))
    report = output / "report" / "report.html"
    if report.exists():
        lines.append(f"report: {report}")
    traj_csv = output / "georef" / "trajectory.csv"
    if traj_csv.exists():
        lines.append(f"trajectory: {traj_csv}")
    return lines


def variance_text(variance: dict) -> str:
    """One sentence on the trajectory's σ0 test (``qc.json`` ``variance_factor``)."""
    lo, hi = variance["interval"]
    text = (f"trajectory sigma0 = {variance['sigma0']:.2f} is outside its chi-square interval {lo:.2f}..{hi:.2f} "
            f"(r = {variance['redundancy']}, alpha = {variance['alpha']:g}): the stated sigma do not fit the residuals")
    if variance.get("applied"):
        return text + f"; every position covariance was scaled by sigma0^2 (sigma x {variance['factor']:.2f})"
    if variance["status"] == "too large":
        return text + (f"; the covariances are as solved (set [adjustment] scale_by_sigma0 = true to scale them by "
                       f"sigma0^2, i.e. sigma x {variance['sigma0']:.2f}); compare with an independent check")
    return text + "; sigma are likely too large (not scaled down)"


def clock_text(rtk: dict) -> str:
    """The video's clock against the log's: the time of video t = 0 on the log's time scale with its σ, and
    the video clock's own error when ``[gnss] video_start_utc`` gave one (never raw POSIX seconds)."""
    sigma = rtk.get("clock_offset_sigma_s")
    estimated = sigma is not None and sigma == sigma
    how = f"± {sigma:.3f} s, estimated from track {rtk.get('track_id')}" if estimated else "given"
    if rtk.get("video_start_utc"):
        text = f"video t = 0 at {rtk['video_start_utc']} UTC ({how})"
    elif rtk.get("video_start_gpst"):
        text = f"video t = 0 at {rtk['video_start_gpst']} GPST ({how})"
    else:
        text = f"video t = 0 at {rtk['clock_offset_s']:.3f} s on the log's time of day ({how})"
    if rtk.get("video_clock_error_s") is not None:
        err = rtk["video_clock_error_s"]
        text += (f"; the video clock (t = 0 at {rtk['video_clock_start_utc']}) is {abs(err):.3f} s "
                 f"{'behind' if err >= 0 else 'ahead of'} the log ({rtk.get('video_clock_error_scale')})")
    return text


def length_text(metres: float) -> str:
    """A length with the unit that shows it: mm below 1 cm (with 0.1 mm), cm below 1 m, else m."""
    if metres is None or metres != metres:
        return "n/a"
    if abs(metres) < 0.01:
        return f"{1e3 * metres:.1f} mm"
    if abs(metres) < 1.0:
        return f"{1e2 * metres:.1f} cm"
    return f"{metres:.3f} m"


def print_summary(output: Path, run: RunSummary) -> None:
    for line in summary_lines(output, run):
        print(line)


def _json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None
