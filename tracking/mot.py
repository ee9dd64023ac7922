"""Multi-object tracking metrics (CLEAR MOT, Identity, HOTA) of boxes against truth boxes, through ``motrics``.

The metrics themselves are computed by a kept library, never here: ``motrics`` 0.3.0 (pinned in
pyproject.toml). Why that library:

- ``py-motmetrics`` 1.4.0 (the last release, 2022) calls ``np.asfarray``, removed in numpy 2: it fails at the
  first ``update`` on this project's numpy 2.4 and would need a shim.
- ``trackeval`` 1.3.0 (2026-03, the HOTA authors' reference code, repackaged) runs on numpy 2 and its
  CLEAR/Identity/HOTA agree with ``motrics`` to 1e-16 on a random 200-frame, 5-identity sequence with misses,
  false positives and an identity switch (checked when this module was written). But its wheel requires
  ``opencv-python`` (a second, non-contrib OpenCV writing the same ``cv2`` package as this project's
  ``opencv-contrib-python-headless``), ``pycocotools`` and ``pillow``, and it prints an import error to stdout
  when ``pycocotools`` is absent.
- ``motrics`` needs only numpy, has a binary abi3 wheel, states bit-exact parity with TrackEval (checked in
  its CI) and computes the three metric families from one similarity matrix. It is young (alpha): it is
  pinned exactly, and ``tests/tracking/test_mot.py`` holds hand-made sequences with known answers.

Boxes are ``(x, y, w, h)`` in pixels of one image (distorted image; x, y the top-left corner). A sequence is
three parallel arrays (frame, id, box); frames need not be contiguous. Several sequences (cameras, scenes) are
scored together by :func:`concat`: each is given its own frame range and id range, which makes CLEAR and
Identity the sums over the sequences and HOTA the detection-weighted combination, as TrackEval combines
sequences.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import motrics
import numpy as np

from tracking.errors import InputError

IOU_THRESHOLD = 0.5  # the MOTChallenge convention for CLEAR and Identity


@dataclass(frozen=True)
class BoxTrack:
    """Boxes of one side (truth or tracker) of a sequence; N rows.

    Attributes:
        frame: (N,) int frame index. track_id: (N,) int identity (unique within this sequence).
        xywh_px: (N, 4) float boxes (x, y, w, h) in px.
    """

    frame: np.ndarray
    track_id: np.ndarray
    xywh_px: np.ndarray

    def __post_init__(self) -> None:
        frame = np.asarray(self.frame, dtype=np.int64).reshape(-1)
        ids = np.asarray(self.track_id, dtype=np.int64).reshape(-1)
        boxes = np.asarray(self.xywh_px, dtype=np.float64).reshape(-1, 4)
        if not len(frame) == len(ids) == len(boxes):
            raise InputError(f"BoxTrack: {len(frame)} frames, {len(ids)} ids and {len(boxes)} boxes differ in length")
        if not np.all(np.isfinite(boxes)) or np.any(boxes[:, 2:] < 0):
            raise InputError("BoxTrack: boxes must be finite with width, height >= 0")
        key = frame * (ids.max(initial=0) + 1) + ids
        if len(np.unique(key)) != len(key):
            raise InputError("BoxTrack: an id appears twice in one frame")
        object.__setattr__(self, "frame", frame)
        object.__setattr__(self, "track_id", ids)
        object.__setattr__(self, "xywh_px", boxes)

    def __len__(self) -> int:
        return len(self.frame)


@dataclass(frozen=True)
class MotScore:
    """CLEAR MOT, Identity and HOTA of a tracker against truth (fractions 0..1; MOTA may be negative).

    Attributes:
        mota, motp (mean IoU of the matches), idf1, idp, idr, hota, deta, assa, loca: the metrics.
        num_gt, num_pred: truth and tracker boxes; num_matches, num_misses, num_false_positives,
        num_switches: CLEAR counts at IoU >= ``IOU_THRESHOLD``; recall = num_matches / num_gt,
        precision = num_matches / num_pred.
    """

    mota: float
    motp: float
    idf1: float
    idp: float
    idr: float
    hota: float
    deta: float
    assa: float
    loca: float
    num_gt: int
    num_pred: int
    num_matches: int
    num_misses: int
    num_false_positives: int
    num_switches: int
    recall: float
    precision: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def concat(pairs: Sequence[tuple[BoxTrack, BoxTrack]]) -> tuple[BoxTrack, BoxTrack]:
    """One (truth, tracker) sequence from several: frames and ids shifted so that no two sequences share any."""
    truths, preds = [], []
    frame0 = id0 = 0
    for truth, pred in pairs:
        frames = np.concatenate([truth.frame, pred.frame])
        ids = np.concatenate([truth.track_id, pred.track_id])
        if not len(frames):
            continue
        df = frame0 - frames.min()
        di = id0 - ids.min()
        truths.append(BoxTrack(truth.frame + df, truth.track_id + di, truth.xywh_px))
        preds.append(BoxTrack(pred.frame + df, pred.track_id + di, pred.xywh_px))
        frame0 += int(frames.max() - frames.min()) + 1
        id0 += int(ids.max() - ids.min()) + 1
    if not truths:
        empty = BoxTrack(np.zeros(0), np.zeros(0), np.zeros((0, 4)))
        return empty, empty

    def join(parts: list[BoxTrack]) -> BoxTrack:
        return BoxTrack(np.concatenate([p.frame for p in parts]), np.concatenate([p.track_id for p in parts]),
                        np.concatenate([p.xywh_px for p in parts]))

    return join(truths), join(preds)


def _frames(side: BoxTrack, timeline: np.ndarray) -> tuple[list[list[int]], list[np.ndarray]]:
    ids: list[list[int]] = []
    boxes: list[np.ndarray] = []
    order = np.argsort(side.frame, kind="stable")
    frame, tid, xywh = side.frame[order], side.track_id[order], side.xywh_px[order]
    starts = np.searchsorted(frame, timeline, side="left")
    ends = np.searchsorted(frame, timeline, side="right")
    for a, b in zip(starts, ends):
        ids.append([int(v) for v in tid[a:b]])
        boxes.append(np.ascontiguousarray(xywh[a:b], dtype=np.float64).reshape(-1, 4))
    return ids, boxes


def mot_metrics(truth: BoxTrack, tracker: BoxTrack, iou_threshold: float = IOU_THRESHOLD) -> MotScore:
    """CLEAR MOT, Identity and HOTA of ``tracker`` against ``truth`` (box IoU similarity).

    Frames where neither side has a box do not change any metric; an empty truth raises InputError.
    """
    if not len(truth):
        raise InputError("mot_metrics: no truth boxes to score against")
    timeline = np.unique(np.concatenate([truth.frame, tracker.frame]))
    gt_ids, gt_boxes = _frames(truth, timeline)
    pr_ids, pr_boxes = _frames(tracker, timeline)
    res = motrics.evaluate(motrics.Frames(ids=gt_ids, boxes=gt_boxes), motrics.Frames(ids=pr_ids, boxes=pr_boxes),
                           iou_threshold=iou_threshold, box_format="xywh")
    c, i, h = res.clear, res.identity, res.hota
    n_pred = len(tracker)
    return MotScore(
        mota=float(c.mota), motp=float(c.motp), idf1=float(i.idf1), idp=float(i.idp), idr=float(i.idr),
        hota=float(h.hota), deta=float(h.deta), assa=float(h.assa), loca=float(h.loca),
        num_gt=int(c.num_gt), num_pred=n_pred, num_matches=int(c.num_matches), num_misses=int(c.num_misses),
        num_false_positives=int(c.num_false_positives), num_switches=int(c.num_switches),
        recall=float(c.num_matches) / max(int(c.num_gt), 1), precision=float(c.num_matches) / max(n_pred, 1),
    )


MOT_TRUTH_COLUMNS = ("frame", "person_id", "x_px", "y_px", "w_px", "h_px")


def read_mot_truth(path, *, start: int = 0, stop: int | None = None) -> BoxTrack:
    """MOT-style box truth ``frame,person_id,x_px,y_px,w_px,h_px`` (header line; extra columns ignored) of
    frames start <= frame < stop. Raises InputError when the header lacks a column or a row does not parse."""
    import csv
    from pathlib import Path

    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(line for line in fh if not line.startswith("#"))
        missing = [c for c in MOT_TRUTH_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise InputError(f"{path}: MOT truth needs columns {','.join(MOT_TRUTH_COLUMNS)}; missing {missing}")
        rows = []
        for n, r in enumerate(reader, start=2):
            try:
                rows.append([float(r[c]) for c in MOT_TRUTH_COLUMNS])
            except (TypeError, ValueError) as exc:
                raise InputError(f"{path}:{n}: not a number in {r}") from exc
    a = np.array(rows, dtype=float).reshape(-1, 6)
    keep = (a[:, 0] >= start) & (a[:, 0] < (np.inf if stop is None else stop))
    a = a[keep]
    return BoxTrack(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:6])


COAST_MAX_SIGMA_FRACTION = 1.0 / 3.0


def tracks_table_boxes(table, states: Sequence[str] = ("confirmed", "coasting"),
                       coast_max_sigma_fraction: float = COAST_MAX_SIGMA_FRACTION) -> BoxTrack:
    """The boxes of a tracks table (``tracking.human.tracks_io.TracksTable``) whose rows are in ``states``.

    A coasting row's box is the filter's prediction, reported while it is more likely than not to be the person's
    box at IoU >= 0.5: while the predicted position's σ (the row's covariance) is at most ``coast_max_sigma_fraction``
    of the box width (u) and height (v). A box of the same size shifted by d along one axis keeps IoU
    (s - d) / (s + d), which is 0.5 at d = s / 3. Rows in other states are reported as they are."""
    keep = np.isin(table.state, list(states))
    coast = table.state == "coasting"
    if coast.any():
        s_u, s_v = np.sqrt(table.cov_px2[:, 0, 0]), np.sqrt(table.cov_px2[:, 1, 1])
        f = coast_max_sigma_fraction
        keep &= ~coast | ((s_u <= f * table.bbox_xywh_px[:, 2]) & (s_v <= f * table.bbox_xywh_px[:, 3]))
    return BoxTrack(table.frame[keep], table.track_id[keep], table.bbox_xywh_px[keep])
