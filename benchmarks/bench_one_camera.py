"""One camera alone: each track's head-centre height measured in its own view, and the one-camera solve (#18/#20).

Run: ``.venv/bin/python -m benchmarks.bench_one_camera RUN SCENE [RUN SCENE ...] [--json PATH]`` (cwd the
repository): RUN a finished pipeline output folder (stages ``track``, ``observe``, ``adjust``), SCENE the rendered
scene folder it ran on (``truth/``, ``scene.json``). Without arguments it says so and stops.

Per run and per camera (each camera alone, as a one-camera site would have it):

1. Heights: every track of that camera (its confirmed rows) measured by ``observe.track_height`` over the ground
   plane of the run's control points, with the run's adjusted camera pose; scored against the true head-centre
   height of the person the track follows (the truth head top less the renderer's head radius,
   ``evaluation.trajectory_score.head_centre_paths``; the person by box overlap with the truth masks, averaged over
   the track's frames): bias, RMSE and z = error / σ.
2. The one-camera solve: the run's observations of that camera alone (its target rows, control marks and tie
   rows), the adjust stage's settings (``stage_adjust.trajectory_settings``, every one-camera epoch kept), once
   with the measured per-track priors (``TrackHeight.prior_m``: combined with the population's) and once with
   the global prior held (the baseline of the same run); scored like a run (``evaluation.trajectory_score``):
   horizontal RMSE and NEES/dof of the one-view epochs, and on the epochs that the run's two-camera trajectory
   also has (same person, same frame time) the ratio of the horizontal RMSE to the two-camera result.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.adjustment.coverage import DEFAULT_HEIGHTS_M
from photogrammetry.adjustment.problem import TARGET_ID
from photogrammetry.adjustment.single_view import solve_with_single_views
from photogrammetry.config import AdjustmentSection
from photogrammetry.observations import Observations
from photogrammetry.observe.track_height import measure_track_height
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.evaluation.estimates import Estimates, read_estimates
from photogrammetry.pipeline.evaluation.member import person_heights
from photogrammetry.pipeline.evaluation.trajectory_score import (
    RENDER_HEAD_RADIUS_PER_M,
    EpochErrors,
    epoch_errors,
    error_stats,
    head_centre_paths,
)
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.pipeline.stage_adjust import trajectory_settings
from photogrammetry.poses import invert
from photogrammetry.scene import load_truth
from photogrammetry.workspace import Workspace

MIN_IOU = 0.3  # a track row follows the truth person whose box it overlaps by at least this much


def run_context(run: Path, cameras: tuple[str, ...]) -> StageContext:
    """A StageContext on a finished output folder (the artifact readers of the stages), default [adjustment]."""
    config = SimpleNamespace(camera_names=cameras, adjustment=AdjustmentSection())
    return StageContext(config, Workspace(run), show_progress=False)


def adjusted_poses(run: Path) -> dict[str, np.ndarray]:
    data = json.loads((run / "adjust" / artifacts.POSES).read_text(encoding="utf-8"))
    return {name: np.array(c["T_cam_world"]) for name, c in data["cameras"].items()}


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of box ``a`` (4,) with boxes ``b`` (M, 4), xywh px."""
    x0, y0 = np.maximum(a[0], b[:, 0]), np.maximum(a[1], b[:, 1])
    x1, y1 = np.minimum(a[0] + a[2], b[:, 0] + b[:, 2]), np.minimum(a[1] + a[3], b[:, 1] + b[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    return inter / (a[2] * a[3] + b[:, 2] * b[:, 3] - inter)


def true_person(masks: dict, camera: str, frame: np.ndarray, box: np.ndarray) -> int:
    """The truth person (track id) whose mask box the rows overlap most often (IoU ≥ ``MIN_IOU``), -1: none."""
    votes: dict[int, int] = {}
    for f, b in zip(frame.tolist(), box):
        sel = (masks["camera"] == camera) & (masks["frame"] == f)
        if not sel.any():
            continue
        tb = np.column_stack([masks[k][sel] for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")]).astype(float)
        iou = _iou(b, tb)
        if iou.max() >= MIN_IOU:
            p = int(masks["track_id"][sel][np.argmax(iou)])
            votes[p] = votes.get(p, 0) + 1
    return max(votes, key=votes.get) if votes else -1


def true_head_centre_height(truth, heights_m: dict, camera: str, person: int, frames: np.ndarray) -> float:
    """Mean true head-centre height (m) above the ground (u = 0 in the truth frame) over ``frames``."""
    tr = truth.trajectory
    sel = (tr["camera"] == camera) & (tr["track_id"] == person) & np.isin(tr["frame"], frames)
    feet = float(np.mean(tr["feet_u"][sel]))
    return float(np.mean(tr["head_top_u"][sel])) - feet - RENDER_HEAD_RADIUS_PER_M * heights_m[person]


def joint_of_camera_tracks(obs: Observations, camera: str, table) -> dict[int, int]:
    """Camera track id → the observations' track id (the association's): per target row, the tracks-table row of
    the same frame with the nearest head column; the most frequent per camera track."""
    rows = np.flatnonzero((obs.kind == "target") & (obs.camera == obs.camera_names.index(camera)))
    col = np.where(np.isfinite(table.head_px[:, 0]), table.head_px[:, 0], table.uv_px[:, 0])
    votes: dict[int, dict[int, int]] = {}
    for r in rows:
        same = np.flatnonzero(table.frame == obs.frame[r])
        if not len(same):
            continue
        k = same[np.argmin(np.abs(col[same] - obs.uv_px[r, 0]))]
        joint = int(TARGET_ID.match(obs.point_id[r]).group(1))
        v = votes.setdefault(int(table.track_id[k]), {})
        v[joint] = v.get(joint, 0) + 1
    return {t: max(v, key=v.get) for t, v in votes.items()}


def camera_heights(ctx, camera: str, T_world_cam: np.ndarray, plane, truth, heights_m) -> list[dict]:
    """Step 1 of the module docstring for one camera: one record per track."""
    table = artifacts.tracks(ctx)[camera]
    model = artifacts.calibrations(ctx)[0][camera].camera
    out = []
    for tid in np.unique(table.track_id).tolist():
        sel = (table.track_id == tid) & (table.state == "confirmed")
        th = measure_track_height(model, T_world_cam, plane, table.bbox_xywh_px[sel], table.head_px[sel],
                                  table.frame[sel])
        person = true_person(truth.masks, camera, table.frame[sel], table.bbox_xywh_px[sel])
        rec = {"camera": camera, "track": int(tid), "rows": int(sel.sum()), "person": person,
               "measured": None if th is None else th.to_dict()}
        if th is not None:
            rec["prior_m"] = th.prior_m()
        if th is not None and person > 0:
            true = true_head_centre_height(truth, heights_m, camera, person, table.frame[sel])
            mean, sigma = rec["prior_m"]
            rec.update(true_m=true, error_m=th.height_m - true, z=(th.height_m - true) / th.sigma_m,
                       prior_error_m=mean - true, prior_z=(mean - true) / sigma)
        out.append(rec)
    return out


def one_camera_observations(obs: Observations, camera: str) -> Observations:
    """The rows of ``camera`` alone (targets, control marks, ties), as a one-camera site records them."""
    sel = obs.camera == obs.camera_names.index(camera)
    n = int(sel.sum())
    return Observations((camera,), np.zeros(n, np.int64), obs.frame[sel], obs.t_s[sel], obs.point_id[sel],
                        obs.kind[sel], obs.uv_px[sel], obs.cov_px2[sel])


def estimates(trajectories, local: LocalFrame, truth_origin: LocalFrame) -> Estimates:
    """Trajectories in the run's local ENU as :class:`Estimates` in the truth ENU (as ``read_estimates``)."""
    cat = (lambda f: np.concatenate([getattr(t, f) for t in trajectories])) if trajectories else None
    if cat is None:
        return Estimates(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 3)),
                         np.zeros((0, 3, 3)), np.zeros(0, np.int64), "one-camera solve")
    xyz = cat("xyz_m")
    track = np.concatenate([np.full(len(t), t.track_id) for t in trajectories])
    return Estimates(track, cat("frame"), cat("t_s"), truth_origin.enu_from_geodetic(local.geodetic_from_enu(xyz)),
                     cat("cov_m2"), cat("n_views"), "one-camera solve")


def common(a, b, tol_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of epochs of error sets ``a`` and ``b`` scored against the same person within ``tol_s``."""
    ia, ib = [], []
    for k in np.flatnonzero(a.person >= 0):
        cand = np.flatnonzero((b.person == a.person[k]) & (np.abs(b.t_s - a.t_s[k]) <= tol_s))
        if len(cand):
            ia.append(k)
            ib.append(cand[np.argmin(np.abs(b.t_s[cand] - a.t_s[k]))])
    return np.array(ia, dtype=np.int64), np.array(ib, dtype=np.int64)


def one_camera_solve(ctx, obs, control, camera: str, priors: dict, paths, local, truth) -> dict:
    """Step 2 for one camera and one set of per-track priors (empty: the global prior, held)."""
    section = AdjustmentSection(single_view_max_s=None)
    settings = trajectory_settings(section, artifacts.centroid_offset(ctx), artifacts.target_point(ctx), priors)
    one = one_camera_observations(obs, camera)
    cal = {camera: artifacts.calibrations(ctx)[0][camera]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        sol = solve_with_single_views(one, cal, control, settings, None, section.height_prior, section.height_m,
                                      None, None, None, artifacts.target_point(ctx))
    return {"errors": epoch_errors(estimates(sol.trajectories, local, truth.origin), paths),
            "T_cam_world": sol.result.T_cam_world[0]}


def bench_run(run: Path, scene: Path) -> dict:
    truth = load_truth(scene)
    heights_m = person_heights(scene)
    paths = head_centre_paths(truth.trajectory, heights_m)
    obs, control, local = artifacts.observations(run_context(run, ()))
    ctx = run_context(run, tuple(obs.camera_names))
    plane = fit_ground_plane(np.array([cp.coords for cp in control]))
    two = epoch_errors(read_estimates(run, truth.origin), paths)
    out: dict = {"run": str(run), "scene": str(scene), "cameras": {}}
    for camera in obs.camera_names:
        held = one_camera_solve(ctx, obs, control, camera, {}, paths, local, truth)
        T_world_cam = invert(held["T_cam_world"])  # the one-camera network's pose, as a one-camera site has it
        recs = camera_heights(ctx, camera, T_world_cam, plane, truth, heights_m)
        joint = joint_of_camera_tracks(obs, camera, artifacts.tracks(ctx)[camera])
        priors = {joint[r["track"]]: tuple(r["prior_m"]) for r in recs if "prior_m" in r and r["track"] in joint}
        measured = one_camera_solve(ctx, obs, control, camera, priors, paths, local, truth)
        res = {"heights": recs, "priors": {str(k): list(v) for k, v in priors.items()}}
        for name, e in (("held", held["errors"]), ("measured", measured["errors"])):
            ia, ib = common(e, two, 0.5 / truth.fps)
            s_one, s_two = error_stats(e.select(ia)), error_stats(two.select(ib))
            res[name] = {"errors": e, "all_one_view": error_stats(e.select(e.n_views == 1)), "common_n": len(ia),
                         "common_rmse_h_m": s_one["rmse_h_m"], "two_camera_rmse_h_m": s_two["rmse_h_m"],
                         "ratio_to_two_camera": s_one["rmse_h_m"] / s_two["rmse_h_m"] if len(ia) else float("nan")}
        out["cameras"][camera] = res
    return out


def height_summary(records: list[dict]) -> dict:
    """Bias, RMSE (m) and RMS of z over the scored tracks: of the measurement, of the prior it gives, and of the
    population's prior (the baseline)."""
    scored = [r for r in records if "error_m" in r]
    if not scored:
        return {"tracks": len(records), "scored": 0}
    out = {"tracks": len(records), "measured": sum(r["measured"] is not None for r in records), "scored": len(scored)}
    mean, sigma = DEFAULT_HEIGHTS_M["head"]
    for r in scored:  # the baseline: the population's prior, what a track without a measurement is held at
        r["population_error_m"] = mean - r["true_m"]
        r["population_z"] = r["population_error_m"] / sigma
    for key, err, z, sig in (("measurement", "error_m", "z", lambda r: r["measured"]["sigma_m"]),
                             ("prior", "prior_error_m", "prior_z", lambda r: r["prior_m"][1]),
                             ("population", "population_error_m", "population_z", lambda r: sigma)):
        e, zz = np.array([r[err] for r in scored]), np.array([r[z] for r in scored])
        out[key] = {"bias_m": round(float(e.mean()), 3), "rmse_m": round(float(np.sqrt(np.mean(e**2))), 3),
                    "z_rms": round(float(np.sqrt(np.mean(zz**2))), 2),
                    "sigma_median_m": round(float(np.median([sig(r) for r in scored])), 3)}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", type=Path, help="RUN SCENE pairs")
    parser.add_argument("--json", type=Path, help="write every record here")
    args = parser.parse_args(argv)
    if not args.folders:
        print("bench_one_camera: give RUN SCENE pairs (a finished output folder and its rendered scene)")
        return 0
    if len(args.folders) % 2:
        parser.error("folders come in RUN SCENE pairs")
    runs = [bench_run(args.folders[k], args.folders[k + 1]) for k in range(0, len(args.folders), 2)]
    for camera in ("left", "right"):
        recs = [r for run in runs for r in run["cameras"].get(camera, {}).get("heights", [])]
        print(f"{camera} heights vs truth: {json.dumps(height_summary(recs))}")
    print("run camera | one-view epochs, held prior: rmse_h m, NEES/dof_h mean, median | measured priors: the same"
          " | epochs the two-camera run also has: n, its rmse_h m, held / two, measured / two")
    for run in runs:
        for camera, res in run["cameras"].items():
            h, m = res["held"], res["measured"]
            a, b = h["all_one_view"], m["all_one_view"]
            print(f"{Path(run['run']).name} {camera} | {a['rmse_h_m']:.3f} {a['nees_dof_h']:.2f} "
                  f"{a['nees_dof_h_median']:.2f} | {b['rmse_h_m']:.3f} {b['nees_dof_h']:.2f} "
                  f"{b['nees_dof_h_median']:.2f} | {m['common_n']}: {m['two_camera_rmse_h_m']:.3f}, "
                  f"{h['ratio_to_two_camera']:.2f}, {m['ratio_to_two_camera']:.2f}")
    for name in ("held", "measured"):
        parts = [run["cameras"][c][name]["errors"] for run in runs for c in run["cameras"]]
        one = EpochErrors.concat([e.select(e.n_views == 1) for e in parts])
        st = error_stats(one)
        print(f"pooled one-view epochs, {name}: n {st['n']}, rmse_h {st['rmse_h_m']:.3f} m, NEES/dof_h "
              f"{st['nees_dof_h']:.2f} (median {st['nees_dof_h_median']:.2f})")
    for run in runs:
        for res in run["cameras"].values():
            for name in ("held", "measured"):
                res[name].pop("errors")
    if args.json:
        args.json.write_text(json.dumps(runs, indent=1, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
