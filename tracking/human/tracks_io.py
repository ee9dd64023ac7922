"""The tracks table of one camera (docs/formats.md) in memory and as CSV, written atomically.

Columns: ``frame,t_s,track_id,u_px,v_px,x_px,y_px,w_px,h_px,cov_uu_px2,cov_uv_px2,cov_vv_px2,state``, then
``head_u_px,head_v_px,cov_head_uu_px2,cov_head_uv_px2,cov_head_vv_px2``.
(u, v) is the silhouette centroid (distorted px); (x, y, w, h) the bounding box; the covariance is that of
(u, v) in px²; ``state`` is tentative, confirmed, coasting or lost; the head point (``tracking.human.detections.
measure_head``: the top of the head) and its covariance are empty (NaN) where the head was not measured (a
predicted row, a head cut by the image). Tables written before the head columns existed read with NaN heads.
Lines starting with ``#`` are comments (the writer records the source video and frame size there).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import NamedTuple

import numpy as np

from tracking.atomic import atomic_write_text
from tracking.errors import InputError
from tracking.human.arrays import optional_rows

BASE_COLUMNS = ("frame", "t_s", "track_id", "u_px", "v_px", "x_px", "y_px", "w_px", "h_px",
                "cov_uu_px2", "cov_uv_px2", "cov_vv_px2", "state")
HEAD_COLUMNS = ("head_u_px", "head_v_px", "cov_head_uu_px2", "cov_head_uv_px2", "cov_head_vv_px2")
COLUMNS = BASE_COLUMNS + HEAD_COLUMNS


class TrackState(StrEnum):
    """A track's state (docs/formats.md): a candidate being judged, a person measured in this frame, a person
    predicted through a short gap, a person unseen for longer (kept for recovery). Members equal their strings."""

    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    COASTING = "coasting"
    LOST = "lost"


STATES = tuple(s.value for s in TrackState)
_NAN = float("nan")


class TrackRow(NamedTuple):
    """One row of the tracks table (fields as ``COLUMNS``; px are distorted image pixels)."""

    frame: int
    t_s: float
    track_id: int
    u_px: float
    v_px: float
    x_px: float
    y_px: float
    w_px: float
    h_px: float
    cov_uu_px2: float
    cov_uv_px2: float
    cov_vv_px2: float
    state: TrackState
    head_u_px: float = _NAN
    head_v_px: float = _NAN
    cov_head_uu_px2: float = _NAN
    cov_head_uv_px2: float = _NAN
    cov_head_vv_px2: float = _NAN

    @property
    def bbox_xywh_px(self) -> tuple[float, float, float, float]:
        return (self.x_px, self.y_px, self.w_px, self.h_px)

    @property
    def uv_px(self) -> tuple[float, float]:
        return (self.u_px, self.v_px)


@dataclass(frozen=True)
class TracksTable:
    """Long table of per-frame track states of one camera (N rows, parallel arrays).

    frame: (N,) int64; t_s: (N,) float64 s; track_id: (N,) int64; uv_px: (N, 2) float64 reference point;
    bbox_xywh_px: (N, 4) float64; cov_px2: (N, 2, 2) float64 symmetric PSD, px²; state: (N,) str;
    head_px: (N, 2) float64 head point, px, and head_cov_px2: (N, 2, 2) px², NaN where not measured (None: all NaN).
    """

    frame: np.ndarray
    t_s: np.ndarray
    track_id: np.ndarray
    uv_px: np.ndarray
    bbox_xywh_px: np.ndarray
    cov_px2: np.ndarray
    state: np.ndarray
    head_px: np.ndarray | None = None
    head_cov_px2: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.frame)
        for name, shape in (("head_px", (n, 2)), ("head_cov_px2", (n, 2, 2))):
            object.__setattr__(self, name, optional_rows(getattr(self, name), shape, f"TracksTable.{name}"))
        spec = {"frame": ((n,), np.int64), "t_s": ((n,), np.float64), "track_id": ((n,), np.int64),
                "uv_px": ((n, 2), np.float64), "bbox_xywh_px": ((n, 4), np.float64),
                "cov_px2": ((n, 2, 2), np.float64)}
        for name, (shape, dtype) in spec.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape:
                raise InputError(f"TracksTable.{name} must have shape {shape}, got {value.shape}")
            value = value.astype(dtype)
            if dtype == np.float64 and not np.all(np.isfinite(value)):
                raise InputError(f"TracksTable.{name} contains NaN or inf")
            object.__setattr__(self, name, value)
        state = np.asarray(self.state, dtype=object).reshape(-1)
        if state.shape != (n,):
            raise InputError(f"TracksTable.state must have shape ({n},), got {state.shape}")
        bad = sorted({str(v) for v in state} - set(STATES))
        if bad:
            raise InputError(f"TracksTable.state must be one of {STATES}, got {bad}")
        object.__setattr__(self, "state", state.astype(str))
        if n:
            cov = self.cov_px2
            if not np.allclose(cov[:, 0, 1], cov[:, 1, 0]) or np.any(cov[:, 0, 0] < 0) or np.any(cov[:, 1, 1] < 0):
                raise InputError("TracksTable.cov_px2 must be symmetric with non-negative variances")
            if np.any(self.bbox_xywh_px[:, 2:] < 0):
                raise InputError("TracksTable.bbox_xywh_px width/height must be >= 0")

    def __len__(self) -> int:
        return len(self.frame)

    @staticmethod
    def from_rows(rows: Iterable[Sequence]) -> TracksTable:
        """Rows ordered as ``COLUMNS`` (18 values each, or the 13 of ``BASE_COLUMNS``: no head measured)."""
        rows = [tuple(r) + (_NAN,) * len(HEAD_COLUMNS) if len(r) == len(BASE_COLUMNS) else tuple(r) for r in rows]
        for r in rows:
            if len(r) != len(COLUMNS):
                raise InputError(f"TracksTable row needs {len(COLUMNS)} values {COLUMNS}, got {len(r)}")
        if not rows:
            return TracksTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 2)),
                               np.zeros((0, 4)), np.zeros((0, 2, 2)), np.zeros(0, str))
        cols = list(zip(*rows))
        f = np.array(cols[3:12], dtype=np.float64).T
        cov = np.stack([f[:, 6], f[:, 7], f[:, 7], f[:, 8]], axis=1).reshape(-1, 2, 2)
        h = np.array(cols[13:18], dtype=np.float64).T
        hcov = np.stack([h[:, 2], h[:, 3], h[:, 3], h[:, 4]], axis=1).reshape(-1, 2, 2)
        return TracksTable(np.array(cols[0], np.int64), np.array(cols[1], np.float64), np.array(cols[2], np.int64),
                           f[:, 0:2], f[:, 2:6], cov, np.array(cols[12], dtype=object), h[:, 0:2], hcov)

    @staticmethod
    def concat(tables: Sequence[TracksTable]) -> TracksTable:
        rows = [r for t in tables for r in t.rows()]
        return TracksTable.from_rows(rows)

    def rows(self) -> list[tuple]:
        """The table as tuples ordered as ``COLUMNS``."""
        out = []
        for i in range(len(self)):
            c, hc = self.cov_px2[i], self.head_cov_px2[i]
            out.append((int(self.frame[i]), float(self.t_s[i]), int(self.track_id[i]), *map(float, self.uv_px[i]),
                        *map(float, self.bbox_xywh_px[i]), float(c[0, 0]), float(c[0, 1]), float(c[1, 1]),
                        str(self.state[i]), *map(float, self.head_px[i]), float(hc[0, 0]), float(hc[0, 1]),
                        float(hc[1, 1])))
        return out

    def select(self, keep: np.ndarray) -> TracksTable:
        return TracksTable(self.frame[keep], self.t_s[keep], self.track_id[keep], self.uv_px[keep],
                           self.bbox_xywh_px[keep], self.cov_px2[keep], self.state[keep], self.head_px[keep],
                           self.head_cov_px2[keep])

    def of_track(self, track_id: int) -> TracksTable:
        return self.select(self.track_id == track_id)

    def track_ids(self) -> list[int]:
        return sorted({int(v) for v in self.track_id})


def format_tracks_csv(table: TracksTable, comments: Sequence[str] = ()) -> str:
    """CSV text of a tracks table (comment lines first, then the header)."""
    buf = io.StringIO()
    for line in comments:
        buf.write("# " + " ".join(str(line).split()) + "\n")
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for r in table.rows():
        writer.writerow([r[0], f"{r[1]:.6f}", r[2], *(f"{v:.4f}" for v in r[3:9]),
                         *(f"{v:.6g}" for v in r[9:12]), r[12], *(_cell(v, ".4f") for v in r[13:15]),
                         *(_cell(v, ".6g") for v in r[15:18])])
    return buf.getvalue()


def _cell(value: float, fmt: str) -> str:
    """A float cell; NaN (not measured) is an empty cell."""
    return "" if not np.isfinite(value) else format(value, fmt)


def write_tracks_csv(table: TracksTable, path: str | os.PathLike, comments: Sequence[str] = ()) -> Path:
    """Write the table to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{path}: the output folder does not exist (create {path.parent} first)")
    return atomic_write_text(path, format_tracks_csv(table, comments))


def parse_tracks_csv(text: str, source: str = "<text>") -> TracksTable:
    """Parse tracks-table CSV text; columns may come in any order; ``InputError`` names the bad line."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{source}: empty tracks table (expected header {','.join(COLUMNS)})")
    reader = csv.reader(lines)
    header = [h.strip().lower() for h in next(reader)]
    missing = [c for c in BASE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{source}: tracks table lacks columns {missing} (header must be {','.join(COLUMNS)})")
    idx = [header.index(c) for c in BASE_COLUMNS]
    head_idx = [header.index(c) for c in HEAD_COLUMNS] if all(c in header for c in HEAD_COLUMNS) else []
    rows = []
    for k, rec in enumerate(reader, start=2):
        try:
            v = [rec[i].strip() for i in idx]
            head = tuple(float(rec[i]) if rec[i].strip() else _NAN for i in head_idx) or (_NAN,) * len(HEAD_COLUMNS)
            rows.append((int(v[0]), float(v[1]), int(v[2]), *(float(x) for x in v[3:12]), v[12], *head))
        except (ValueError, IndexError) as exc:
            raise InputError(f"{source}: bad tracks row {k} ({exc}): {','.join(rec)}") from None
    try:
        return TracksTable.from_rows(rows)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None


def read_tracks_csv(path: str | os.PathLike) -> TracksTable:
    """Read a tracks table written by :func:`write_tracks_csv` (or by hand in the same format)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: tracks table not found")
    return parse_tracks_csv(path.read_text(encoding="utf-8"), str(path))


class RowBuffer:
    """Tracks-table rows in growing numpy blocks (about 100 bytes a row, no Python objects per row)."""

    def __init__(self) -> None:
        self._num = np.zeros((1024, 17))
        self._state = np.zeros(1024, np.int8)
        self.n = 0

    def extend(self, rows) -> None:
        for r in rows:
            if self.n == len(self._num):
                self._num = np.concatenate([self._num, np.zeros_like(self._num)])
                self._state = np.concatenate([self._state, np.zeros_like(self._state)])
            self._num[self.n, :12] = r[:12]  # the numeric fields of a TrackRow, in COLUMNS order
            self._num[self.n, 12:] = r[13:18]
            self._state[self.n] = STATES.index(r.state)
            self.n += 1

    def table(self) -> TracksTable:
        """The rows sorted by frame then track (confirmation releases earlier frames late)."""
        order = np.lexsort((self._num[: self.n, 2], self._num[: self.n, 0]))
        self._num[: self.n] = self._num[order]
        self._state[: self.n] = self._state[order]
        a = self._num[: self.n]
        cov = np.stack([a[:, 9], a[:, 10], a[:, 10], a[:, 11]], axis=1).reshape(-1, 2, 2)
        hcov = np.stack([a[:, 14], a[:, 15], a[:, 15], a[:, 16]], axis=1).reshape(-1, 2, 2)
        return TracksTable(a[:, 0].astype(np.int64), a[:, 1], a[:, 2].astype(np.int64), a[:, 3:5], a[:, 5:9], cov,
                           np.array(STATES, dtype=object)[self._state[: self.n]], a[:, 12:14], hcov)
