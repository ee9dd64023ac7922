"""``stereotrack check project.toml``: validate a project file and list what it names."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.config import load_config

NAME = "check"
HELP = ("validate a project file and read every input file it names (control points, marks, timestamps, GNSS "
        "log, CRS plausibility) without running anything")
EXAMPLE = "stereotrack check courtyard/project.toml"


def add_arguments(parser) -> None:
    parser.add_argument("project", type=Path, help="project file (TOML)")


def run(args) -> int:
    config = load_config(args.project)
    print(f"project {config.project.name!r}: output -> {config.project.output}")
    for name, cam in config.cameras.items():
        kind = cam.calibration_kind()
        extra = f" ({len(cam.calibration_images())} images)" if kind == "images" else ""
        print(f"  camera {name}: video {cam.video}; calibration {kind}{extra}")
    if config.control is not None:
        print(f"  control points {config.control.points} [{config.control.crs}], marks {config.control.marks}")
    if config.gnss.log is not None:
        print(f"  GNSS log {config.gnss.log}")
    from photogrammetry.pipeline.preflight import preflight

    findings = preflight(config)
    for f in findings:
        print(f"  {f.severity}: {f.message}")
    print("ok" if not findings else f"ok, {len(findings)} warning(s)")
    return 0
