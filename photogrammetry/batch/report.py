"""The batch report: per sequence its status (or the reason it failed), accuracy at the check points, precision
and the RTK comparison; across sequences the distributions. ``batch.json``, ``batch.csv``, ``batch.html``,
written atomically. Lengths in metres, times in seconds; every number is read from the sequence's own
``report/report.json`` (what ``stereotrack run`` writes), none recomputed.
"""

from __future__ import annotations

import csv
import html
import io
import json
from pathlib import Path

import numpy as np

from photogrammetry.atomic import atomic_write_text

COLUMNS = ("name", "status", "reason", "seconds", "epochs", "control_rmse_m", "check_rmse_m", "network_sigma0",
           "trajectory_sigma0", "median_sigma_e_m", "median_sigma_n_m", "median_sigma_u_m", "rtk_status",
           "rtk_horizontal_rmse_m", "rtk_vertical_rmse_m", "rtk_clock_offset_s", "calibration_shared", "output")
DISTRIBUTED = ("seconds", "epochs", "check_rmse_m", "control_rmse_m", "median_sigma_e_m", "median_sigma_n_m",
               "rtk_horizontal_rmse_m")


def sequence_row(record: dict) -> dict:
    """One row of the table: the batch's record of the sequence and the numbers of its report.json."""
    row = {c: None for c in COLUMNS}
    row.update({k: record.get(k) for k in ("name", "status", "reason", "seconds", "calibration_shared", "output")})
    path = Path(record["output"]) / "report" / "report.json" if record.get("output") else None
    if record.get("status") != "ok" or path is None or not path.is_file():
        return row
    rep = json.loads(path.read_text(encoding="utf-8"))
    network = rep.get("adjustment", {}).get("network", {})
    traj = rep.get("trajectory", {})
    sigma = traj.get("median_sigma_enu_m") or [None, None, None]
    rtk = (rep.get("georef") or {}).get("rtk") or {}
    row.update(epochs=traj.get("n_epochs"), control_rmse_m=network.get("control_rmse_m"),
               check_rmse_m=network.get("check_rmse_m"), network_sigma0=network.get("sigma0"),
               trajectory_sigma0=rep.get("adjustment", {}).get("trajectory", {}).get("sigma0"),
               median_sigma_e_m=sigma[0], median_sigma_n_m=sigma[1], median_sigma_u_m=sigma[2],
               rtk_status=rtk.get("status"), rtk_horizontal_rmse_m=(rtk.get("horizontal") or {}).get("rmse_m"),
               rtk_vertical_rmse_m=(rtk.get("vertical") or {}).get("rmse_m"),
               rtk_clock_offset_s=rtk.get("clock_offset_s"))
    return row


def distributions(rows: list[dict]) -> dict:
    """Per column of ``DISTRIBUTED``: n, min, median, p90, max over the sequences that have it."""
    out = {}
    for c in DISTRIBUTED:
        v = np.array([r[c] for r in rows if isinstance(r.get(c), (int, float))], float)
        if len(v):
            out[c] = {"n": int(len(v)), "min": float(v.min()), "median": float(np.median(v)),
                      "p90": float(np.percentile(v, 90)), "max": float(v.max())}
    return out


def write_batch_report(batch: dict, out_dir: Path) -> dict[str, Path]:
    """``batch.json``, ``batch.csv`` and ``batch.html`` in ``out_dir`` from ``run_batch``'s record."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [sequence_row(r) for r in batch["sequences"]]
    failed = [r for r in rows if r["status"] != "ok"]
    doc = {"sequences": rows, "distributions": distributions(rows), "failed": len(failed),
           "ok": len(rows) - len(failed), "seconds": batch["seconds"], "rigs": batch["rigs"],
           "cluster": batch["cluster"]}
    paths = {"json": out_dir / "batch.json", "csv": out_dir / "batch.csv", "html": out_dir / "batch.html"}
    atomic_write_text(paths["json"], json.dumps(doc, indent=1))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(paths["csv"], buf.getvalue())
    atomic_write_text(paths["html"], _html(doc))
    return paths


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def _html(doc: dict) -> str:
    shown = ("name", "status", "seconds", "epochs", "control_rmse_m", "check_rmse_m", "median_sigma_e_m",
             "median_sigma_n_m", "rtk_status", "rtk_horizontal_rmse_m", "reason")
    head = "".join(f"<th>{c}</th>" for c in shown)
    body = "".join(f"<tr class='{'ok' if r['status'] == 'ok' else 'failed'}'>"
                   + "".join(f"<td>{_cell(r[c])}</td>" for c in shown) + "</tr>" for r in doc["sequences"])
    dist = "".join(f"<tr><td>{c}</td><td>{d['n']}</td><td>{d['min']:.4g}</td><td>{d['median']:.4g}</td>"
                   f"<td>{d['p90']:.4g}</td><td>{d['max']:.4g}</td></tr>" for c, d in doc["distributions"].items())
    rigs = "; ".join(", ".join(html.escape(n) for n in rig) for rig in doc["rigs"])
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>stereotrack batch</title>
<style>body{{font:13px system-ui,sans-serif;margin:16px}}table{{border-collapse:collapse;margin:8px 0}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}
td:first-child,th:first-child,td:last-child,th:last-child{{text-align:left}}
tr.failed td{{color:#b00}}</style></head><body>
<h1>stereotrack batch: {doc['ok']} sequences done, {doc['failed']} failed, {doc['seconds']:.1f} s</h1>
<p>Cluster: {html.escape(doc['cluster'])}. Rigs (one calibration each): {rigs}.</p>
<h2>Sequences</h2>
<table><tr>{head}</tr>{body}</table>
<p>Lengths in metres: control and check RMSE of the network adjustment, the trajectory's median stated σ (east,
north), the RTK comparison's horizontal RMSE where the sequence has a GNSS log.</p>
<h2>Across sequences</h2>
<table><tr><th>quantity</th><th>n</th><th>min</th><th>median</th><th>p90</th><th>max</th></tr>{dist}</table>
</body></html>
"""
