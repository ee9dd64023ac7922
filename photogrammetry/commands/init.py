"""``stereotrack init DIR``: write a commented template project file and the folders it names."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError

NAME = "init"
HELP = "write a commented template project file (project.toml) into a new job folder"
EXAMPLE = "stereotrack init courtyard && $EDITOR courtyard/project.toml"
FOLDERS = ("video", "calib/left", "calib/right", "calib/stereo", "gcp", "rtk")


def add_arguments(parser) -> None:
    parser.add_argument("directory", type=Path, help="job folder to create (may exist)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing project.toml")


def run(args) -> int:
    target = args.directory / "project.toml"
    if target.exists() and not args.force:
        raise InputError(f"{target}: already exists; use --force to overwrite it")
    try:
        for folder in FOLDERS:
            (args.directory / folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{args.directory}: cannot create the job folder ({exc.strerror})") from exc
    template = resources.files("photogrammetry").joinpath("project_template.toml").read_text(encoding="utf-8")
    atomic_write_text(target, template)
    print(f"wrote {target}; put videos in video/, calibration images in calib/, control points in gcp/")
    return 0
