"""``stereotrack scene render``: render a demo scene folder (videos, calibration, control, RTK, truth)."""

from __future__ import annotations

import argparse
import time

from photogrammetry.commands.demo import PRESET_NAMES  # the scene package loads only when rendering
from photogrammetry.errors import InputError

NAME = "scene"
HELP = "render the embedded demo scene (the paper's courtyard experiment) with exact ground truth"
EXAMPLE = "stereotrack scene render --preset paper-track1 --seed 0 --seconds 20 --out demo_scene"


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
    sub.add_parser("list", help="list the presets")


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size {text!r}: expected WxH, e.g. 1024x768") from None
    return w, h


def run(args: argparse.Namespace) -> int:
    from photogrammetry.scene import PRESETS, render_scene

    if args.scene_command == "list":
        for name, p in PRESETS.items():
            print(f"{name:14s} {p.description}")
        return 0
    if args.scene_command != "render":
        raise InputError("scene: choose an action: `stereotrack scene render ...` or `stereotrack scene list`")
    started = time.perf_counter()
    folder = render_scene(args.preset, args.seed, args.seconds, args.out, args.supersample, args.codec,
                          _size(args.size), progress=lambda msg: print(f"scene: {msg}", flush=True))
    print(f"scene: wrote {folder.root} in {time.perf_counter() - started:.1f} s; "
          f"process it with: stereotrack run {folder.project_toml}")
    return 0
