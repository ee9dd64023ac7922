"""Unsynchronised cameras without timestamps: the right camera's clock offset estimated from the people (issue #20).

Run: ``.venv/bin/python -m benchmarks.bench_clock [--preset paper-track1] [--offset-ms 37] [--seconds 20]
[--out DIR]`` (cwd the repository). The preset is rendered once into stereotrack's scene cache with its right
camera exposing ``--offset-ms`` after the left (``Preset.right_offset_s``), then the whole chain runs three times
on the same calibrate and track outputs:

- the synchronised twin: the project as rendered, with its timestamps file (each frame's true exposure time);
- no timestamps, the offset estimated (``photogrammetry.observe.clock_lag``, the default without the file);
- no timestamps, ``[stereo] estimate_time_offset = false`` (the cameras taken as genlocked): the baseline.

Reported per run: the horizontal RMSE of the stated point against the truth (the demo's scoring), NEES/dof, the
estimated offset ± σ against the true one, and the ratio of each RMSE to the twin's (same run, same machine).
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import replace
from pathlib import Path

from photogrammetry.pipeline.demo import score_against_truth
from photogrammetry.pipeline.stages import run_project_file
from photogrammetry.scene import cached_render_spec, get_preset

VARIANTS = {"twin (timestamps)": None, "estimated": "", "not estimated": "estimate_time_offset = false\n"}


def _project_without_timestamps(root: Path, name: str, extra: str) -> Path:
    lines = (root / "project.toml").read_text(encoding="utf-8").splitlines(keepends=True)
    text = "".join(line for line in lines if not line.lstrip().startswith("timestamps"))
    text = text.replace("[stereo]\n", "[stereo]\n" + extra, 1)
    path = root / f"project_bench_clock_{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper-track1")
    ap.add_argument("--offset-ms", type=float, default=37.0, help="right camera's exposure after the left (ms)")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("bench_clock_out"))
    args = ap.parse_args(argv)
    spec = replace(get_preset(args.preset), right_offset_s=args.offset_ms / 1e3).spec(args.seed, args.seconds)
    scene = cached_render_spec(spec)
    root = Path(scene.root)
    truth_ms = 1e3 * json.loads((root / "truth" / "cameras.json").read_text())["clock"]["right_offset_s"]
    rows = {}
    first = None
    for k, (label, extra) in enumerate(VARIANTS.items()):
        out = args.out / f"run{k}"
        if first is not None:  # the same calibrate and track outputs for every variant
            shutil.rmtree(out, ignore_errors=True)
            out.mkdir(parents=True)
            for stage in ("calibrate", "track"):
                shutil.copytree(first / stage, out / stage)
        project = root / "project.toml" if extra is None else _project_without_timestamps(root, str(k), extra)
        run_project_file(project, output=out)
        first = first or out
        acc = score_against_truth(root, out)
        clock = json.loads((out / "observe" / "association.json").read_text()).get("clock")
        rows[label] = (acc["overall"], clock)
    twin = rows["twin (timestamps)"][0]["rmse_horizontal_m"]
    print(f"{args.preset}, right camera {truth_ms:+.1f} ms, {args.seconds:g} s, seed {args.seed}")
    print("| run | RMSE h mm | ratio to twin | NEES/dof h | offset estimated ms |")
    print("|---|---|---|---|---|")
    for label, (o, clock) in rows.items():
        est = "–" if clock is None else (f"{1e3 * clock['offset_s']:+.1f} ± {1e3 * clock['sigma_s']:.1f}"
                                          if clock["determined"] else "undetermined")
        print(f"| {label} | {1e3 * o['rmse_horizontal_m']:.1f} | {o['rmse_horizontal_m'] / twin:.2f} | "
              f"{o['nees_per_dof_horizontal']:.2f} | {est} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
