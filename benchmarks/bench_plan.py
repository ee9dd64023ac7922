"""``stereotrack plan`` against finished runs: its σ over the σ the adjustment states, and over the errors made.

Run: ``.venv/bin/python -m benchmarks.bench_plan --runs OUT [OUT ...] [--scenes-root ROOT | --scenes S ...]``. For
every run folder (``stereotrack run``/``demo`` output) the plan's site is read from the run
(``planning.site.site_from_project``: cameras, pose covariance, ground, pixel σ, frame rate, offset model) and its
prediction made at every trajectory epoch's position and camera set (``planning.validate``), with the motion prior
(as the run) and without. Reported per run, two-camera and one-camera epochs apart: the ratio plan σH / stated σH
(median, 5–95 %; the baseline is the run's own stated σ, measured in the same run) and, where
``ROOT/<run folder name>`` (or the run's ``--scenes`` entry) holds the scene's truth, the horizontal RMSE over the
RMSE each σ predicts (√mean(σE² + σN²), as docs/accuracy.md). The ratio is to the stated σ before the run's σ0
scaling (``qc.json`` ``variance_factor``, listed: a factor of the data no plan can know); the RMSE ratios are to
the σ as written.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy: small dense algebra
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from georef.local_frame import LocalFrame  # noqa: E402
from photogrammetry.pipeline.evaluation.estimates import read_estimates  # noqa: E402
from photogrammetry.pipeline.evaluation.member import person_heights  # noqa: E402
from photogrammetry.pipeline.evaluation.trajectory_score import epoch_errors, head_centre_paths  # noqa: E402
from photogrammetry.planning.defaults import pixel_noise, track_model  # noqa: E402
from photogrammetry.planning.site import site_from_project  # noqa: E402
from photogrammetry.planning.validate import compare_with_trajectory, ratio_summary  # noqa: E402
from photogrammetry.scene import load_truth  # noqa: E402


def errors_by_epoch(run: Path, scene: Path) -> dict[tuple[int, float], np.ndarray]:
    """(track id, t_s to ms) → horizontal error (2,) m of the run's head-centre trajectory against the truth."""
    truth = load_truth(scene)
    o = truth.origin
    est = read_estimates(run, LocalFrame(o.lat_deg, o.lon_deg, o.h_ell_m))
    e = epoch_errors(est, head_centre_paths(truth.trajectory, person_heights(scene)))
    return {(int(t), round(float(s), 3)): err[:2] for t, s, err, p in zip(e.track_id, e.t_s, e.error_m, e.person)
            if p >= 0}


def score_run(run: Path, scene: Path | None, pool: dict | None = None) -> dict:
    """Ratios and error ratios of one run (module docstring); ``pool`` collects the per-epoch values by class."""
    site = site_from_project(run)
    noise, model = pixel_noise(), track_model(site)
    errs = errors_by_epoch(run, scene) if scene is not None else None
    c = compare_with_trajectory(site, run, noise, model)
    out = {"run": run.name, "fps": site.fps, "sigma_px": site.sigma_px, "offset_sigma_m": site.offset_sigma_m,
           "sigma0_factor": c.sigma0_factor}
    nv = np.vectorize(len, otypes=[int])(c.cameras)
    for tag, plan in (("motion", c.sigma_h_plan_m), ("nomotion", c.sigma_h_plan_white_m)):
        for label, m in (("2v", nv >= 2), ("1v", nv == 1)):
            model_sigma = c.sigma_h_stated_m[m] / c.sigma0_factor
            out[f"{label}_{tag}"] = ratio_summary(plan[m], model_sigma)
            if pool is not None:
                pool.setdefault(f"{label}_{tag}", []).append((plan[m], model_sigma))
            if errs is None:
                continue
            keys = [(int(t), round(float(s), 3)) for t, s in zip(c.track_id[m], c.t_s[m])]
            have = np.array([k in errs for k in keys], bool)
            if not have.any():
                continue
            e = np.array([errs[k] for k, h in zip(keys, have) if h])
            if pool is not None:
                pool.setdefault(f"{label}_{tag}_scored", []).append((plan[m][have], c.sigma_h_stated_m[m][have], e))
            rmse = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
            out[f"{label}_{tag}"].update(
                n_scored=int(have.sum()), rmse_h_m=rmse,
                rmse_over_stated=rmse / float(np.sqrt(np.mean(c.sigma_h_stated_m[m][have] ** 2))),
                rmse_over_plan=rmse / float(np.sqrt(np.mean(plan[m][have] ** 2))))
    return out


def _fmt(s: dict) -> str:
    if not s.get("n"):
        return "–"
    text = f"{s['median']:.2f} ({s['p5']:.2f}–{s['p95']:.2f}), n={s['n']}"
    if "rmse_over_plan" in s:
        text += (f"; RMSE {100 * s['rmse_h_m']:.1f} cm = {s['rmse_over_stated']:.2f}× stated, "
                 f"{s['rmse_over_plan']:.2f}× plan")
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="run output folders")
    parser.add_argument("--scenes-root", type=Path, help="folder holding each run's scene (same folder name)")
    parser.add_argument("--scenes", nargs="+", type=Path, help="each run's scene folder, in the order of --runs")
    parser.add_argument("--out", type=Path, help="JSON of the per-run results")
    args = parser.parse_args(argv)
    results, pool = [], {}
    print("| run | σ0 factor | 2-view, prior: plan/stated σH before σ0 (5–95 %) | 1-view, prior | 2-view, no prior | "
          "1-view, no prior |")
    print("|---|---|---|---|---|---|")
    if args.scenes and len(args.scenes) != len(args.runs):
        parser.error(f"--scenes: {len(args.scenes)} folders for {len(args.runs)} runs")
    for k, run in enumerate(args.runs):
        scene = args.scenes[k] if args.scenes else (args.scenes_root / run.name if args.scenes_root else None)
        if scene is not None and not (scene / "truth").is_dir():
            scene = None
        try:
            r = score_run(run, scene, pool)
        except Exception as exc:  # noqa: BLE001 - a run that cannot be compared is listed, not raised
            print(f"| {run.name} | – | {type(exc).__name__}: {exc} | | | |")
            continue
        results.append(r)
        print(f"| {r['run']} | {r['sigma0_factor']:.2f} | {_fmt(r['2v_motion'])} | {_fmt(r['1v_motion'])} | "
              f"{_fmt(r['2v_nomotion'])} | {_fmt(r['1v_nomotion'])} |")
    pooled = {k: ratio_summary(np.concatenate([p[0] for p in v]), np.concatenate([p[1] for p in v]))
              for k, v in pool.items() if not k.endswith("_scored")}
    for k, v in pool.items():
        if k.endswith("_scored") and k[:-7] in pooled:
            plan, stated, e = (np.concatenate([p[i] for p in v]) for i in range(3))
            rmse = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
            pooled[k[:-7]].update(n_scored=len(e), rmse_h_m=rmse,
                                  rmse_over_stated=rmse / float(np.sqrt(np.mean(stated**2))),
                                  rmse_over_plan=rmse / float(np.sqrt(np.mean(plan**2))))
    if pooled:
        cells = " | ".join(_fmt(pooled.get(k, {})) for k in ("2v_motion", "1v_motion", "2v_nomotion", "1v_nomotion"))
        print(f"| pooled ({len(results)} runs) | | {cells} |")
    if args.out:
        args.out.write_text(json.dumps({"runs": results, "pooled": pooled}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
