"""Tracker evaluation harness (thesis 4.3): speed, inaccuracy, loss reporting, recovery, several objects.

``run_trackers`` initialises every set-up tracker on the first frame and times ``update`` alone on every
later frame. ``score_runs`` compares each run with a reference — another run (the thesis's
"representative" tracker) or known true centres — per object:

* frames/s = updates / total update time;
* inaccuracy = distance between box centres (px) on frames where both report the object: mean, σ
  (sample standard deviation, ddof = 1);
* loss-report ratio = frames where the tracker reports a loss / frames where the reference has none;
* recovery ratio = frames where the tracker reports the object within ``recovery_threshold_px`` of the
  reference / frames where the reference sees it (thesis: 80 px, about the robot's diameter).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from tracking.errors import InputError
from tracking.zoo.base import BBox, as_bgr_image, check_bbox
from tracking.zoo.registry import create_tracker, normalize_name

RECOVERY_THRESHOLD_PX = 80.0


@dataclass(frozen=True)
class TrackerSetup:
    """One tracker instance to run: registry ``name``, the object it follows and its initial box.

    ``options`` go to the tracker's constructor (e.g. ``{"background": image}`` for simple_background);
    ``label`` names the run in tables (defaults to ``name``).
    """

    name: str
    bbox: BBox
    object_id: int = 0
    options: Mapping[str, object] = field(default_factory=dict)
    label: str = ""

    @property
    def key(self) -> tuple[str, int]:
        """(label, object_id): unique per run."""
        return (self.label or normalize_name(self.name), self.object_id)


@dataclass(frozen=True)
class TrackerRun:
    """What one tracker reported for one object.

    Attributes:
        label, object_id: which run.
        frame: (N,) int frame indices of the updates (the first frame, used for init, is not included).
        ok: (N,) bool, True where the tracker reported the object.
        bbox_px: (N, 4) float64 (x, y, w, h), NaN where ``ok`` is False.
        update_s: (N,) float64 wall time of each ``update`` call, seconds.
        init_ok: what ``init`` returned.
    """

    label: str
    object_id: int
    frame: np.ndarray
    ok: np.ndarray
    bbox_px: np.ndarray
    update_s: np.ndarray
    init_ok: bool

    @property
    def centre_px(self) -> np.ndarray:
        """(N, 2) box centres (u, v), NaN where lost."""
        return self.bbox_px[:, :2] + self.bbox_px[:, 2:] / 2.0

    @property
    def fps(self) -> float:
        """Updates per second of update time (NaN when nothing was timed)."""
        total = float(self.update_s.sum())
        return len(self.update_s) / total if total > 0 else float("nan")


@dataclass(frozen=True)
class TrackerScore:
    """Scores of one run against a reference (truth or a reference run) for the same object.

    ``n_compared`` frames had both reporting the object; ratios are NaN when their denominator is 0.
    """

    label: str
    object_id: int
    fps: float
    n_frames: int
    n_compared: int
    inaccuracy_mean_px: float
    inaccuracy_std_px: float
    n_reference_lost: int
    loss_report_ratio: float
    n_reference_seen: int
    recovery_ratio: float


def run_trackers(frames: Iterable[np.ndarray], setups: Sequence[TrackerSetup],
                 max_frames: int | None = None) -> list[TrackerRun]:
    """Run every set-up tracker over the frames (init on the first, ``update`` timed on the rest).

    Args:
        frames: (H, W, 3) uint8 BGR images in order, or ``tracking.video.Frame`` values (anything with
            ``.image`` and ``.index``; e.g. ``iter_frames(path)``), whose file frame numbers are kept.
        setups: trackers to run; each gets its own instance (several objects = several setups).
        max_frames: stop after this many frames in total (None: all).

    Raises InputError for no frames, duplicate (label, object) keys, a bad box or tracker name.
    """
    if not setups:
        raise InputError("no trackers to evaluate")
    keys = [s.key for s in setups]
    if len(set(keys)) != len(keys):
        raise InputError(f"duplicate tracker/object pairs in {keys}; give each setup a distinct label")
    iterator = iter(frames)
    first = next(iterator, None)
    if first is None:
        raise InputError("the video has no frames")
    first, _ = _image_and_index(first, 0)
    trackers, init_ok = [], []
    for setup in setups:
        check_bbox(setup.bbox, first.shape, name=f"{setup.key[0]} object {setup.object_id} bbox")
        tracker = create_tracker(setup.name, **dict(setup.options))
        trackers.append(tracker)
        init_ok.append(bool(tracker.init(first, setup.bbox)))
    n = len(setups)
    frame_idx: list[int] = []
    ok_rows: list[list[bool]] = []
    box_rows: list[list[BBox | None]] = []
    time_rows: list[list[float]] = []
    for count, item in enumerate(iterator, start=1):
        if max_frames is not None and count >= max_frames:
            break
        img, index = _image_and_index(item, count)
        oks, boxes, times = [False] * n, [None] * n, [0.0] * n
        for k, tracker in enumerate(trackers):
            if not init_ok[k]:
                continue
            t0 = time.perf_counter()
            ok, box = tracker.update(img)
            times[k] = time.perf_counter() - t0
            oks[k], boxes[k] = bool(ok and box is not None), box if ok else None
        frame_idx.append(index)
        ok_rows.append(oks)
        box_rows.append(boxes)
        time_rows.append(times)
    runs = []
    for k, setup in enumerate(setups):
        bbox = np.full((len(frame_idx), 4), np.nan)
        for i, row in enumerate(box_rows):
            if row[k] is not None:
                bbox[i] = row[k]
        runs.append(TrackerRun(label=setup.key[0], object_id=setup.object_id, frame=np.asarray(frame_idx, int),
                               ok=np.array([r[k] for r in ok_rows], bool).reshape(-1), bbox_px=bbox,
                               update_s=np.array([r[k] for r in time_rows], float).reshape(-1),
                               init_ok=init_ok[k]))
    return runs


def _image_and_index(item: object, fallback_index: int) -> tuple[np.ndarray, int]:
    image = getattr(item, "image", item)
    index = int(getattr(item, "index", fallback_index))
    return as_bgr_image(image, f"frame {index}"), index


def score_against(run: TrackerRun, reference_centre_px: np.ndarray,
                  recovery_threshold_px: float = RECOVERY_THRESHOLD_PX,
                  frame_mask: np.ndarray | None = None) -> TrackerScore:
    """Score a run against reference centres (N, 2) on the same frames (NaN rows: reference lost).

    ``frame_mask`` (N,) bool restricts every count to the selected frames (None: all).
    """
    ref = np.asarray(reference_centre_px, dtype=np.float64)
    if ref.shape != (len(run.frame), 2):
        raise InputError(f"reference centres have shape {ref.shape}, expected ({len(run.frame)}, 2)")
    if not recovery_threshold_px > 0:
        raise InputError(f"recovery threshold must be > 0 px, got {recovery_threshold_px}")
    keep = np.ones(len(run.frame), bool) if frame_mask is None else np.asarray(frame_mask, bool)
    ref_seen = np.isfinite(ref).all(axis=1) & keep
    both = ref_seen & run.ok
    dist = np.linalg.norm(run.centre_px[both] - ref[both], axis=1)
    n_lost, n_seen = int((~ref_seen & keep).sum()), int(ref_seen.sum())
    close = np.zeros(len(run.frame), bool)
    close[both] = dist <= recovery_threshold_px
    return TrackerScore(
        label=run.label, object_id=run.object_id, fps=run.fps, n_frames=len(run.frame), n_compared=int(both.sum()),
        inaccuracy_mean_px=float(dist.mean()) if dist.size else float("nan"),
        inaccuracy_std_px=float(dist.std(ddof=1)) if dist.size > 1 else float("nan"),
        n_reference_lost=n_lost,
        loss_report_ratio=float((~run.ok & ~ref_seen & keep).sum() / n_lost) if n_lost else float("nan"),
        n_reference_seen=n_seen,
        recovery_ratio=float(close.sum() / n_seen) if n_seen else float("nan"),
    )


def score_runs(runs: Sequence[TrackerRun], reference: str | None = None,
               truth_centre_px: Mapping[int, np.ndarray] | None = None,
               recovery_threshold_px: float = RECOVERY_THRESHOLD_PX) -> list[TrackerScore]:
    """Score every run against the reference run (same object) or against truth, not both.

    Args:
        reference: label of the reference run (the thesis's representative tracker).
        truth_centre_px: object_id -> (N, 2) true centres on the runs' frames (NaN: not visible).
    Raises InputError when neither or both are given, or the reference/truth lacks an object.
    """
    if (reference is None) == (truth_centre_px is None):
        raise InputError("give either a reference tracker or truth, not both or neither")
    scores = []
    for run in runs:
        if reference is not None:
            ref_label = normalize_name(reference)
            match = [r for r in runs if r.label == ref_label and r.object_id == run.object_id]
            if not match:
                raise InputError(f"reference tracker {reference!r} was not run on object {run.object_id}")
            ref = match[0].centre_px
        else:
            if run.object_id not in truth_centre_px:
                raise InputError(f"no truth for object {run.object_id}")
            ref = truth_centre_px[run.object_id]
        scores.append(score_against(run, ref, recovery_threshold_px))
    return scores


def truth_on_frames(truth_frame: np.ndarray, truth_centre_px: np.ndarray, frames: np.ndarray,
                    max_gap: int = 0) -> np.ndarray:
    """True centres (N, 2) on ``frames`` from sparse truth rows; NaN where no truth is within ``max_gap``.

    With ``max_gap`` > 0 the centre is linearly interpolated between truth rows at most that many
    frames apart (for truth annotated every k-th frame); rows with NaN mean "not visible".
    """
    tf = np.asarray(truth_frame, dtype=np.float64)
    tc = np.asarray(truth_centre_px, dtype=np.float64)
    if tc.shape != (len(tf), 2):
        raise InputError(f"truth centres have shape {tc.shape}, expected ({len(tf)}, 2)")
    order = np.argsort(tf, kind="stable")
    tf, tc = tf[order], tc[order]
    out = np.full((len(frames), 2), np.nan)
    if len(tf) == 0:
        return out
    f = np.asarray(frames, dtype=np.float64)
    hi = np.clip(np.searchsorted(tf, f, side="left"), 0, len(tf) - 1)
    exact = tf[hi] == f
    out[exact] = tc[hi[exact]]
    if max_gap > 0:
        lo = np.clip(hi - 1, 0, len(tf) - 1)
        inner = ~exact & (tf[lo] < f) & (tf[hi] > f) & (tf[hi] - tf[lo] <= max_gap)
        w = ((f - tf[lo]) / np.where(tf[hi] > tf[lo], tf[hi] - tf[lo], 1.0))[inner, None]
        out[inner] = (1 - w) * tc[lo[inner]] + w * tc[hi[inner]]
    return out


@dataclass(frozen=True)
class MultiObjectScore:
    """Several objects, one tracker instance each, scored against per-object truth (thesis Table 4.3).

    ``ratio_before`` / ``ratio_after``: per object, the recovery ratio on the frames before the first
    and after the last mutual occlusion (true centres closer than the threshold). ``tracks_multiple``:
    every object is followed (ratio >= ``success_ratio``) before the first mutual occlusion;
    ``correct_after_occlusion``: the same after the last one (False when there was no occlusion).
    """

    label: str
    ratio_before: tuple[float, ...]
    ratio_after: tuple[float, ...]
    first_occlusion_frame: int
    last_occlusion_frame: int
    tracks_multiple: bool
    correct_after_occlusion: bool


def mutual_occlusion_mask(truth_centre_px: Mapping[int, np.ndarray], threshold_px: float) -> np.ndarray:
    """(N,) bool: frames where any two objects' true centres are closer than ``threshold_px``."""
    centres = list(truth_centre_px.values())
    mask = np.zeros(len(centres[0]) if centres else 0, bool)
    for i in range(len(centres)):
        for j in range(i + 1, len(centres)):
            d = np.linalg.norm(np.asarray(centres[i]) - np.asarray(centres[j]), axis=1)
            mask |= np.nan_to_num(d, nan=np.inf) < threshold_px
    return mask


def score_multiple_objects(runs: Sequence[TrackerRun], truth_centre_px: Mapping[int, np.ndarray],
                           recovery_threshold_px: float = RECOVERY_THRESHOLD_PX,
                           success_ratio: float = 0.8) -> list[MultiObjectScore]:
    """Per tracker label (runs on every truth object), whether it keeps every object and its identity.

    Raises InputError when a label lacks a run for one of the truth objects or there are < 2 objects.
    """
    if len(truth_centre_px) < 2:
        raise InputError("multiple-object scoring needs truth for at least two objects")
    occluded = mutual_occlusion_mask(truth_centre_px, recovery_threshold_px)
    idx = np.flatnonzero(occluded)
    n = len(occluded)
    first, last = (int(idx[0]), int(idx[-1])) if idx.size else (n, n)
    before = np.arange(n) < first
    after = np.arange(n) > last
    out = []
    for label in dict.fromkeys(r.label for r in runs):
        by_object = {r.object_id: r for r in runs if r.label == label}
        missing = sorted(set(truth_centre_px) - set(by_object))
        if missing:
            raise InputError(f"tracker {label!r} was not run on objects {missing}")
        rb = tuple(score_against(by_object[o], truth_centre_px[o], recovery_threshold_px, before).recovery_ratio
                   for o in sorted(truth_centre_px))
        ra = tuple(score_against(by_object[o], truth_centre_px[o], recovery_threshold_px, after).recovery_ratio
                   for o in sorted(truth_centre_px))
        frames = by_object[sorted(truth_centre_px)[0]].frame
        out.append(MultiObjectScore(
            label=label, ratio_before=rb, ratio_after=ra,
            first_occlusion_frame=int(frames[first]) if idx.size else -1,
            last_occlusion_frame=int(frames[last]) if idx.size else -1,
            tracks_multiple=bool(all(np.nan_to_num(r) >= success_ratio for r in rb)),
            correct_after_occlusion=bool(idx.size and all(np.nan_to_num(r) >= success_ratio for r in ra)),
        ))
    return out
