"""``stereotrack mark project.toml``: mark control points in each camera in a local browser page; review a run."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.errors import InputError

NAME = "mark"
HELP = ("mark the control points in each camera's frame in a local browser page (sub-pixel target centres, "
        "predicted positions, swapped ids flagged) and review a run's residuals; or draw eval-trackers' boxes")
EXAMPLE = "stereotrack mark courtyard/project.toml --calibrate"


def add_arguments(parser) -> None:
    parser.add_argument("project", type=Path, nargs="?", help="project file (TOML); its [control] marks file is "
                        "what Save writes")
    parser.add_argument("--out", type=Path, help="the run's output folder (calibration, review; default: [project] "
                        "output)")
    parser.add_argument("--calibrate", action="store_true", help="run the calibrate stage first when it is not "
                        "current, so points are predicted through the calibrated cameras")
    parser.add_argument("--frame", type=int, default=None, metavar="N", help="show frame N of each video (default: "
                        "the temporal median of frames spread over it: the empty scene where people move)")
    parser.add_argument("--box", type=Path, metavar="VIDEO", help="box mode: draw eval-trackers' initial boxes on "
                        "a frame of VIDEO (--frame, default 0) instead of marking a project")
    parser.add_argument("--box-out", type=Path, metavar="FILE", help="box mode: where Save writes the boxes (default "
                        "VIDEO's name + .bbox.txt beside it); eval-trackers reads it as --bbox @FILE")
    parser.add_argument("--port", type=int, default=0, help="local port (default: a free one)")


def run(args) -> int:
    from photogrammetry.marking.server import MarkingServer

    if args.box is not None:
        from photogrammetry.marking.session import BoxSession

        if not args.box.is_file():
            raise InputError(f"{args.box}: video not found (mark --box VIDEO)")
        out = args.box_out or args.box.with_name(args.box.name + ".bbox.txt")
        session = BoxSession(args.box, args.frame or 0, out)
    else:
        if args.project is None:
            raise InputError("mark: give the project file (stereotrack mark project.toml), or --box VIDEO")
        session = _marking_session(args)
    server = MarkingServer(session, port=args.port)
    print(f"open {server.url}\n(loopback only; Ctrl+C ends the page; nothing is written until Save)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


def _marking_session(args):
    from photogrammetry.config import load_config
    from photogrammetry.marking.session import MarkingSession

    config = load_config(args.project, require_marks=False)
    if args.calibrate:
        from dataclasses import replace

        from photogrammetry.pipeline.runner import run_stages
        from photogrammetry.pipeline.stages import STAGES

        if args.out is not None:
            config = replace(config, project=replace(config.project, output=args.out.resolve()))
        run_stages(config, [s for s in STAGES if s.name == "calibrate"])
    return MarkingSession(config, args.out)
