"""Tables shaped like the thesis's Tables 4.1–4.3 (CSV + Markdown) and a plot of inaccuracy over time."""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracking.atomic import atomic_write_text, public_mode
from tracking.zoo.evaluation import MultiObjectScore, TrackerRun, TrackerScore

DISPLAY_NAMES = {
    "boosting": "Boosting", "csrt": "CSRT", "dlib": "Correlation (dlib)", "gmm_human": "GMM human",
    "hsv": "HSV", "kcf": "KCF",
    "medianflow": "Medianflow", "mil": "MIL", "mosse": "Mosse", "pattern": "Pattern matching",
    "simple_background": "Simple background", "tld": "TLD",
}
"""Registry name -> the name the thesis's tables use."""

LOSS_REPORT_OK = 0.9
"""Thesis 4.3: a tracker reports losses reliably when it reports > 90 % of the reference's losses."""
RECOVERY_OK = 0.8
"""Thesis 4.3: a tracker recovers when > 80 % of the reference's detections are matched."""


@dataclass(frozen=True)
class Table:
    """A small text table: ``columns`` header cells and ``rows`` of cells (strings)."""

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows(self.rows)
        return buf.getvalue()

    def to_markdown(self) -> str:
        lines = [f"**{self.title}**", "", "| " + " | ".join(self.columns) + " |",
                 "| " + " | ".join("---" for _ in self.columns) + " |"]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        return "\n".join(lines) + "\n"


def display_name(label: str) -> str:
    """Thesis-style name of a run label (labels like ``hsv`` or ``kcf``; unknown labels unchanged)."""
    return DISPLAY_NAMES.get(label, label)


def _num(value: float, digits: int = 2) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _ratio(value: float, ok_threshold: float) -> str:
    if not math.isfinite(value):
        return "n/a"
    return f"{'Yes' if value > ok_threshold else 'No'} ({100 * value:.2f}%)"


def accuracy_table(scores: Sequence[TrackerScore], title: str) -> Table:
    """Tables 4.1/4.2: tracker, speed [FPS], mean and σ of inaccuracy [px], frames compared / total."""
    rows = sorted(scores, key=lambda s: (display_name(s.label).lower(), s.object_id))
    multi = len({s.object_id for s in scores}) > 1
    return Table(
        title=title,
        columns=("Tracker", "Speed [FPS]", "mean X [px]", "sigma X [px]", "frames compared"),
        rows=tuple((display_name(s.label) + (f" #{s.object_id}" if multi else ""), _num(s.fps),
                    _num(s.inaccuracy_mean_px), _num(s.inaccuracy_std_px), f"{s.n_compared}/{s.n_frames}")
                   for s in rows),
    )


def abilities_table(occlusion: Sequence[TrackerScore], multiple: Sequence[MultiObjectScore] | None,
                    title: str) -> Table:
    """Table 4.3: loss reporting and recovery (occlusion clip), multiple objects and identity after
    mutual occlusion (multi-object clip; "n/a" where not measured)."""
    multi = {m.label: m for m in multiple or ()}
    labels = sorted({s.label for s in occlusion} | set(multi), key=lambda lab: display_name(lab).lower())
    occ = {s.label: s for s in occlusion if s.object_id == 0}
    rows = []
    for label in labels:
        s, m = occ.get(label), multi.get(label)
        rows.append((
            display_name(label),
            _ratio(s.loss_report_ratio, LOSS_REPORT_OK) if s else "n/a",
            _ratio(s.recovery_ratio, RECOVERY_OK) if s else "n/a",
            _multi(m.tracks_multiple, m.ratio_before) if m else "n/a",
            _multi(m.correct_after_occlusion, m.ratio_after) if m else "n/a",
        ))
    return Table(
        title=title,
        columns=("Tracker", "Report object lost (ratio of successful detections)",
                 "Recovers from full occlusion (ratio of successful tracking)", "Ability to track multiple objects",
                 "Able to track correctly after mutual occlusion of tracked objects"),
        rows=tuple(rows),
    )


def _multi(ok: bool, ratios: Sequence[float]) -> str:
    parts = ", ".join(_num(100 * r, 0) + "%" for r in ratios)
    return f"{'Yes' if ok else 'No'} ({parts})"


def write_table(table: Table, out_dir: Path, stem: str) -> tuple[Path, Path]:
    """Write ``<stem>.csv`` and ``<stem>.md`` into ``out_dir`` atomically; returns both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / f"{stem}.csv", out_dir / f"{stem}.md"
    atomic_write_text(csv_path, table.to_csv())
    atomic_write_text(md_path, table.to_markdown())
    return csv_path, md_path


def plot_inaccuracy(runs: Sequence[TrackerRun], reference_centre_px: Mapping[int, np.ndarray], path: Path,
                    title: str = "Inaccuracy over time", skip: Sequence[str] = ()) -> Path:
    """Plot each run's distance to the reference centre (px) against frame; writes a PNG atomically.

    ``reference_centre_px``: object_id -> (N, 2) reference centres on the runs' frames; labels in
    ``skip`` (e.g. the reference itself) are left out. Lost frames are gaps.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(10, 5), dpi=100)
    multi = len({r.object_id for r in runs}) > 1
    for run in runs:
        if run.label in skip or run.object_id not in reference_centre_px:
            continue
        dist = np.linalg.norm(run.centre_px - reference_centre_px[run.object_id], axis=1)
        ax.plot(run.frame, dist, lw=0.8, label=display_name(run.label) + (f" #{run.object_id}" if multi else ""))
    ax.set_xlabel("frame")
    ax.set_ylabel("inaccuracy [px]")
    ax.set_yscale("symlog", linthresh=10)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png")
        os.chmod(tmp, public_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


def runs_to_csv(runs: Sequence[TrackerRun]) -> str:
    """Per-frame boxes of every run: ``frame,tracker,object,ok,x_px,y_px,w_px,h_px,update_ms``."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(("frame", "tracker", "object", "ok", "x_px", "y_px", "w_px", "h_px", "update_ms"))
    for run in runs:
        for i, frame in enumerate(run.frame):
            box = ("", "", "", "") if not run.ok[i] else tuple(f"{v:.2f}" for v in run.bbox_px[i])
            writer.writerow((int(frame), run.label, run.object_id, int(run.ok[i]), *box,
                             f"{1000 * run.update_s[i]:.3f}"))
    return buf.getvalue()


def runs_from_csv(text: str, source: str = "runs.csv") -> list[TrackerRun]:
    """Inverse of ``runs_to_csv`` (``init_ok`` is taken as True); raises InputError naming ``source``."""
    from tracking.errors import InputError

    reader = csv.DictReader(io.StringIO(text))
    need = {"frame", "tracker", "object", "ok", "x_px", "y_px", "w_px", "h_px", "update_ms"}
    if not need <= set(reader.fieldnames or ()):
        raise InputError(f"{source}: expected the columns {sorted(need)} written by eval-trackers")
    groups: dict[tuple[str, int], list[tuple[int, bool, tuple[float, ...], float]]] = {}
    for lineno, row in enumerate(reader, start=2):
        try:
            ok = row["ok"] == "1"
            box = tuple(float(row[k]) for k in ("x_px", "y_px", "w_px", "h_px")) if ok else (math.nan,) * 4
            item = (int(row["frame"]), ok, box, float(row["update_ms"]) / 1000.0)
            groups.setdefault((row["tracker"], int(row["object"])), []).append(item)
        except ValueError as exc:
            raise InputError(f"{source}: row {lineno}: {exc}") from exc
    runs = []
    for (label, obj), items in groups.items():
        if len({i[0] for i in items}) != len(items):
            raise InputError(f"{source}: tracker {label!r} object {obj} has more than one row for a frame "
                             "(two runs with the same label?)")
        runs.append(TrackerRun(label=label, object_id=obj, frame=np.array([i[0] for i in items], int),
                               ok=np.array([i[1] for i in items], bool),
                               bbox_px=np.array([i[2] for i in items], float).reshape(-1, 4),
                               update_s=np.array([i[3] for i in items], float), init_ok=True))
    if not runs:
        raise InputError(f"{source}: no runs")
    return runs


def write_text(path: Path, text: str) -> Path:
    """Write a UTF-8 text file atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)
    return path
