"""The plain OpenCV people tracker of issue 14, kept as the baseline every people-tracker number is compared to.

MOG2 with shadow detection (shadow pixels dropped), opening 3x3 then dilation 3 px wide x 5 px tall, connected
components that are taller than wide with area >= 120 px² as detections, association by box IoU with the
Hungarian method (``scipy.optimize.linear_sum_assignment``) against constant-velocity predicted boxes, 3 hits to
confirm, 5 missed frames to drop; a confirmed track reports its detection's box on the frames it is matched.
It is deliberately plain (no tuning): it is the "40-line script" of MEASURED.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) IoU of (x, y, w, h) boxes."""
    ax0, ay0, ax1, ay1 = a[:, 0:1], a[:, 1:2], a[:, 0:1] + a[:, 2:3], a[:, 1:2] + a[:, 3:4]
    bx0, by0, bx1, by1 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    iw = np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0, None)
    ih = np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0, None)
    inter = iw * ih
    return inter / np.maximum(a[:, 2:3] * a[:, 3:4] + b[:, 2] * b[:, 3] - inter, 1e-9)


@dataclass
class _BoxTrack:
    tid: int
    box: np.ndarray
    vel: np.ndarray
    hits: int = 1
    misses: int = 0


class PlainMog2Tracker:
    """The plain OpenCV baseline (module docstring); ``step(image)`` returns [(id, box)] of confirmed tracks."""

    def __init__(self, min_area_px: float = 120.0, min_iou: float = 0.1, confirm_hits: int = 3,
                 drop_misses: int = 5) -> None:
        self.mog = cv2.createBackgroundSubtractorMOG2(detectShadows=True)
        self.open = np.ones((3, 3), np.uint8)
        self.dilate = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 5))
        self.min_area_px, self.min_iou = min_area_px, min_iou
        self.confirm_hits, self.drop_misses = confirm_hits, drop_misses
        self.tracks: list[_BoxTrack] = []
        self._next = 1

    def detect(self, image: np.ndarray) -> np.ndarray:
        fg = self.mog.apply(image)
        fg = np.where(fg == 255, 255, 0).astype(np.uint8)  # 127 = shadow
        fg = cv2.dilate(cv2.morphologyEx(fg, cv2.MORPH_OPEN, self.open), self.dilate)
        n, _, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        s = stats[1:]
        keep = (s[:, cv2.CC_STAT_AREA] >= self.min_area_px) & (s[:, cv2.CC_STAT_HEIGHT] > s[:, cv2.CC_STAT_WIDTH])
        return s[keep, :4].astype(float)

    def step(self, image: np.ndarray) -> list[tuple[int, np.ndarray]]:
        det = self.detect(image)
        for t in self.tracks:
            t.box = t.box + t.vel
        pred = np.array([t.box for t in self.tracks]).reshape(-1, 4)
        matched_t, matched_d = set(), set()
        if len(pred) and len(det):
            iou = box_iou(pred, det)
            rows, cols = linear_sum_assignment(-iou)
            for r, c in zip(rows, cols):
                if iou[r, c] >= self.min_iou:
                    t = self.tracks[r]
                    t.vel = 0.5 * t.vel + 0.5 * (det[c] - (t.box - t.vel))
                    t.box, t.hits, t.misses = det[c].copy(), t.hits + 1, 0
                    matched_t.add(r)
                    matched_d.add(c)
        out = []
        for r, t in enumerate(self.tracks):
            if r not in matched_t:
                t.misses += 1
            elif t.hits >= self.confirm_hits:
                out.append((t.tid, t.box.copy()))
        self.tracks = [t for t in self.tracks if t.misses <= self.drop_misses]
        for c in range(len(det)):
            if c not in matched_d:
                self.tracks.append(_BoxTrack(self._next, det[c].copy(), np.zeros(4)))
                self._next += 1
        return out


def run_plain_mog2(video, *, start: int = 0, stop: int | None = None):
    """``PlainMog2Tracker`` over frames [start, stop) of a video (it learns from frame ``start``); returns the
    confirmed boxes as a ``tracking.mot.BoxTrack`` (frame numbers of the video) and the number of frames read."""
    from tracking.mot import BoxTrack

    cap = cv2.VideoCapture(str(video))
    if start:
        cap.set(cv2.CAP_PROP_POS_FRAMES, start)
    tracker = PlainMog2Tracker()
    frames, ids, boxes = [], [], []
    k = start
    try:
        while stop is None or k < stop:
            ok, image = cap.read()
            if not ok:
                break
            for tid, box in tracker.step(image):
                frames.append(k)
                ids.append(tid)
                boxes.append(box)
            k += 1
    finally:
        cap.release()
    return BoxTrack(np.array(frames), np.array(ids), np.array(boxes).reshape(-1, 4)), k - start
