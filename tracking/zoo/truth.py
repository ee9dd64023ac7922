"""True object positions for tracker evaluation: a small CSV, one row per object and frame.

Columns (header required, ``#`` comments allowed): ``frame``, optional ``object`` (integer id, default 0),
and either the centre ``u_px,v_px`` or the box ``x_px,y_px,w_px,h_px`` (the centre is used). An empty
position means the object is not visible in that frame (the reference "lost" it).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from tracking.errors import InputError


def read_truth_csv(path: str | os.PathLike) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Read a truth file: object_id -> (frame (M,) int, centre_px (M, 2) float64, NaN = not visible).

    Raises InputError naming the file, line and the expected columns.
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        lines = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    cols = {c.strip().lower() for c in reader.fieldnames or ()}
    centre = {"u_px", "v_px"} <= cols
    box = {"x_px", "y_px", "w_px", "h_px"} <= cols
    if "frame" not in cols or not (centre or box):
        raise InputError(f"{path}: expected header frame[,object],u_px,v_px or frame[,object],x_px,y_px,w_px,h_px; "
                         f"got {sorted(cols)}")
    rows: dict[int, list[tuple[int, float, float]]] = {}
    for lineno, raw in enumerate(reader, start=2):
        row = {k.strip().lower(): (v or "").strip() for k, v in raw.items() if k is not None}
        try:
            frame = int(row["frame"])
            obj = int(row.get("object") or 0)
            if centre:
                u, v = _opt(row["u_px"]), _opt(row["v_px"])
            else:
                x, y, w, h = (_opt(row[k]) for k in ("x_px", "y_px", "w_px", "h_px"))
                u, v = x + w / 2.0, y + h / 2.0
        except (ValueError, KeyError) as exc:
            raise InputError(f"{path}: data row {lineno}: {exc}; numbers expected (empty = not visible)") from exc
        if frame < 0:
            raise InputError(f"{path}: data row {lineno}: frame must be >= 0, got {frame}")
        rows.setdefault(obj, []).append((frame, u, v))
    if not rows:
        raise InputError(f"{path}: no truth rows")
    out = {}
    for obj, items in rows.items():
        arr = np.array(sorted(items), dtype=np.float64)
        if len(np.unique(arr[:, 0])) != len(arr):
            raise InputError(f"{path}: object {obj} has more than one row for the same frame")
        out[obj] = (arr[:, 0].astype(int), arr[:, 1:3].copy())
    return out


def _opt(text: str) -> float:
    value = float(text) if text else math.nan
    if math.isinf(value):
        raise ValueError(f"infinite value {text!r}")
    return value
