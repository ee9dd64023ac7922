"""``stereotrack rtk-compare``: compare a trajectory, or a GNSS log, with a GNSS (RTK) log."""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path

from photogrammetry.errors import InputError

NAME = "rtk-compare"
HELP = "compare a trajectory.csv (or a GNSS log) with a GNSS RTK log: clock offset, lever arm, error statistics"
EXAMPLE = "stereotrack rtk-compare --trajectory out/trajectory.csv --log rtk/rtk.nmea --out out/rtk"


def add_arguments(parser) -> None:
    parser.add_argument("--log", type=Path, required=True, help="GNSS log (NMEA, RTKLIB .pos, CSV or GPX)")
    parser.add_argument("--gpx-track", help="the <trk> name to read from a GPX --log holding several loggers")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--trajectory", type=Path, help="trajectory.csv to test against --log (video clock)")
    src.add_argument("--reference", type=Path, help="reference GNSS log to test --log against (same clock)")
    parser.add_argument("--out", type=Path, required=True, help="output folder for the report files")
    parser.add_argument("--track", type=int, help="track id in the trajectory (default: the one that carries the "
                                                  "antenna, chosen with the clock offset; the longest with "
                                                  "--clock-offset)")
    parser.add_argument("--quality", nargs="+", metavar="Q",
                        help="keep only these fix qualities of --log (e.g. rtk-fixed rtk-float)")
    parser.add_argument("--clock-offset", type=float, help="t_log - t_trajectory in s, used as given (0 means zero; "
                                                           "default: estimated)")
    parser.add_argument("--position-bias-sigma", type=float,
                        help="how well trajectory and log agree horizontally apart from the antenna offset, m "
                             "(default: unknown; then only changes of speed and direction carry the clock)")
    parser.add_argument("--video-start-utc", help="UTC time of video t = 0 (ISO 8601), centre of the offset search")
    parser.add_argument("--max-clock-offset", type=float, default=30.0,
                        help="with --video-start-utc: search the clock offset within this many seconds of it")
    parser.add_argument("--lever-arm-up", type=float, help="antenna height above the tracked point, m "
                                                           "(default: estimated for --trajectory, 0 for --reference)")
    parser.add_argument("--antenna-forward", type=float, default=0.0,
                        help="antenna ahead of the tracked point along the motion, m (backpack: negative)")
    parser.add_argument("--antenna-left", type=float, default=0.0, help="antenna left of the tracked point, m")
    parser.add_argument("--antenna-horizontal-sigma", type=float, default=0.1,
                        help="how well --antenna-forward/--antenna-left are known, m")
    parser.add_argument("--interpolate", action="store_true",
                        help="with --reference: interpolate the reference instead of matching epochs exactly")
    parser.add_argument("--max-gap", type=float, default=1.0, help="largest reference gap to interpolate across, s")


def run(args) -> int:
    import numpy as np

    from georef.exports import read_trajectory_csv
    from georef.gnss import read_log, select_quality
    from georef.gnss.clock import offset_text
    from georef.reports import write_comparison
    from georef.rtk_compare import compare_logs, compare_trajectory

    if args.antenna_horizontal_sigma <= 0:
        raise InputError(f"--antenna-horizontal-sigma {args.antenna_horizontal_sigma}: must be positive (metres)")
    if args.position_bias_sigma is not None and args.position_bias_sigma <= 0:
        raise InputError(f"--position-bias-sigma {args.position_bias_sigma}: must be positive (metres)")
    log = read_log(args.log, gpx_track=args.gpx_track)
    print(f"{args.log}: {len(log)} epochs {log.counts()} ({log.time_scale}); skipped "
          + (", ".join(f"{k} {v}" for k, v in log.skipped.items() if v) or "none"))
    if args.quality:
        log = select_quality(log, tuple(args.quality))
        if len(log) == 0:
            raise InputError(f"{args.log}: no epochs with quality {' '.join(args.quality)}")
    if args.reference is not None:
        ref = read_log(args.reference)
        cmp = compare_logs(log, ref, interpolate=args.interpolate, max_gap_s=args.max_gap,
                           clock_offset_s=args.clock_offset,
                           lever_arm_up_m=args.lever_arm_up if args.lever_arm_up is not None else 0.0)
        extra = {"tested": str(args.log), "reference": str(args.reference)}
    else:
        trajectories, frame = read_trajectory_csv(args.trajectory)
        if args.track is not None:
            chosen = [t for t in trajectories if t.track_id == args.track]
            if not chosen:
                raise InputError(f"{args.trajectory}: no track {args.track}; tracks are "
                                 f"{[t.track_id for t in trajectories]}")
            candidates = chosen
        else:
            candidates = trajectories
        cmp = compare_trajectory(candidates, log, frame, clock_offset_s=args.clock_offset,
                                 lever_arm_up_m=args.lever_arm_up, max_gap_s=args.max_gap,
                                 prior_offset_s=_utc_seconds(args.video_start_utc) if args.video_start_utc else None,
                                 max_clock_offset_s=args.max_clock_offset,
                                 lever_forward_left_m=(args.antenna_forward, args.antenna_left),
                                 lever_sigma_m=args.antenna_horizontal_sigma,
                                 bias_sigma_m=args.position_bias_sigma)
        extra = {"tested": f"{args.trajectory} track {cmp.track_id}", "reference": str(args.log)}
    paths = write_comparison(args.out, cmp, extra)
    h, v = cmp.horizontal, cmp.vertical
    sigma = f" ± {cmp.clock_offset_sigma_s:.4f}" if np.isfinite(cmp.clock_offset_sigma_s) else ""
    track = f" (track {cmp.track_id})" if cmp.track_id >= 0 else ""
    clock = (f"{offset_text(cmp.clock_offset_s)} on the log's clock{sigma} s" if abs(cmp.clock_offset_s) > 1e8
             else f"clock offset log - video {cmp.clock_offset_s:.4f}{sigma} s")  # a time, never POSIX seconds
    print(f"{clock}{track}, lever arm up {cmp.lever_arm_up_m:.3f} m, {h.n} epochs compared ({cmp.n_unmatched} "
          "unmatched)")
    fwd, left = cmp.lever_forward_left_estimate_m
    if np.isfinite(fwd):
        print(f"  antenna offset fitted with the clock (not applied): forward {fwd:+.3f} m, left {left:+.3f} m")
    for q, (hq, vq) in [*cmp.by_quality.items(), ("all", (h, v))]:
        print(f"  {q:10s} n={hq.n:5d}  {error_row(hq, vq)}")
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def error_row(h, v) -> str:
    """One row of error statistics in the unit that shows them: mm (0.1 mm) when every value is below 1 cm
    (an RTK-against-RTK check), else m with mm resolution."""
    values = [h.rmse_m, h.median_m, h.p95_m, h.max_m, v.rmse_m, v.median_m, v.p95_m]
    finite = [abs(x) for x in values if math.isfinite(x)]
    scale, unit, fmt = (1e3, "mm", ".1f") if finite and max(finite) < 0.01 else (1.0, "m", ".3f")

    def f(x: float) -> str:
        return format(x * scale, fmt)

    return (f"horizontal RMSE {f(h.rmse_m)} median {f(h.median_m)} p95 {f(h.p95_m)} max {f(h.max_m)} {unit} | "
            f"vertical RMSE {f(v.rmse_m)} median {f(v.median_m)} p95 {f(v.p95_m)} {unit}")


def _utc_seconds(text: str) -> float:
    try:
        stamp = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as exc:
        raise InputError(f"--video-start-utc {text!r}: expected ISO 8601, e.g. 2014-06-12T10:00:00Z") from exc
    return (stamp if stamp.tzinfo else stamp.replace(tzinfo=dt.UTC)).timestamp()
