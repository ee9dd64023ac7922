"""``stereotrack run project.toml``: the whole job, resumable."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.pipeline import STAGE_NAMES

NAME = "run"
HELP = "run the whole job: calibrate, track, observe, adjust, georef, report (finished stages are reused)"
EXAMPLE = "stereotrack run courtyard/project.toml --from adjust"


def add_arguments(parser) -> None:
    parser.add_argument("project", type=Path, help="project file (TOML)")
    parser.add_argument("--from", dest="from_stage", choices=STAGE_NAMES, help="redo this stage and every later one")
    parser.add_argument("--force", action="store_true", help="redo every stage")
    parser.add_argument("--out", type=Path, help="output folder (default: [project] output)")


def run(args) -> int:
    from photogrammetry.config import load_config
    from photogrammetry.pipeline.stages import run_project
    from photogrammetry.pipeline.summary import print_summary

    config = load_config(args.project)
    summary = run_project(config, from_stage=args.from_stage, force=args.force, output=args.out)
    print_summary(args.out or config.project.output, summary)
    return 0
