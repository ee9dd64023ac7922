"""``stereotrack live project.toml``: track and estimate positions as the cameras' streams arrive."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.errors import InputError

NAME = "live"
HELP = ("track people as each camera's stream arrives (a file played at its frame rate or any URL OpenCV opens) and "
        "estimate their georeferenced positions with sigma at once, over the cameras of a finished run; a live page "
        "shows them; on stop the run's artifacts from the live estimates and a comparison with a batch re-run")
EXAMPLE = "stereotrack live courtyard/project.toml --source left=rtsp://cam1/stream --source right=rtsp://cam2/stream"


def add_arguments(parser) -> None:
    parser.add_argument("project", type=Path, help="project file (TOML) of a finished `stereotrack run`")
    parser.add_argument("--source", action="append", default=[], metavar="NAME=URL_OR_FILE",
                        help="camera NAME's stream (repeat per camera; default: the project's video of that camera)")
    parser.add_argument("--run", type=Path, help="the finished run's folder (default: [project] output)")
    parser.add_argument("--out", type=Path, help="where the live results go (default: <run folder>/live)")
    parser.add_argument("--fast", action="store_true", help="read files as fast as they decode instead of at their "
                        "frame rate")
    parser.add_argument("--no-page", action="store_true", help="no live page")
    parser.add_argument("--port", type=int, default=0, help="the live page's local port (default: a free one)")
    parser.add_argument("--no-record", action="store_true", help="keep no frames (and so no batch comparison)")
    parser.add_argument("--no-batch", action="store_true", help="record, but skip the batch re-run on stop")
    parser.add_argument("--quiet", action="store_true", help="no JSON lines on stdout")
    parser.add_argument("--window", type=float, default=4.0, metavar="S",
                        help="association window (s, default 4)")
    parser.add_argument("--lag", type=float, default=2.0, metavar="S", help="smoother lag (s, default 2)")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: when every "
                        "stream has ended, or Ctrl-C)")


def parse_sources(items: list[str]) -> dict[str, str]:
    """``NAME=URL_OR_FILE`` items → {NAME: source}; InputError on a malformed or repeated one."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, source = item.partition("=")
        if not sep or not name or not source:
            raise InputError(f"live --source {item!r}: expected NAME=URL_OR_FILE (e.g. left=rtsp://cam1/stream)")
        if name in out:
            raise InputError(f"live --source: camera {name!r} given twice")
        out[name] = source
    return out


def run(args) -> int:
    from photogrammetry.config import load_config
    from photogrammetry.live.app import LiveOptions, run_live

    if args.window <= 0 or args.lag <= 0 or (args.duration is not None and args.duration <= 0):
        raise InputError(f"live: --window, --lag and --duration must be > 0 s (got {args.window}, {args.lag}, "
                         f"{args.duration})")
    config = load_config(args.project)
    run_dir = args.run or config.project.output
    out = args.out or Path(run_dir) / "live"
    options = LiveOptions(sources=parse_sources(args.source), realtime=not args.fast, page=not args.no_page,
                          port=args.port, record=not args.no_record, batch=not args.no_batch,
                          window_s=args.window, lag_s=args.lag, emit=not args.quiet, duration_s=args.duration)
    summary = run_live(config, out, options, run_dir)
    latency = summary["latency_ms"]
    lines = [f"live: {summary['epochs']} epochs, {summary['positions']} positions in {summary['wall_s']:.1f} s"]
    if latency.get("n"):
        lines.append(f"latency frame to position: median {latency['median']:.0f} ms, p95 {latency['p95']:.0f} ms")
    for name, cam in summary["streams"].items():
        lines.append(f"  {name}: {cam.get('frames', 0)} frames, {cam.get('lost_frames', 0)} lost in "
                     f"{cam.get('gaps', 0)} gap(s); {cam.get('ended', '')}")
    comparison = summary.get("comparison")
    if comparison and comparison.get("matched"):
        lines.append(f"vs batch re-run: {comparison['matched']} epochs, horizontal difference median "
                     f"{1e3 * comparison['dh_median_m']:.1f} mm, {100 * comparison['within_batch_sigma']:.0f} % "
                     "within the batch's 1 sigma")
    lines.append(f"results: {out}")
    print("\n".join(lines), flush=True)
    return 0
