"""The short summary printed at the end of a run, read from the artifacts (never from memory)."""

from __future__ import annotations

import json
from pathlib import Path

from photogrammetry.pipeline.runner import RunSummary


def summary_lines(output: Path, run: RunSummary) -> list[str]:
    output = Path(output)
    lines = ["stages: " + ", ".join(f"{k} {v}" for k, v in run.actions.items()) + f" ({run.seconds:.1f} s)"]
    qc = _json(output / "adjust" / "qc.json")
    if qc:
        traj = qc.get("trajectory") or {}
        lines.append(f"epochs solved: {traj.get('epochs')} ({traj.get('epochs_single_view')} seen by one camera, "
                     f"{traj.get('epochs_left_out')} left out); frame: {qc.get('frame_label')}")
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
            sigma = rtk.get("clock_offset_sigma_s")
            estimated = sigma is not None and sigma == sigma
            how = f"± {sigma:.3f} s, estimated from track {rtk.get('track_id')}" if estimated else "given"
            start = rtk.get("video_start_utc") or rtk.get("video_start_gpst")
            clock = (f"video t = 0 at {start} on the log's clock ({how})" if start
                     else f"clock offset log - video {rtk['clock_offset_s']:.3f} s ({how})")
            lines.append(f"vs RTK: horizontal RMSE {1e3 * h['rmse_m']:.1f} mm, median {1e3 * h['median_m']:.1f} mm "
                         f"(n={h['n']}); {clock}")
        if not geo.get("georeferenced"):
            lines.append("NOT georeferenced: " + geo.get("reason", ""))
    report = output / "report" / "report.html"
    if report.exists():
        lines.append(f"report: {report}")
    traj_csv = output / "georef" / "trajectory.csv"
    if traj_csv.exists():
        lines.append(f"trajectory: {traj_csv}")
    return lines


def print_summary(output: Path, run: RunSummary) -> None:
    for line in summary_lines(output, run):
        print(line)


def _json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None
