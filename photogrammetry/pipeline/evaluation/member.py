"""Everything scored on one run of one rendered scene: trajectory, coverage, NEES classes, tracker, RTK clock,
and the OpenCV baseline on the epochs it can use, with our errors on exactly those epochs beside it.

``score_member`` returns a :class:`MemberScore`: ``summary`` (JSON-ready numbers) and the per-epoch arrays
that the ensemble pools (``errors``, ``range_m``, ``baseline_*``, tracker px errors, MOT box sequences).
Units: metres (ENU of the truth), seconds (video clock), px (distorted image).
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.pipeline.evaluation.coverage import coverage
from photogrammetry.pipeline.evaluation.estimates import read_estimates
from photogrammetry.pipeline.evaluation.opencv_baseline import opencv_baseline
from photogrammetry.pipeline.evaluation.tracker_score import score_tracks
from photogrammetry.pipeline.evaluation.trajectory_score import (
    REFERENCE_POINT,
    EpochErrors,
    class_stats,
    epoch_errors,
    error_stats,
    head_centre_paths,
    truth_paths,
)
from photogrammetry.scene import load_truth
from photogrammetry.scene.presets import preset_spec
from tracking.mot import BoxTrack, concat, mot_metrics

RTK_COMPARISON = "georef/rtk/rtk_comparison.json"
ACCEPT_CLOCK_S = 0.020  # issue #18: |error| ≤ 20 ms and ≤ 2σ


@dataclass
class MemberScore:
    summary: dict
    errors: EpochErrors | None = None
    range_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    baseline_error_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    paired_ours_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    paired_baseline_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tracker_px: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tracker_due: int = 0
    boxes: list[tuple[BoxTrack, BoxTrack]] = field(default_factory=list)


def true_clock_offset_s(video_start_utc: str, gnss_offset_s: float) -> float:
    """``t_log − t_video`` of a scene (the RTK log's UTC, POSIX s, at video time 0), as the pipeline reports it."""
    start = dt.datetime.fromisoformat(video_start_utc.replace("Z", "+00:00")).timestamp()
    return start + gnss_offset_s


def rtk_clock(output: Path, truth) -> dict | None:
    """The RTK comparison's clock offset and σ against the truth (s); None without a comparison."""
    path = Path(output) / RTK_COMPARISON
    if not path.is_file():
        return None
    rtk = json.loads(path.read_text(encoding="utf-8"))
    true = true_clock_offset_s(truth.video_start_utc, truth.gnss_offset_s)
    if rtk.get("status") == "failed":  # the run said it could not tell: no number, counted as not met
        return {"status": "undetermined", "reason": rtk.get("reason"), "estimated_s": None, "true_s": true,
                "error_s": None, "sigma_s": None, "error_over_sigma": None, "rmse_h_vs_rtk_m": None,
                "within_acceptance": False}
    sigma = rtk.get("clock_offset_sigma_s")
    err = rtk["clock_offset_s"] - true
    return {"status": rtk.get("clock_offset_source", "estimated"), "estimated_s": rtk["clock_offset_s"],
            "true_s": true, "error_s": err, "sigma_s": sigma, "error_over_sigma": err / sigma if sigma else None,
            "within_acceptance": bool(abs(err) <= ACCEPT_CLOCK_S and sigma is not None and abs(err) <= 2 * sigma),
            "rmse_h_vs_rtk_m": rtk.get("horizontal", {}).get("rmse_m")}


def camera_midpoint(truth) -> np.ndarray:
    """ENU (m) of the midpoint of the true projection centres."""
    centres = [-T[:3, :3].T @ T[:3, 3] for T in truth.T_cam_world.values()]
    return np.mean(centres, axis=0)


def _rms_h(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))) if len(d) else float("nan")


def _pair(errors: EpochErrors, person: np.ndarray, t_s: np.ndarray, tol: float) -> np.ndarray:
    """Index into ``errors`` of the nearest-in-time epoch scored against the same person, -1 if none in tol."""
    out = np.full(len(t_s), -1, dtype=np.int64)
    for k, (p, t) in enumerate(zip(person, t_s)):
        cand = np.flatnonzero((errors.person == p) & (np.abs(errors.t_s - t) <= tol))
        if len(cand):
            out[k] = cand[np.argmin(np.abs(errors.t_s[cand] - t))]
    return out


def score_member(scene_root: Path | str, output: Path | str, baseline: bool = True) -> MemberScore:
    """Score the run in ``output`` against the truth of ``scene_root`` (see the module docstring). Parts that
    cannot be scored (no trajectory, no tracks, a baseline step failing) are recorded under ``errors``."""
    scene_root, output = Path(scene_root), Path(output)
    truth = load_truth(scene_root)
    o = truth.origin
    paths = truth_paths(truth.trajectory, REFERENCE_POINT)  # the OpenCV baseline triangulates mask centroids
    point = stated_point(output)
    ours = head_centre_paths(truth.trajectory, person_heights(scene_root)) if point == "head" else paths
    summary: dict = {"reference_point": ours.point, "problems": []}
    score = MemberScore(summary)
    cameras = list(truth.cameras)
    tol = 0.5 / truth.fps

    try:
        est = read_estimates(output, LocalFrame(o.lat_deg, o.lon_deg, o.h_ell_m))
    except Exception as exc:  # noqa: BLE001 - a failed run is recorded, not raised
        summary["problems"].append(f"trajectory: {exc}")
        est = None
        summary["coverage"] = coverage(truth.masks, truth.fps, None)
    if est is not None:
        e = epoch_errors(est, ours)
        score.errors = e
        if ours is not paths:  # the same epochs against the body centroid, for comparison with centroid runs
            summary["overall_vs_centroid"] = error_stats(epoch_errors(est, paths))
        mid = camera_midpoint(truth)
        score.range_m = np.hypot(e.truth_enu_m[:, 0] - mid[0], e.truth_enu_m[:, 1] - mid[1])
        summary.update(source=est.source, n_epochs=len(est), n_unscored=int(np.sum(e.person < 0)),
                       overall=error_stats(e), classes=class_stats(e), coverage=coverage(truth.masks, truth.fps, e))

    try:
        crops = scene_root / "truth" / "masks.npz" if point == "head" else None
        tracks = score_tracks(output, truth.masks, cameras, crops)
        px = np.concatenate([t["errors_px"] for t in tracks.values()])
        score.tracker_px, score.tracker_due = px, sum(t["due"] for t in tracks.values())
        score.boxes = [t["boxes"] for t in tracks.values()]
        summary["tracker"] = {cam: {k: v for k, v in t.items() if k not in ("errors_px", "boxes")}
                              for cam, t in tracks.items()}
        summary["tracker"]["all"] = tracker_summary(px, score.tracker_due, score.boxes)
    except Exception as exc:  # noqa: BLE001
        summary["problems"].append(f"tracker: {exc}")

    summary["rtk_clock"] = rtk_clock(output, truth)

    if baseline:
        try:
            b = opencv_baseline(scene_root, truth.masks, truth.fps, paths)
            score.baseline_error_m = b.error_m
            base = {"n": len(b.t_s), "rmse_h_m": _rms_h(b.error_m),
                    "rmse_h_stereo_m": _rms_h(b.stereo_enu_m - b.truth_enu_m),
                    "stereo_rms_px": b.stereo_rms_px, "stereo_vs_pnp_deg": b.stereo_vs_pnp_deg,
                    "cameras": {n: {"calib_rms_px": c.calib_rms_px, "pnp_rms_px": c.pnp_rms_px,
                                    "n_images": c.n_images, "n_control": c.n_control} for n, c in b.cameras.items()}}
            if score.errors is not None and len(b.t_s):
                idx = _pair(score.errors, b.person, b.t_s, tol)
                have = idx >= 0
                score.paired_ours_m = score.errors.error_m[idx[have]]
                score.paired_baseline_m = b.error_m[have]
                base.update(n_paired=int(have.sum()), rmse_h_baseline_paired_m=_rms_h(score.paired_baseline_m),
                            rmse_h_ours_paired_m=_rms_h(score.paired_ours_m))
                base["ratio_ours_to_baseline"] = (base["rmse_h_ours_paired_m"] / base["rmse_h_baseline_paired_m"]
                                                  if have.any() else float("nan"))
            summary["opencv_baseline"] = base
        except Exception as exc:  # noqa: BLE001
            summary["problems"].append(f"opencv baseline: {exc}")
    return score


def stated_point(output: Path) -> str:
    """The point the run says its trajectory is of (``trajectory.meta.json``'s ``tracked_point.point``; runs
    written before it was stated tracked the centroid)."""
    meta = output / "georef" / "trajectory.meta.json"
    if not meta.is_file():
        return REFERENCE_POINT
    point = (json.loads(meta.read_text(encoding="utf-8")).get("tracked_point") or {}).get("point", REFERENCE_POINT)
    return "head" if point == "head" else REFERENCE_POINT


def person_heights(scene_root: Path) -> dict[int, float]:
    """Body height (m) of each person of a rendered scene (track id = index in the spec + 1)."""
    data = json.loads((scene_root / "scene.json").read_text(encoding="utf-8"))
    if "spec" in data:  # an ensemble member records its spec
        return {i + 1: float(p["look"]["height_m"]) for i, p in enumerate(data["spec"]["people"])}
    spec = preset_spec(data["preset"], data["seed"], data["seconds"], data.get("supersample", 2),
                       data.get("codec", "mjpg"))  # a preset is rebuilt from its name and seed
    return {i + 1: float(p.look.height_m) for i, p in enumerate(spec.people)}


def tracker_summary(px: np.ndarray, due: int, boxes: list[tuple[BoxTrack, BoxTrack]]) -> dict:
    """Recall, median / p95 px of reference-point errors, and MOT metrics of the pooled box sequences."""
    out = {"due": due, "hit": len(px), "recall": len(px) / due if due else float("nan"),
           "median_px": float(np.median(px)) if len(px) else float("nan"),
           "p95_px": float(np.percentile(px, 95)) if len(px) else float("nan")}
    truth, pred = concat(boxes)
    if len(truth):
        out["mot"] = mot_metrics(truth, pred).as_dict()
    return out
