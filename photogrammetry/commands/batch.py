"""``stereotrack batch A/project.toml B/project.toml …``: many sequences on a Dask cluster, one batch report."""

from __future__ import annotations

from pathlib import Path

NAME = "batch"
HELP = ("run many sequences (project files) on a Dask cluster: one calibration per rig, cameras tracked in "
        "parallel, resumable; a batch report (HTML, JSON, CSV) with each sequence's accuracy or failure")
EXAMPLE = "stereotrack batch site/day*/project.toml --workers 2 --report batch_report"


def add_arguments(parser) -> None:
    parser.add_argument("projects", type=Path, nargs="+", help="project files (TOML), one per sequence")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (tcp://host:8786); "
                        "default: a local cluster")
    parser.add_argument("--workers", type=int, default=2, help="local cluster's worker processes (default 2)")
    parser.add_argument("--out", type=Path, metavar="DIR", help="each sequence's output in DIR/<name> (default: its "
                        "project's [project] output)")
    parser.add_argument("--report", type=Path, default=Path("batch_report"), metavar="DIR",
                        help="where batch.html, batch.json and batch.csv go (default batch_report)")


def run(args) -> int:
    from photogrammetry.batch.report import write_batch_report
    from photogrammetry.batch.runner import run_batch
    from photogrammetry.errors import InputError

    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: give 1 or more")

    def done(record: dict) -> None:
        line = "ok" if record["status"] == "ok" else f"FAILED: {record['reason']}"
        print(f"{record['name']}: {line} ({record['seconds']:.1f} s)", flush=True)

    batch = run_batch(args.projects, args.out, args.scheduler, args.workers, on_done=done)
    paths = write_batch_report(batch, args.report)
    failed = sum(r["status"] != "ok" for r in batch["sequences"])
    print(f"{len(batch['sequences']) - failed} done, {failed} failed in {batch['seconds']:.1f} s; report: "
          f"{paths['html']}")
    return 1 if failed else 0
