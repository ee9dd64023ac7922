"""Pooling of member scores over an ensemble, and its markdown table.

Pooled numbers are computed on the concatenated epochs of every scored member (not averages of member
numbers): RMSE / p95 / max and NEES per class over all epochs, coverage over all due moments of every member
(failed runs included), tracker recall
and px errors over all due frames, MOT metrics over all cameras' box sequences as one (``tracking.mot.concat``).
"""

from __future__ import annotations

import numpy as np

from photogrammetry.pipeline.evaluation.member import MemberScore, tracker_summary
from photogrammetry.pipeline.evaluation.trajectory_score import CLASSES, EpochErrors, class_stats, error_stats


def _rms_h(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))) if len(d) else float("nan")


def pooled(scores: list[MemberScore]) -> dict:
    """Pooled summary (see the module docstring): errors over the members that produced a trajectory,
    coverage over every member (a run that produced nothing has all its due moments uncovered)."""
    scored = [s for s in scores if s.errors is not None]
    e = EpochErrors.concat([s.errors for s in scored])
    cov = [s.summary["coverage"] for s in scores if "coverage" in s.summary]  # failed runs count as uncovered
    due, covered = sum(c["due"] for c in cov), sum(c["covered"] for c in cov)
    out: dict = {"members": len(scores), "scored": len(scored), "overall": error_stats(e), "classes": class_stats(e),
                 "coverage": {"due": due, "covered": covered, "fraction": covered / due if due else float("nan")}}
    with_tracks = [s for s in scores if "tracker" in s.summary]
    if with_tracks:
        out["tracker"] = tracker_summary(np.concatenate([s.tracker_px for s in with_tracks]),
                                         sum(s.tracker_due for s in with_tracks),
                                         [b for s in with_tracks for b in s.boxes])
    base = np.concatenate([s.baseline_error_m for s in scores]) if scores else np.zeros((0, 3))
    ours = np.concatenate([s.paired_ours_m for s in scores]) if scores else np.zeros((0, 3))
    paired_base = np.concatenate([s.paired_baseline_m for s in scores]) if scores else np.zeros((0, 3))
    out["opencv_baseline"] = {"n": len(base), "rmse_h_m": _rms_h(base), "n_paired": len(ours),
                              "rmse_h_baseline_paired_m": _rms_h(paired_base), "rmse_h_ours_paired_m": _rms_h(ours),
                              "ratio_ours_to_baseline":
                              _rms_h(ours) / _rms_h(paired_base) if len(ours) else float("nan")}
    clocks = [s.summary["rtk_clock"] for s in scores if s.summary.get("rtk_clock")]
    if clocks:
        err = np.array([c["error_s"] for c in clocks if c.get("error_s") is not None])
        out["rtk_clock"] = {"n": len(clocks), "n_estimated": len(err), "n_undetermined": len(clocks) - len(err),
                            "n_within_acceptance": sum(bool(c.get("within_acceptance")) for c in clocks),
                            "rms_error_s": float(np.sqrt(np.mean(err**2))) if len(err) else None,
                            "max_abs_error_s": float(np.abs(err).max()) if len(err) else None}
    return out


def _f(v, scale: float = 1.0, digits: int = 1) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v * scale:.{digits}f}"


def _row(name: str, s: dict, render_s, run_s, status: str) -> list[str]:
    o = s.get("overall", {})
    c = s.get("classes", {})
    cov = s.get("coverage", {})
    tr = s.get("tracker", {})
    tr = tr.get("all", tr)
    mot = tr.get("mot", {})
    clock = s.get("rtk_clock") or {}
    b = s.get("opencv_baseline", {})
    clock_txt = "–"
    if clock.get("error_s") is not None and clock.get("sigma_s") is not None:
        clock_txt = f"{clock['error_s'] * 1e3:+.0f} ({clock['sigma_s'] * 1e3:.0f})"
    elif clock.get("status") == "undetermined":
        clock_txt = "undetermined"
    elif clock.get("n_estimated") is not None:
        rms = f"rms {clock['rms_error_s'] * 1e3:.0f}, " if clock.get("rms_error_s") is not None else ""
        clock_txt = (f"{rms}{clock['n_within_acceptance']}/{clock['n']} ok, "
                     f"{clock['n_undetermined']} undetermined")
    elif clock.get("rms_error_s") is not None:
        clock_txt = f"rms {clock['rms_error_s'] * 1e3:.0f}"
    nees = "/".join(_f(c.get(k, {}).get("nees_dof_h")) for k in CLASSES)
    return [name, status, str(o.get("n", "–")), _f(o.get("rmse_h_m"), 100), _f(o.get("p95_h_m"), 100),
            _f(o.get("max_h_m"), 100), _f(o.get("rmse_3d_m"), 100),
            _f(o.get("rmse_h_m", np.nan) / o.get("predicted_rmse_h_m", np.nan), 1, 2),
            _f(cov.get("fraction"), 100, 0), nees,
            _f(tr.get("recall"), 100, 0), _f(tr.get("median_px"), 1, 2), _f(tr.get("p95_px"), 1, 1),
            _f(mot.get("mota"), 1, 2), _f(mot.get("idf1"), 1, 2), _f(mot.get("hota"), 1, 2), clock_txt,
            _f(b.get("rmse_h_m"), 100), _f(b.get("rmse_h_ours_paired_m"), 100),
            _f(b.get("ratio_ours_to_baseline"), 1, 2),
            _f(render_s, 1, 0), _f(run_s, 1, 0)]


HEADER = ["member", "status", "epochs", "RMSE h cm", "p95 h cm", "max h cm", "RMSE 3D cm", "RMSE / σ-predicted",
          "coverage %",
          "NEES/dof h 2v/1v/start/end", "trk recall %", "trk med px", "trk p95 px", "MOTA", "IDF1", "HOTA",
          "clock err ms (σ)", "OpenCV RMSE h cm", "ours same epochs cm", "ours/OpenCV", "render s", "run s"]


def markdown_table(members: list[dict], pool: dict) -> str:
    """Markdown table: a row per member (``members``: dicts with name, status, summary, render_s, run_s) and
    the pooled row."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for m in members:
        status = m["status"] if len(m["status"]) <= 40 else m["status"][:39] + "…"
        source = m.get("summary", {}).get("source")
        if source and not source.startswith("georef"):
            status += f" (scored {source})"
        lines.append("| " + " | ".join(_row(m["name"], m.get("summary", {}), m.get("render_s"), m.get("run_s"),
                                             status.replace("|", "/"))) + " |")
    total_render = sum(m.get("render_s") or 0 for m in members)
    total_run = sum(m.get("run_s") or 0 for m in members)
    lines.append("| " + " | ".join(_row("**pooled**", pool, total_render, total_run,
                                         f"{pool['scored']}/{pool['members']}")) + " |")
    return "\n".join(lines) + "\n"
