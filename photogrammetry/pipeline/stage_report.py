"""Stage ``report``: ``report.html`` (one self-contained file) and ``report.json`` with the same numbers.

Every number is read from an earlier stage's artifact (named in the report next to it), so the report can
be traced to files: calibration JSONs, ``adjust/qc.json``, ``georef/accuracy.json``,
``georef/trajectory.csv``, ``georef/rtk/rtk_comparison.json``.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from photogrammetry import __version__  # noqa: E402
from photogrammetry.atomic import atomic_write_text  # noqa: E402
from photogrammetry.calibration.photogrammetric import photogrammetric_parameters  # noqa: E402
from photogrammetry.camera import DISTORTION_NAMES  # noqa: E402
from photogrammetry.pipeline import artifacts  # noqa: E402
from photogrammetry.pipeline.runner import StageContext  # noqa: E402
from photogrammetry.pipeline.summary import clock_text, epoch_counts, variance_text  # noqa: E402
from photogrammetry.report_html import Figure, Section, Table, Text, render_html  # noqa: E402

MAX_EPOCH_ROWS = 400


def build(ctx: StageContext, out: Path) -> dict:
    numbers: dict = {"project": ctx.config.project.name, "software": f"stereotrack {__version__}"}
    sections = [
        _calibration(ctx, numbers),
        _adjustment(ctx, numbers),
        *_georef(ctx, numbers),
    ]
    attention = attention_items(ctx.workspace.root)
    numbers["attention"] = attention
    if attention:
        sections.insert(0, Section("attention", "Read this first", [Text(a) for a in attention]))
    subtitle = f"{ctx.config.source} · stereotrack {__version__}"
    atomic_write_text(out / "report.html", render_html(f"stereotrack report: {ctx.config.project.name}",
                                                      subtitle, sections))
    atomic_write_text(out / "report.json", json.dumps(numbers, indent=1, default=float))
    return {"sections": [s.anchor for s in sections]}


def attention_items(output: Path) -> list[str]:
    """What the report's first screen must say, each read from a stage file.

    Principle: a result whose stated precision or frame cannot be trusted says so before any table: a failed
    σ0 test (and whether the covariances were scaled), the sanity findings on the control points, the
    cameras and the GNSS log (``observe/sanity.json``, ``adjust/sanity.json``), a failed RTK comparison or
    one whose RMSE exceeds 10× the trajectory's stated horizontal σ, a trajectory that is not georeferenced,
    and the epochs left out.
    """
    items = []
    qc = _read_json(output / "adjust" / "qc.json") or {}
    variance = qc.get("variance_factor") or {}
    if variance.get("status") in ("too large", "too small"):
        items.append(variance_text(variance) + " (adjust/qc.json).")
    for stage in ("observe", "adjust"):
        for f in (_read_json(output / stage / "sanity.json") or {}).get("findings", []):
            items.append(f"{f['severity'].capitalize()}: {f['message']} ({stage}/sanity.json).")
    geo = _read_json(output / "georef" / "georef.json") or {}
    if geo and not geo.get("georeferenced"):
        items.append(f"Not georeferenced: {geo.get('reason', '')} (georef/georef.json).")
    rtk = geo.get("rtk") or {}
    if rtk.get("status") == "failed":
        items.append(f"The comparison with the GNSS/RTK log failed: {rtk.get('reason')} (georef/georef.json).")
    elif rtk.get("horizontal"):
        epochs = _read_csv(output / "georef" / "trajectory.csv")
        sigma_h = [np.hypot(float(r["sigma_e_m"]), float(r["sigma_n_m"])) for r in epochs]
        rmse = rtk["horizontal"].get("rmse_m")
        if sigma_h and rmse is not None and rmse > 10 * float(np.median(sigma_h)):
            items.append(f"The trajectory and the GNSS/RTK log disagree by {rmse:.3g} m RMS horizontally, "
                         f"{rmse / float(np.median(sigma_h)):.0f}x the trajectory's median stated horizontal sigma "
                         f"({float(np.median(sigma_h)):.3g} m): a wrong CRS, clock or track, or sigma far too small "
                         "(georef/rtk/rtk_comparison.json).")
    counts = epoch_counts(output)
    if counts and counts["left_out"]:
        why = ", ".join(f"{n} {k}" for k, n in counts["left_out_by_reason"].items())
        items.append(f"{counts['left_out']} epochs were left out ({why}); {counts['solved']} solved "
                     "(adjust/qc.json, adjust/trajectory_local.csv).")
    return items


def _read_json(path: Path) -> dict | None:
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def _calibration(ctx: StageContext, numbers: dict) -> Section:
    cals, stereo = artifacts.calibrations(ctx)
    params = ("fx", "fy", "cx", "cy") + DISTORTION_NAMES[:5]
    rows, num = [], {}
    for name, cal in cals.items():
        cam = cal.camera
        values = [cam.fx, cam.fy, cam.cx, cam.cy] + [cam.distortion(d) for d in DISTORTION_NAMES[:5]]
        rows.append([name] + [f"{v:.6g} ± {cal.std.get(p, 0.0):.2g}" for p, v in zip(params, values)]
                    + [cal.rms_px, len(cal.views)])
        num[name] = {"values": dict(zip(params, values)), "std": cal.std, "rms_px": cal.rms_px,
                     "views": len(cal.views), "rejected_views": [list(v) for v in cal.rejected_views]}
    blocks: list = [Table("Interior orientation (OpenCV model, px; ± 1σ) — calibrate/<camera>.json",
                          ["camera", *params, "RMS (px)", "views"], rows)]
    rows1 = []
    for name, cal in cals.items():
        pitch = ctx.config.cameras[name].pixel_pitch_mm if name in ctx.config.cameras else None
        if pitch is None and cal.pixel_pitch_mm is None:
            continue
        p = photogrammetric_parameters(cal, pitch)
        rows1.append([name, f"{p.c_mm:.4f} ± {p.sigma_c_mm:.4f}", f"{p.x0_mm:.4f} ± {p.sigma_x0_mm:.4f}",
                      f"{p.y0_mm:.4f} ± {p.sigma_y0_mm:.4f}", f"{p.K1:.4e} ± {p.sigma_K1:.1e}",
                      f"{p.K2:.4e} ± {p.sigma_K2:.1e}"])
        num[name]["photogrammetric"] = p.__dict__
    if rows1:
        blocks.append(Table("The paper's Table 1: principal distance, principal point, radial distortion (± 1σ) "
                            "— calibrate/table1.txt", ["camera", "c (mm)", "x0 (mm)", "y0 (mm)", "K1", "K2"], rows1))
    if stereo is not None:
        blocks.append(Table("Stereo pair — calibrate/stereo.json", ["baseline (m)", "RMS (px)", "epipolar RMS (px)",
                                                                    "pairs"],
                            [[stereo.baseline_m, stereo.rms_px, stereo.epipolar_error_px, len(stereo.pairs)]]))
        num["stereo"] = {"baseline_m": stereo.baseline_m, "rms_px": stereo.rms_px,
                         "epipolar_error_px": stereo.epipolar_error_px}
    fig = ctx.workspace.stage_dir("calibrate") / "calibration.png"
    if fig.exists():
        blocks.append(Figure("Per-view residuals and corner coverage — calibrate/calibration.png", fig.read_bytes()))
    numbers["calibration"] = num
    return Section("calibration", "Calibration", blocks)


def _adjustment(ctx: StageContext, numbers: dict) -> Section:
    qc = artifacts.qc(ctx)
    numbers["adjustment"] = qc
    network = qc.get("network") or {}
    traj = qc.get("trajectory") or {}
    counts = epoch_counts(ctx.workspace.root) or {}
    numbers["epoch_counts"] = counts
    variance = qc.get("variance_factor") or {}
    scaled = f" (covariances scaled by σ0² = {variance['factor'] ** 2:.3g})" if variance.get("applied") else ""
    rows = [["network σ0", network.get("sigma0")], ["network redundancy", network.get("redundancy")],
            ["trajectory σ0", f"{_fmt(traj.get('sigma0'))} ({variance.get('status', 'untested')}){scaled}"],
            ["epochs solved (adjust/trajectory_local.csv)", counts.get("solved")],
            ["epochs left out", counts.get("left_out")],
            ["single-camera epochs", counts.get("single_view")],
            ["flagged observations", len(qc.get("flagged", []))], ["frame", qc.get("frame_label")]]
    blocks: list = [Table("Bundle adjustment quality control — adjust/qc.json", ["quantity", "value"],
                          [[k, _fmt(v)] for k, v in rows])]
    cams = qc.get("cameras", {})
    if cams:
        blocks.append(Table("Exterior orientation precision (1σ)", ["camera", "σ rotation (mrad)", "σ position (mm)"],
                            [[n, " / ".join(f"{1e3 * s:.3f}" for s in c["sigma_rot_rad"]),
                              " / ".join(f"{1e3 * s:.1f}" for s in c["sigma_pos_m"])] for n, c in cams.items()]))
    if qc.get("flagged"):
        blocks.append(Table("Observations flagged as blunders", ["camera", "point", "kind", "frame", "test"],
                            [[f.get("camera", ""), f["point_id"], f["kind"], f.get("frame", -1), f.get("test")]
                             for f in qc["flagged"][:100]]))
    for w in qc.get("warnings", []):
        blocks.append(Text("Warning: " + w))
    return Section("adjustment", "Bundle adjustment", blocks)


def _georef(ctx: StageContext, numbers: dict) -> list[Section]:
    gdir = ctx.workspace.stage_dir("georef")
    info = json.loads((gdir / "georef.json").read_text())
    numbers["georef"] = info
    if not info.get("georeferenced"):
        return [Section("trajectory", "Trajectory", [Text("Not georeferenced: " + info.get("reason", "")),
                                                     *_epoch_blocks(_read_csv(gdir / "trajectory_local.csv"),
                                                                    local=True)])]
    sections = []
    acc = info.get("accuracy", {})
    blocks: list = []
    for role in ("control", "check"):
        s = acc.get(role)
        if s:
            blocks.append(Table(f"{role.capitalize()} points (estimated − surveyed) — georef/accuracy.json",
                                ["n", "RMSE E (m)", "RMSE N (m)", "RMSE U (m)", "RMSE horiz. (m)", "RMSE 3D (m)",
                                 "CE90 (m)", "LE90 (m)", "NEES mean", "consistency"],
                                [[s["n"], *s["rmse_enu_m"], s["rmse_horizontal_m"], s["rmse_3d_m"], s["ce90_m"],
                                  s["le90_m"], s["nees_mean"], s["consistency"]]]))
    res_path = gdir / "point_residuals.csv"
    if res_path.exists():
        pts = _read_csv(res_path)
        if pts:
            cols = list(pts[0])
            rows = [list(p.values()) for p in pts]
            blocks.append(Table("Per-point residuals — georef/point_residuals.csv", cols, rows))
            blocks.append(Figure("Residual components of control and check points", _residual_histogram(pts)))
    if (gdir / "plan_view.png").exists():
        blocks.append(Figure("Plan view: trajectories, control (▲) and check (●) points with error vectors and "
                             "precision ellipses — georef/plan_view.png", (gdir / "plan_view.png").read_bytes()))
    sections.append(Section("accuracy", "Control and check points", blocks))
    epochs = _read_csv(gdir / "trajectory.csv")
    numbers["trajectory"] = _precision_summary(epochs)
    sections.append(Section("trajectory", "Trajectory", [_tracked_point_text(gdir / "trajectory.meta.json"),
                                                          *_epoch_blocks(epochs, local=False)]))
    if info.get("rtk"):
        sections.append(_rtk(gdir / "rtk", info["rtk"]))
    return sections


def _tracked_point_text(meta_path: Path) -> Text:
    """Which body point the positions and heights are of (``trajectory.meta.json``'s ``tracked_point``)."""
    point = json.loads(meta_path.read_text(encoding="utf-8")).get("tracked_point") or {} if meta_path.exists() else {}
    text = f"The positions are of {point.get('definition', 'the tracked point')}."
    if point.get("height_above_ground_m") is not None:
        text += (f" Measured on {point['epochs']} two-camera epochs it lies {point['height_above_ground_m']:.2f} m "
                 f"(spread {point['height_spread_m']:.2f} m) above the {point['ground']}.")
    return Text(text + " Heights: WGS84 ellipsoidal (h_ell_m) and the output CRS's vertical datum "
                       "(trajectory.meta.json).")


def _epoch_blocks(epochs: list[dict], local: bool) -> list:
    if not epochs:
        return [Text("No epochs were solved.")]
    if local:
        cols = ["track_id", "frame", "t_s", "x_m", "y_m", "z_m", "n_views"]
    else:
        cols = ["track_id", "frame", "t_s", "e_m", "n_m", "u_m", "sigma_e_m", "sigma_n_m", "sigma_u_m", "lat_deg",
                "lon_deg", "h_ell_m", "n_views"]
    step = max(1, len(epochs) // MAX_EPOCH_ROWS)
    caption = "Positions per stereo frame (the paper's Table 2, with σ)" + (
        f" — every {step}th epoch; all in georef/trajectory.csv" if step > 1 else " — georef/trajectory.csv")
    blocks: list = [Table(caption, cols, [[r[c] for c in cols] for r in epochs[::step]])]
    if not local:
        blocks.insert(0, Figure("Precision along the track (1σ per axis)", _precision_figure(epochs)))
    return blocks


def _rtk(rdir: Path, summary: dict) -> Section:
    if summary.get("status") == "failed":
        return Section("rtk", "Comparison with GPS RTK", [Text(
            f"Not compared: {summary.get('reason')}. The trajectory and every other result are unaffected; "
            "the candidates searched are in georef/rtk/rtk_comparison.json.")])
    h, v = summary["horizontal"], summary["vertical"]
    rows = [["horizontal", h.get("n"), h.get("rmse_m"), h.get("median_m"), h.get("p95_m"), h.get("max_m")],
            ["vertical", v.get("n"), v.get("rmse_m"), v.get("median_m"), v.get("p95_m"), v.get("max_m")]]
    blocks: list = [
        Table("Trajectory minus GPS RTK — georef/rtk/rtk_comparison.json",
              ["component", "n", "RMSE (m)", "median (m)", "95th pct (m)", "max (m)"], rows),
        Text(f"Clock: {clock_text(summary)} ({summary.get('clock_offset_source', 'estimated')}); "
             f"vertical lever arm {summary['lever_arm_up_m']:.3f} m; "
             "horizontal antenna offset fitted (forward, left) "
             f"{_pair(summary['lever_forward_left_estimate_m'])} m."),
    ]
    if (rdir / "rtk_errors.png").exists():
        blocks.append(Figure("Errors against RTK over time — georef/rtk/rtk_errors.png",
                             (rdir / "rtk_errors.png").read_bytes()))
    return Section("rtk", "Comparison with GPS RTK", blocks)


def _precision_summary(epochs: list[dict]) -> dict:
    if not epochs:
        return {"n_epochs": 0}
    sig = np.array([[float(r["sigma_e_m"]), float(r["sigma_n_m"]), float(r["sigma_u_m"])] for r in epochs])
    return {"n_epochs": len(epochs), "median_sigma_enu_m": np.median(sig, axis=0).tolist(),
            "p95_sigma_enu_m": np.percentile(sig, 95, axis=0).tolist()}


def _precision_figure(epochs: list[dict]) -> bytes:
    fig, ax = plt.subplots(figsize=(8, 3.2), dpi=110)
    tracks = sorted({r["track_id"] for r in epochs})
    for tid in tracks:
        rows = [r for r in epochs if r["track_id"] == tid]
        t = [float(r["t_s"]) for r in rows]
        for axis, style in (("e", "-"), ("n", "--"), ("u", ":")):
            sigma_mm = [1e3 * float(r[f"sigma_{axis}_m"]) for r in rows]
            ax.plot(t, sigma_mm, style, lw=1, label=f"track {tid} σ{axis.upper()}")
    ax.set_xlabel("video time (s)")
    ax.set_ylabel("1σ (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    return _png(fig)


def _residual_histogram(points: list[dict]) -> bytes:
    fig, ax = plt.subplots(figsize=(6, 3), dpi=110)
    for key, label in (("dE_m", "dE"), ("dN_m", "dN"), ("dU_m", "dU")):
        values = [1e3 * float(p[key]) for p in points if p.get(key) not in (None, "")]
        if values:
            ax.hist(values, bins=15, alpha=0.5, label=label)
    ax.set_xlabel("residual (mm)")
    ax.set_ylabel("points")
    ax.legend()
    return _png(fig)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _read_csv(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


def _fmt(value) -> str:
    if value is None:
        return "–"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _pair(values) -> str:
    """'(a, b)' with 3 decimals, or 'n/a' when not estimated."""
    if not values or any(v is None or v != v for v in values):
        return "n/a"
    return f"({values[0]:.3f}, {values[1]:.3f})"
