"""``stereotrack scene render|ensemble|list``: render a demo scene or ensemble members (videos, calibration,
control, RTK, truth)."""

from __future__ import annotations

import argparse
import time

from photogrammetry.commands.demo import PRESET_NAMES  # the scene package loads only when rendering
from photogrammetry.errors import InputError

NAME = "scene"
HELP = "render the embedded demo scene (the paper's courtyard experiment) with exact ground truth"
EXAMPLE = "stereotrack scene render --preset paper-track1 --seed 0 --seconds 20 --out demo_scene"
ENSEMBLE_EXAMPLE = "stereotrack scene ensemble --split train --count 4 --out ensemble"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="scene_command", metavar="ACTION")
    render = sub.add_parser("render", help="render a preset into a folder", description="render a preset into a "
                            "folder holding videos, calibration images, control points, an RTK log and the truth",
                            epilog=f"Example:\n  {EXAMPLE}", formatter_class=argparse.RawDescriptionHelpFormatter)
    render.add_argument("--preset", default="paper-track1", choices=sorted(PRESET_NAMES), help="scene to render")
    render.add_argument("--seed", type=int, default=0, help="seed for textures and noise (default 0)")
    render.add_argument("--seconds", type=float, default=20.0, help="clip length in seconds (default 20)")
    render.add_argument("--out", required=True, help="output folder (replaced if it holds an earlier render)")
    render.add_argument("--supersample", type=int, default=2, help="K: K x K rays per pixel (default 2)")
    render.add_argument("--codec", default="mjpg", choices=("mjpg", "ffv1", "h264"),
                        help="video codec (ffv1 = lossless; h264 needs PyAV)")
    render.add_argument("--size", default=None, help="image size WxH, any aspect (default 1024x768)")
    render.add_argument("--timestamps", default=None, action=argparse.BooleanOptionalAction,
                        help="whether the recorder stamps the frames (video/timestamps.csv named in the project); "
                        "--no-timestamps: the project has none and the pipeline estimates the clock offsets "
                        "(default: the preset's choice, see `stereotrack scene list`)")
    render.add_argument("--sync", action="store_true",
                        help="render the preset's synchronised twin: every clock offset and drift 0, frames stamped")
    ens = sub.add_parser("ensemble", help="render randomised ensemble members (train or held-back test split)",
                         description="render members of the scene ensemble: every factor (rig, people, world, "
                         "light, video) drawn at random from the member's split and index; the draw is recorded in "
                         "each member's scene.json. Tune on train, report test.",
                         epilog=f"Example:\n  {ENSEMBLE_EXAMPLE}", formatter_class=argparse.RawDescriptionHelpFormatter)
    ens.add_argument("--split", required=True, choices=("train", "test"), help="which split (test: held back)")
    ens.add_argument("--count", type=int, required=True, help="number of members")
    ens.add_argument("--first", type=int, default=0, help="index of the first member (default 0)")
    ens.add_argument("--kind", default="standard", choices=("standard", "crowd"),
                     help="standard (1-6 people) or crowd (30-50 people, 1280x720)")
    ens.add_argument("--cameras", type=int, default=2, choices=(2, 3, 4),
                     help="cameras per member (default 2; 3 or 4: further cameras around the pair's view, every "
                     "clock free-running, no timestamps)")
    ens.add_argument("--sync", action="store_true",
                     help="render each member's synchronised twin (same member, every clock offset and drift 0)")
    ens.add_argument("--reduced", default=None, metavar="WIDTH,SECONDS",
                     help="render each member's reduced twin (image at most WIDTH px wide, clip at most SECONDS, "
                     "supersample 1) for smoke runs")
    ens.add_argument("--out", required=True, help="folder for the members (one sub-folder each; current ones kept)")
    sub.add_parser("list", help="list the presets")


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size {text!r}: expected WxH, e.g. 1024x768") from None
    return w, h


def _reduced(text: str | None) -> tuple[int, float] | None:
    if text is None:
        return None
    try:
        w, sec = text.split(",")
        return int(w), float(sec)
    except ValueError:
        raise InputError(f"--reduced {text!r}: expected WIDTH,SECONDS, e.g. 480,3") from None


def _ensemble(args: argparse.Namespace) -> int:
    from photogrammetry.scene.members import member_specs, render_members

    specs = member_specs(args.split, args.count, args.first, args.kind, _reduced(args.reduced), args.cameras,
                         args.sync)
    started = time.perf_counter()
    for m in render_members(specs, args.out, progress=lambda msg: print(f"scene: {msg}", flush=True)):
        how = f"rendered in {m.seconds:.0f} s" if m.rendered else "current, kept"
        print(f"scene: {m.spec.name} {how}: {m.spec.description}", flush=True)
    print(f"scene: {len(specs)} members in {args.out} ({time.perf_counter() - started:.0f} s); process one with: "
          f"stereotrack run {args.out}/{specs[0].name}/project.toml")
    return 0


def run(args: argparse.Namespace) -> int:
    from photogrammetry.scene import PRESETS, render_scene

    if args.scene_command == "ensemble":
        return _ensemble(args)
    if args.scene_command == "list":
        for name, p in PRESETS.items():
            stamps = "timestamps" if p.timestamps else "no timestamps"
            n = len(p.rig_cameras) + len(p.extra_cameras)
            print(f"{name:14s} {p.description} [{n} camera{'' if n == 1 else 's'}, {stamps}]")
        return 0
    if args.scene_command != "render":
        raise InputError("scene: choose an action: `stereotrack scene render ...`, `stereotrack scene ensemble ...` "
                         "or `stereotrack scene list`")
    started = time.perf_counter()
    folder = render_scene(args.preset, args.seed, args.seconds, args.out, args.supersample, args.codec,
                          _size(args.size), progress=lambda msg: print(f"scene: {msg}", flush=True),
                          timestamps=args.timestamps, sync=args.sync)
    print(f"scene: wrote {folder.root} in {time.perf_counter() - started:.1f} s; "
          f"process it with: stereotrack run {folder.project_toml}")
    return 0
