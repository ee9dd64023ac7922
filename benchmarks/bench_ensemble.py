"""The whole chain on an ensemble of rendered scenes, scored against truth, with the OpenCV baseline beside it.

Run: ``.venv/bin/python -m benchmarks.bench_ensemble --split test --count 12 [--first K] [--cache DIR] --out DIR``
(members from ``photogrammetry.scene.ensemble.member_spec``, rendered once through
``photogrammetry.scene.cached_render_spec``), or ``--scenes DIR [DIR ...]`` to score already-rendered scene
folders, or ``--presets a,b [--seconds S --size WxH --seed N]`` for today's presets (cached_render). Without
arguments: the test split's first two members when the ensemble API exists, else paper-track1 and two-people
(6 s, 640x480).

Per member: ``stereotrack run`` in a fresh process (``python -m photogrammetry run PROJECT --out``, at most
``--timeout`` s; a failed run is recorded and whatever it left is still scored), then
``photogrammetry.pipeline.evaluation.member.score_member``: horizontal RMSE / p95 / max and 3D RMSE of the point
the run states it tracks (the head centre by default, else the body centroid), coverage, NEES/dof per epoch
class, tracker recall / px / MOTA / IDF1 / HOTA, RTK clock error and σ,
and the OpenCV-only baseline (perfect tracker: true mask centroids) measured in the same run, with our RMSE on
exactly its epochs and the ratio. Writes ``ensemble.md``, ``ensemble.json`` and ``ensemble.png`` to ``--out``
and each run to ``--out/runs/NAME``. ``--adjustment 'mode="joint"'`` (repeatable) runs every member with that
``[adjustment]`` setting (a project copy beside the member's).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from photogrammetry.pipeline.evaluation.ensemble import markdown_table, pooled
from photogrammetry.pipeline.evaluation.figures import ensemble_figure
from photogrammetry.pipeline.evaluation.member import MemberScore, score_member

DEFAULT_PRESETS = "paper-track1,two-people"


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


def _ensemble_api():
    """(member_spec, cached_render_spec) or None while the scene package has no ensemble yet."""
    try:
        from photogrammetry.scene import cached_render_spec
        from photogrammetry.scene.ensemble import member_spec
    except ImportError:
        return None
    return member_spec, cached_render_spec


def _recorded_render_s(root: Path) -> float | None:
    try:
        return float(json.loads((root / "scene.json").read_text(encoding="utf-8")).get("render_s"))
    except (OSError, ValueError, TypeError):
        return None


def members_from_args(args) -> list[tuple[str, callable]]:
    """(name, render) pairs; render() returns the scene folder (rendering it if needed)."""
    if args.scenes:
        return [(Path(s).name, (lambda s=s: Path(s).resolve())) for s in args.scenes]
    api = None if args.presets else _ensemble_api()
    if api is not None:
        from photogrammetry.scene.members import member_specs

        _, cached_render_spec = api
        reduce_to = None
        if args.reduced:
            w, sec = args.reduced.split(",")
            reduce_to = (int(w), float(sec))
        specs = member_specs(args.split, args.count, args.first, args.kind, reduce_to)
        return [(spec.name, (lambda spec=spec: Path(cached_render_spec(spec, args.cache).root))) for spec in specs]
    if not args.presets:
        print("note: photogrammetry.scene.ensemble is not there yet: scoring presets "
              f"{DEFAULT_PRESETS} instead", flush=True)
    from photogrammetry.scene import cached_render

    w, h = (int(v) for v in args.size.lower().split("x"))
    return [(f"{p}-seed{args.seed}", (lambda p=p: Path(cached_render(p, args.seed, args.seconds, supersample=2,
                                                                     size=(w, h), cache_dir=args.cache).root)))
            for p in (args.presets or DEFAULT_PRESETS).split(",")]


def project_with(root: Path, adjustment: list[str]) -> Path:
    """The member's project file, or a copy beside it (paths resolve from its folder) whose ``[adjustment]``
    section holds the ``key = value`` lines given (TOML values); refused when the project has that section."""
    project = root / "project.toml"
    if not adjustment:
        return project
    text = project.read_text(encoding="utf-8")
    if "[adjustment]" in text:
        raise SystemExit(f"{project}: has an [adjustment] section already; --adjustment cannot override it")
    lines = "\n".join(adjustment)
    tag = hashlib.sha1(lines.encode()).hexdigest()[:10]
    copy = root / f"project_bench_{tag}.toml"
    copy.write_text(text.rstrip("\n") + "\n\n[adjustment]\n" + lines + "\n", encoding="utf-8")
    return copy


def run_member(root: Path, out: Path, timeout_s: float, adjustment: list[str] | None = None
               ) -> tuple[float, str | None]:
    """``stereotrack run`` of ``root`` (its project, with ``adjustment`` lines) into ``out``: (wall s, error
    text or None)."""
    started = time.perf_counter()
    project = project_with(root, adjustment or [])
    try:
        proc = subprocess.run([sys.executable, "-m", "photogrammetry", "run", str(project), "--out",
                               str(out)], capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return time.perf_counter() - started, f"timed out after {timeout_s:g} s"
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        return wall, f"exit {proc.returncode}: " + (lines[-1] if lines else "(no message)")
    return wall, None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="test", choices=("train", "test"))
    ap.add_argument("--count", type=int, default=2)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--kind", default="standard", choices=("standard", "crowd"), help="ensemble kind")
    ap.add_argument("--reduced", default=None, metavar="WIDTH,SECONDS",
                    help="score each member's reduced twin (smoke runs; see photogrammetry.scene.ensemble.reduced)")
    ap.add_argument("--cache", default=None, help="scene cache folder (default: stereotrack's cache)")
    ap.add_argument("--scenes", nargs="+", default=None, help="score these rendered scene folders instead")
    ap.add_argument("--presets", default=None, help=f"comma-separated presets instead (e.g. {DEFAULT_PRESETS})")
    ap.add_argument("--seconds", type=float, default=6.0, help="clip length for --presets")
    ap.add_argument("--size", default="640x480", help="image size for --presets")
    ap.add_argument("--seed", type=int, default=1, help="seed for --presets")
    ap.add_argument("--timeout", type=float, default=900.0, help="s allowed to one member's run")
    ap.add_argument("--no-baseline", action="store_true", help="skip the OpenCV baseline")
    ap.add_argument("--out", default=None, help="output folder (default: a new temporary folder)")
    ap.add_argument("--adjustment", action="append", default=[], metavar="KEY=VALUE",
                    help='an [adjustment] setting for every member (TOML value), e.g. mode="joint"; repeatable')
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_ensemble_"))
    out.mkdir(parents=True, exist_ok=True)

    started = time.perf_counter()
    rows: list[dict] = []
    scores: list[MemberScore] = []
    for name, render in members_from_args(args):
        row: dict = {"name": name, "status": "ok"}
        t0 = time.perf_counter()
        try:
            root = render()
        except Exception as exc:  # noqa: BLE001 - a member that cannot be rendered is recorded
            row.update(status=f"render failed: {exc}", render_s=time.perf_counter() - t0)
            rows.append(row)
            print(f"{name}: {row['status']}", flush=True)
            continue
        call_s = time.perf_counter() - t0
        row.update(scene=str(root), render_call_s=call_s, render_s=_recorded_render_s(root) or call_s)
        run_out = out / "runs" / name
        row["run_s"], error = run_member(root, run_out, args.timeout, args.adjustment)
        if error:
            row["status"] = f"run failed: {error}"
        t0 = time.perf_counter()
        try:
            score = score_member(root, run_out, baseline=not args.no_baseline)
        except Exception as exc:  # noqa: BLE001
            row["status"] += f"; scoring failed: {exc}"
            rows.append(row)
            continue
        row["score_s"] = time.perf_counter() - t0
        row["summary"] = score.summary
        rows.append(row)
        scores.append(score)
        o = score.summary.get("overall", {})
        b = score.summary.get("opencv_baseline", {})
        print(f"{name}: {row['status']}; run {row['run_s']:.0f} s; RMSE h {100 * o.get('rmse_h_m', np.nan):.1f} cm "
              f"(n={o.get('n', 0)}); OpenCV {100 * b.get('rmse_h_m', np.nan):.1f} cm; ours/OpenCV same epochs "
              f"{b.get('ratio_ours_to_baseline', np.nan):.2f}"
              + (f"; problems: {score.summary['problems']}" if score.summary["problems"] else ""), flush=True)

    pool = pooled(scores)
    total_s = time.perf_counter() - started
    table = markdown_table(rows, pool)
    points = sorted({r.get("summary", {}).get("reference_point", "?") for r in rows if "summary" in r})
    notes = (f"\nReference point: the point each run states ({', '.join(points)}); horizontal errors in cm; "
             f"NEES/dof horizontal per class (two-view / one-view / first second / last second of a track); "
             f"tracker on confirmed rows; "
             f"OpenCV = calibrateCamera + stereoCalibrate + solvePnP + triangulatePoints of the true mask centroids "
             f"on epochs wholly inside both images; 'ours same epochs' = our RMSE on exactly those epochs. "
             f"Total wall time {total_s:.0f} s for {len(rows)} members.\n")
    print()
    print(table + notes)
    (out / "ensemble.md").write_text(table + notes, encoding="utf-8")
    (out / "ensemble.json").write_text(json.dumps({"members": rows, "pooled": pool, "total_s": total_s}, indent=1,
                                                  default=_json_default), encoding="utf-8")
    if scores:
        ensemble_figure(out / "ensemble.png", [r["name"] for r in rows if "summary" in r], scores, pool)
    print(f"wrote {out / 'ensemble.md'}, ensemble.json, ensemble.png")
    return 0 if scores else 1  # failed members are results (recorded above); nothing scored is a failure


if __name__ == "__main__":
    raise SystemExit(main())
