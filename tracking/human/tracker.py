"""The streaming per-camera human tracker: background model → silhouettes → motion → multi-target tracks.

Per frame (all steps cost O(frame/scale²) + O(regions of interest), never O(video length)):

1. the coarse saliency-selected GMM finds foreground blobs in the frame downscaled by ``background.scale``;
   salient blobs, and any blob at an established track's predicted box, are kept;
2. blobs closer than ``cluster_gap_px`` (fragments of one person cut by a pole or by clothing that matches
   the background) are clustered; each cluster's region of interest is segmented (soft weights, shadows removed,
   holes filled; at full resolution, people taller than twice ``fine_min_height_px`` on a pyramid level:
   ``tracking.human.silhouette``) into one silhouette with a blob-derived centroid covariance;
3. shape constraints (area, aspect) drop implausible blobs; pyramidal LK with forward-backward check measures
   each silhouette's motion on a half-resolution grey image;
4. Kalman + Hungarian tracking (``tracking.human.multitarget``) confirms walkers, coasts through occlusions,
   keeps a standing person (their region is held out of background learning for ``stop_hold_s``);
5. the background learns everywhere except the held regions.

``track_video(path, settings)`` runs it over a video file and returns the tracks table of docs/formats.md.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.human.appearance import HogPersonVerifier
from tracking.human.background import (
    BackgroundSettings,
    CoarseForeground,
    SaliencyGMMBackground,
)
from tracking.human.bootstrap import bootstrap_background
from tracking.human.boxes import gap, grow, inside_fraction, overlaps
from tracking.human.detections import BlobMask, CentroidCovarianceModel, Detections, detections_from_masks
from tracking.human.dynamic import DYNAMIC
from tracking.human.imaging import components8, downscale
from tracking.human.motion import NO_MOTION, BlobMotion, MotionSettings, blob_motion
from tracking.human.multitarget import (
    COASTING,
    CONFIRMED,
    LOST,
    TENTATIVE,
    MultiTargetSettings,
    MultiTargetTracker,
    Track,
)
from tracking.human.person_size import PersonSizeModel, PersonSizeSettings, group_fragments, split_columns
from tracking.human.silhouette import pyramid_level, silhouette_from_fragments
from tracking.human.tracks_io import RowBuffer, TrackRow, TracksTable
from tracking.video import Frame, VideoReader

WARMUP_MIN_FPS = 10.0  # the size warm-up's lowest sampling rate (frames/s): the demo presets' frame rate

_NO_HEAD, _NO_HEAD_COV = np.full(2, np.nan), np.full((2, 2), np.nan)  # a predicted row measures no head


@dataclass(frozen=True)
class HumanTrackerSettings:
    """All tracker settings (nested per component; px are full-resolution pixels).

    roi_margin_px: the full-resolution region of interest extends this far beyond a coarse cluster.
    cluster_gap_px: coarse blobs whose boxes are closer than this are one silhouette.
    min_area_px: smallest silhouette (px²); None: the smallest whose motion can be confirmed, min_points LK corners
        (``motion.min_points``) at least ``motion.min_distance_px`` apart on the grey image downscaled by
        ``motion_scale``, each owning a cell of that side at full resolution: min_points · (min_distance_px ·
        motion_scale)² (144 px² by default). A smaller blob yields too few corners to be judged a walker. Where
        the person-size model knows the row, the smallest whole person there lowers it further.
    max_area_fraction: largest silhouette as a fraction of the frame.
    min_aspect, max_aspect: allowed bounding-box height / width (people stand upright).
    motion_scale: LK runs on the grey frame downscaled by this power of two.
    hold_margin_px: held regions extend this far beyond a track's box.
    emit_tentative: also write tentative candidates to the tracks table.
    max_hole_fraction: holes in a silhouette up to this fraction of its area are filled (larger ones are real
        gaps, e.g. between the legs).
    rim_min_contrast_tau, rim_window_px: a silhouette's boundary pixels get their coverage from an alpha estimate
        against the interior colour averaged over ``rim_window_px`` (``tracking.human.coverage``) where the person
        contrasts with the background by at least this many foreground thresholds; elsewhere their soft weight.
    person_size: the learned expected person size per image row (``tracking.human.person_size``).
    split_merged: cut a silhouette that is several expected person widths wide into that many people.
    bootstrap_frames, bootstrap_span_s: ``track_video`` starts the background model from the temporal median of
        this many frames spread over the first ``bootstrap_span_s`` seconds (0 frames: start from frame 0).
    fine_min_height_px: a cluster's silhouettes are segmented on the coarsest pyramid level (frame and background
        area-averaged by 2, 4, ...) at which its shortest coarse blob is still this tall, and their coverage upsampled
        to full resolution (0: always full resolution). Principle: the pixel-unit settings of the fine level (rim
        window, hole and area floors, shadow windows) were measured on people about 50–300 px tall (PETS, the
        scene ensemble's members); a larger image of a person adds pixels, not information the
        silhouette's averages (centroid, head point) use, and costs in proportion to them (a 400 px walker at
        1920×1080: a quarter at level 1). At 150 px only people taller than 300 px (near ones, HD) change level.
    size_warmup_s: ``track_video`` first tracks this many seconds to learn the expected person size, then tracks
        from the start with it (0: learn it while tracking). The size is a property of the fixed camera over its
        ground, the same in every frame: learned from any part of the video it splits merged people from the first
        frame on. Costs this many seconds of frames once, whatever the video's length; the pass samples the
        video at no less than ``WARMUP_MIN_FPS`` (every k-th frame of a faster one): the size is learned from
        confirmed people's boxes, and the tracker confirms them at that rate as at any higher one.
    """

    background: BackgroundSettings = field(default_factory=BackgroundSettings)
    motion: MotionSettings = field(default_factory=MotionSettings)
    tracks: MultiTargetSettings = field(default_factory=MultiTargetSettings)
    centroid_cov: CentroidCovarianceModel = field(default_factory=CentroidCovarianceModel)
    person_size: PersonSizeSettings = field(default_factory=PersonSizeSettings)
    split_merged: bool = True
    roi_margin_px: int = 12
    cluster_gap_px: int = 12
    min_area_px: float | None = None
    max_area_fraction: float = 0.25
    min_aspect: float = 0.9
    max_aspect: float = 8.0
    motion_scale: int = 2
    hold_margin_px: int = 12
    emit_tentative: bool = False
    max_hole_fraction: float = 0.01
    rim_min_contrast_tau: float = 4.0
    rim_window_px: int = 5
    bootstrap_frames: int = 15
    bootstrap_span_s: float = 60.0
    size_warmup_s: float = 10.0
    fine_min_height_px: float = 150.0

    def __post_init__(self) -> None:
        if self.motion_scale < 1 or self.motion_scale & (self.motion_scale - 1):
            raise InputError(f"HumanTrackerSettings.motion_scale must be a power of two, got {self.motion_scale}")
        if not (0 <= self.min_aspect <= self.max_aspect):
            raise InputError("HumanTrackerSettings needs 0 <= min_aspect <= max_aspect")
        if self.min_area_px is None:
            m = self.motion
            object.__setattr__(self, "min_area_px", float(m.min_points * (m.min_distance_px * self.motion_scale) ** 2))
        if not (0 < self.max_area_fraction <= 1) or self.min_area_px < 1:
            raise InputError("HumanTrackerSettings needs min_area_px >= 1 and 0 < max_area_fraction <= 1")
        if not (np.isfinite(self.size_warmup_s) and self.size_warmup_s >= 0):
            raise InputError(f"HumanTrackerSettings.size_warmup_s must be finite and >= 0, got {self.size_warmup_s}")


def robot_settings() -> HumanTrackerSettings:
    """Settings for small, wide objects (the thesis's robot clips): no upright-shape constraint."""
    return HumanTrackerSettings(min_aspect=0.0, max_aspect=100.0, min_area_px=150.0,
                                tracks=MultiTargetSettings(confirm_min_net_px=4.0, confirm_min_net_heights=0.0))


@dataclass(frozen=True)
class FrameResult:
    """What the tracker saw in one frame (for overlays and diagnostics).

    rows: the tracks-table rows released by this frame (``tracks_io.TrackRow``): this frame's rows,
        plus, when a candidate is confirmed, its earlier (tentative) frames as confirmed rows. A row of a sliver
        clipped by the image border (``MultiTargetTracker.is_partial``) is written as tentative: it carries the
        track's identity but is no measurement of the person's reference point.
    detections: this frame's silhouettes. coarse: the coarse foreground.
    """

    rows: tuple[TrackRow, ...]
    detections: Detections
    coarse: CoarseForeground


class HumanTracker:
    """Streaming tracker of one camera: feed frames in order with :meth:`process`."""

    def __init__(self, width_px: int, height_px: int, settings: HumanTrackerSettings | None = None,
                 background_image: np.ndarray | None = None, person_size: PersonSizeModel | None = None) -> None:
        """person_size: an expected-size model learned before (``track_video``'s warm-up); it goes on learning."""
        self.settings = settings or HumanTrackerSettings()
        self.width_px, self.height_px = int(width_px), int(height_px)
        self.background = SaliencyGMMBackground(width_px, height_px, self.settings.background)
        if background_image is not None:
            self.background.prime(background_image)
        self.targets = MultiTargetTracker(self.settings.tracks)
        self._verifier = HogPersonVerifier() if self.settings.tracks.appearance_confirms else None
        self.person_size = person_size if person_size is not None else PersonSizeModel(self.settings.person_size)
        self._source0 = self.person_size.next_source  # this tracker's people are other sources than earlier ones
        self._prev_image: np.ndarray | None = None
        self._prev_gray: np.ndarray | None = None  # the last frame's grey image for LK, when it was computed
        self._clean_boxes: dict[int, tuple[np.ndarray, float]] = {}
        self._lost_reported: set[int] = set()
        self._pending: dict[int, list[tuple[TrackRow, float, bool]]] = {}  # tentative tracks' (row, area, clipped)
        self._last_frame: dict[int, int] = {}  # identity -> last frame it wrote a row for

    # ------------------------------------------------------------------ silhouettes
    def _predicted_boxes(self, t_s: float) -> list[tuple[float, float, float, float]]:
        """Boxes of the established tracks moved to time t_s with their filtered velocity."""
        out = []
        for t in self.targets.tracks:
            if t.established:
                # the last box not touching a distractor zone (a box grown by a merged bush would keep the bush)
                (x, y, w, h), t0 = self._clean_boxes.get(t.key, (t.bbox_xywh_px, t.t_s))
                dt = t_s - t0
                out.append((x + t.x[2] * dt, y + t.x[3] * dt, w, h))
        return out

    def _clusters(self, fg: CoarseForeground, boxes_pred: list) -> list[list[int]]:
        s = self.settings
        boxes = []
        keep = []
        zones = [z for z, _ in self.targets.reject_zones]
        for k, b in enumerate(fg.blobs):
            near_track = any(overlaps(b.bbox_xywh_px, grow(p, 0.2)) for p in boxes_pred)
            if not near_track and any(inside_fraction(b.bbox_xywh_px, z) >= 0.5 for z in zones):
                continue  # a rejected distractor (swaying bush, flag) still being absorbed by the background
            if near_track or b.saliency_ratio >= s.background.saliency_min_ratio:
                keep.append(k)
                boxes.append(b.bbox_xywh_px)
        parent = list(range(len(keep)))

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        owner = [{n for n, p in enumerate(boxes_pred) if inside_fraction(b, grow(p, 0.1)) >= 0.5} for b in boxes]
        for i in range(len(keep)):
            for j in range(i + 1, len(keep)):
                # near each other, or both mostly inside one tracked person's predicted box (a pole in front)
                if gap(boxes[i], boxes[j]) <= s.cluster_gap_px or (len(owner[i]) == 1 and owner[i] == owner[j]):
                    parent[find(i)] = find(j)
        groups: dict[int, list[int]] = {}
        for i in range(len(keep)):
            groups.setdefault(find(i), []).append(keep[i])
        return list(groups.values())

    def _silhouettes(self, image: np.ndarray, fg: CoarseForeground, blob_ids: list[int], boxes_pred: list
                     ) -> list[tuple[BlobMask, float, tuple[bool, bool, bool, bool]]]:
        """The silhouettes of one cluster of coarse blobs: its region segmented (at full resolution or on the
        pyramid level ``silhouette.pyramid_level`` chooses), the connected foreground fragments grouped into people
        by the expected person size (``person_size.group_fragments``: fragments are one person when their union fits
        one person's box; before the size model is learned, the cluster is one silhouette), each made a silhouette
        by ``silhouette.silhouette_from_fragments``."""
        s = self.settings
        W, H = self.width_px, self.height_px
        xs = [fg.blobs[k].bbox_xywh_px for k in blob_ids]
        # the level the cluster's shortest blob needs: a far person merged with a near one keeps theirs
        level = pyramid_level(min(b[3] for b in xs), s.fine_min_height_px, s.background.scale, (W, H))
        f = 1 << level
        cs = s.background.scale // f  # coarse pixel in pixels of the level
        x0 = max(0, min(b[0] for b in xs) - s.roi_margin_px) // f * f
        y0 = max(0, min(b[1] for b in xs) - s.roi_margin_px) // f * f
        x1 = min(W, -(-(max(b[0] + b[2] for b in xs) + s.roi_margin_px) // f) * f)
        y1 = min(H, -(-(max(b[1] + b[3] for b in xs) + s.roi_margin_px) // f) * f)
        roi = (x0, y0, x1 - x0, y1 - y0)
        fine = self.background.fine_foreground(image, roi, fg.mask, level)
        weight = fine.weight
        self._mask_reject_zones(weight, roi, boxes_pred, f)
        self._mask_dynamic_in_tracks(weight, roi, fg.mask, boxes_pred, f)
        labels = {fg.blobs[k].label for k in blob_ids}
        sc = s.background.scale
        lab = fg.labels[y0 // sc:(y1 + sc - 1) // sc, x0 // sc:(x1 + sc - 1) // sc]
        lut = np.zeros(int(fg.labels.max()) + 1, np.uint8)
        lut[list(labels)] = 1
        seed = lut[lab]
        seed = cv2.dilate(seed, np.ones((3, 3), np.uint8))
        seed = cv2.resize(seed, (seed.shape[1] * cs, seed.shape[0] * cs), interpolation=cv2.INTER_NEAREST)
        seed = seed[(y0 % sc) // f:(y0 % sc) // f + weight.shape[0], (x0 % sc) // f:(x0 % sc) // f + weight.shape[1]]
        if seed.shape != weight.shape:
            seed = np.pad(seed, ((0, weight.shape[0] - seed.shape[0]), (0, weight.shape[1] - seed.shape[1])))
        binary = (weight >= 0.5).astype(np.uint8)
        binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        n, comp, stats = components8(binary)
        if n <= 1:
            return []
        lut = np.zeros(n, np.uint8)
        lut[comp[(seed > 0) & (comp > 0)]] = 1
        lut[0] = 0
        lut[stats[:, cv2.CC_STAT_AREA] < 0.02 * s.min_area_px / f**2] = 0
        chosen = np.flatnonzero(lut)
        if not len(chosen):
            return []
        if len(chosen) == 1 or not (s.split_merged and self.person_size.ready):
            groups = [list(chosen)]
        else:
            boxes = [(x0 + f * stats[c, 0], y0 + f * stats[c, 1], f * stats[c, 2], f * stats[c, 3]) for c in chosen]
            groups = [[int(chosen[i]) for i in g] for g in group_fragments(boxes, self.person_size.fits_one)]
        out = []
        for g in groups:
            if len(groups) == 1:
                sel = lut[comp]
            else:
                glut = np.zeros(n, np.uint8)
                glut[g] = 1
                sel = glut[comp]
            out.append(silhouette_from_fragments(sel, weight, fine, roi, f, (W, H), s.max_hole_fraction,
                                                 s.rim_window_px, s.rim_min_contrast_tau * fine.tau))
        return out

    def _mask_reject_zones(self, weight: np.ndarray, roi: tuple[int, int, int, int], boxes_pred: list,
                           f: int = 1) -> None:
        """Zero the weights (the region at the level of factor ``f``) inside rejected-distractor zones, except where
        a tracked person is predicted."""
        x0, y0, w, h = roi
        zones = [z for z, _ in self.targets.reject_zones if overlaps(z, roi)]
        if not zones:
            return
        keep = np.zeros(weight.shape, bool)
        for p in boxes_pred:
            px, py, pw, ph = (int(round(v)) for v in grow(p, 0.1))
            keep[max(0, py - y0) // f:max(0, py + ph - y0) // f, max(0, px - x0) // f:max(0, px + pw - x0) // f] = True
        for zx, zy, zw, zh in zones:
            sl = np.s_[max(0, int(zy) - y0) // f:max(0, int(zy + zh) - y0) // f,
                       max(0, int(zx) - x0) // f:max(0, int(zx + zw) - x0) // f]
            weight[sl] = np.where(keep[sl], weight[sl], 0.0)

    def _mask_dynamic_in_tracks(self, weight: np.ndarray, roi: tuple[int, int, int, int], coarse_mask: np.ndarray,
                                boxes_pred: list, f: int = 1) -> None:
        """Zero the weights of dynamic background inside tracked people's predicted boxes: the swaying bush a person
        walks past (coarse ``DYNAMIC`` regions at least as large as the smallest blob), which would otherwise merge
        with the person's silhouette. Only there: a candidate is judged on its whole silhouette (a flag's steady core
        alone could look like a mover), and a few scattered pixels of a person that matched are the person."""
        cs = self.settings.background.scale
        min_area = self.settings.background.min_blob_area_px / cs**2
        x0, y0, w, h = roi
        for p in boxes_pred:
            px, py, pw, ph = grow(p, 0.2)  # the boxes the background model was given
            xa, ya = max(x0, int(px) // cs * cs), max(y0, int(py) // cs * cs)
            xb, yb = min(x0 + w, -(-int(px + pw) // cs) * cs), min(y0 + h, -(-int(py + ph) // cs) * cs)
            if xb <= xa or yb <= ya:
                continue
            dyn = coarse_mask[ya // cs:-(-yb // cs), xa // cs:-(-xb // cs)] == DYNAMIC
            if not dyn.any():
                continue
            n, lab, stats = components8(dyn.view(np.uint8))
            big = stats[:, cv2.CC_STAT_AREA] >= min_area
            big[0] = False
            if not big[1:].any():
                continue
            full = np.repeat(np.repeat(big[lab], cs // f, axis=0), cs // f, axis=1)  # at the level
            ox, oy = (xa - xa // cs * cs) // f, (ya - ya // cs * cs) // f
            sub = weight[(ya - y0) // f:(yb - y0) // f, (xa - x0) // f:(xb - x0) // f]
            # the coarse grid covers only whole coarse pixels: at the bottom/right border of an image whose size
            # is not a multiple of the scale, the last full-resolution rows/columns have no coarse pixel
            m = full[oy:oy + sub.shape[0], ox:ox + sub.shape[1]]
            sub[:m.shape[0], :m.shape[1]][m] = 0.0

    def _plausible(self, det: Detections, i: int) -> bool:
        """Area and upright shape of a silhouette. The smallest area is ``min_area_px``, or where the person-size
        model knows the row, the smallest whole person there if that is less (``PersonSizeModel.min_area_px``: far
        people are smaller than the fixed noise threshold)."""
        s = self.settings
        _, y, w, h = det.bbox_xywh_px[i]
        area = det.area_px[i]
        lo = s.min_area_px
        if self.person_size.ready:
            person = self.person_size.min_area_px(y + h)
            lo = lo if person is None else min(lo, person)
        return (lo <= area <= s.max_area_fraction * self.width_px * self.height_px
                and s.min_aspect <= h / max(w, 1.0) <= s.max_aspect)

    # ------------------------------------------------------------------ one frame
    def process(self, frame: Frame) -> FrameResult:
        """Track one frame (frames must come in time order); returns this frame's rows and detections."""
        s = self.settings
        image = frame.image
        if image.shape[:2] != (self.height_px, self.width_px):
            raise InputError(f"frame {frame.index} is {image.shape[1]}x{image.shape[0]}, "
                             f"the tracker was set up for {self.width_px}x{self.height_px}")
        boxes_pred = self._predicted_boxes(frame.t_s)
        fg = self.background.apply(image, [grow(p, 0.2) for p in boxes_pred])
        sil = [x for c in self._clusters(fg, boxes_pred) for x in self._silhouettes(image, fg, c, boxes_pred)]
        if s.split_merged and self.person_size.ready:
            sil = [part for x in sil for part in self._split(*x)]
        det = detections_from_masks([x[0] for x in sil], [x[1] for x in sil], [x[2] for x in sil], s.centroid_cov)
        if len(det):
            det = det.select(np.array([self._plausible(det, i) for i in range(len(det))], dtype=bool))
        need = [i for i in range(len(det)) if not self._inside_established(det.centroid_px[i])]
        motions = [NO_MOTION] * len(det)
        gray = None
        if need and self._prev_image is not None:
            prev_gray = self._prev_gray  # the last frame's, when it was computed there
            if prev_gray is None:
                prev_gray = downscale(cv2.cvtColor(self._prev_image, cv2.COLOR_BGR2GRAY), s.motion_scale)
            gray = downscale(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), s.motion_scale)
            for i in need:
                motions[i] = self._motion(prev_gray, gray, det.masks[i])
        persons = [False] * len(det)
        if self._verifier is not None:  # appearance evidence, also only for candidates (``appearance_confirms``)
            for i in need:
                persons[i] = self._verifier.is_person(image, det.bbox_xywh_px[i])
        tracks = self.targets.step(frame.t_s, det, motions, persons)
        rows = tuple(self._rows(frame, det, tracks))
        zones = [z for z, _ in self.targets.reject_zones]
        self._clean_boxes = {k: v for k, v in self._clean_boxes.items() if k in {t.key for t in tracks}}
        for t in tracks:
            if t.detection_index >= 0 and not any(overlaps(t.bbox_xywh_px, z) for z in zones):
                self._clean_boxes[t.key] = (t.bbox_xywh_px.copy(), frame.t_s)
        for t in tracks:  # confirmed, isolated, whole people teach the expected size
            if t.state == CONFIRMED and t.detection_index >= 0 and not t.merged and not det.clipped[t.detection_index]:
                self.person_size.add(det.bbox_xywh_px[t.detection_index], self._source0 + t.key,
                                     det.area_px[t.detection_index])
        self.background.update(image, self._hold_mask(tracks))
        self._prev_image, self._prev_gray = image, gray
        return FrameResult(rows=rows, detections=det, coarse=fg)

    def _split(self, mask: BlobMask, score: float, clips: tuple[bool, bool, bool, bool]) -> list[tuple]:
        """A silhouette n expected person widths wide as n side-by-side silhouettes (``person_size``)."""
        on = mask.weights >= 0.5
        cols, rows = np.flatnonzero(on.any(axis=0)), np.flatnonzero(on.any(axis=1))
        if not len(cols):
            return [(mask, score, clips)]
        bbox = (mask.x0 + cols[0], mask.y0 + rows[0], cols[-1] - cols[0] + 1, rows[-1] - rows[0] + 1)
        n = self.person_size.parts(bbox)
        if n < 2:
            return [(mask, score, clips)]
        we = self.person_size.width_ratio * self.person_size.predicted_px(bbox[1] + bbox[3])[0]
        parts = split_columns(mask, n, we)
        return [(p, score, (clips[0] and k == 0, clips[1], clips[2] and k == len(parts) - 1, clips[3]))
                for k, p in enumerate(parts)]

    def _inside_established(self, uv: np.ndarray) -> bool:
        """Motion is measured only for candidates: an established track's speed comes from its filter."""
        for t in self.targets.tracks:
            if t.established:
                x, y, w, h = grow(t.bbox_xywh_px, 0.1)
                if x <= uv[0] <= x + w and y <= uv[1] <= y + h:
                    return True
        return False

    def _motion(self, prev_gray: np.ndarray, gray: np.ndarray, mask: BlobMask) -> BlobMotion:
        ms = self.settings.motion_scale
        m = (mask.weights >= 0.5).astype(np.uint8)
        if ms > 1:
            m = cv2.resize(m, (max(1, m.shape[1] // ms), max(1, m.shape[0] // ms)), interpolation=cv2.INTER_NEAREST)
        mo = blob_motion(prev_gray, gray, m, mask.x0 // ms, mask.y0 // ms, self.settings.motion)
        return BlobMotion(mo.flow_px * ms, mo.n_points, mo.spread_px * ms) if mo.measured else mo

    def _rows(self, frame: Frame, det: Detections, tracks: list[Track]) -> list[TrackRow]:
        """This frame's rows; a newly confirmed track also releases its tentative history (as confirmed rows).

        An identity has at most one row per frame: a track that took over a coasting identity releases only
        the history after that identity's last row (its earlier frames are already on record)."""
        s = self.settings
        rows = []
        live = {tr.key for tr in tracks}
        self._pending = {k: v for k, v in self._pending.items() if k in live}
        for tr in tracks:
            if tr.state == LOST:
                if tr.key in self._lost_reported:
                    continue
                self._lost_reported.add(tr.key)
            else:
                self._lost_reported.discard(tr.key)
            row = self._row(frame, det, tr)
            if tr.state == TENTATIVE:
                if tr.detection_index >= 0:
                    i = tr.detection_index
                    self._pending.setdefault(tr.key, []).append((row, float(det.area_px[i]), bool(det.clipped[i])))
                if s.emit_tentative and tr.detection_index >= 0:  # a tentative track's prediction is no row
                    rows.append(row)
                continue
            if tr.key in self._pending:
                # a sliver at the border from before the person came into view stays tentative (see is_partial)
                after = self._last_frame.get(tr.track_id, -1)
                rows.extend(r._replace(track_id=tr.track_id,
                                       state=TENTATIVE if self.targets.is_partial(tr, a, c) else CONFIRMED)
                            for r, a, c in self._pending.pop(tr.key) if not s.emit_tentative and r.frame > after)
            rows.append(row)
        for r in rows:
            self._last_frame[r.track_id] = max(self._last_frame.get(r.track_id, -1), r.frame)
        return rows

    def _row(self, frame: Frame, det: Detections, tr: Track) -> TrackRow:
        if tr.detection_index >= 0:
            i = tr.detection_index
            uv = det.centroid_px[i]
            # the row's covariance is also honest about a silhouette that is no whole person at its row (partial,
            # merged): the size model's term (``PersonSizeModel.shape_cov_px2``)
            cov = self.targets.measurement_cov(tr, det, i) + self.person_size.shape_cov_px2(det.bbox_xywh_px[i])
            bbox = det.bbox_xywh_px[i]
            state = tr.state if tr.state != COASTING else CONFIRMED
            if state == CONFIRMED and self.targets.is_partial(tr, det.area_px[i], det.clipped[i]):
                state = TENTATIVE  # a sliver at the border: its centroid is no measurement of the person's
        else:
            uv = tr.x[:2]
            cov = tr.P[:2, :2] + np.eye(2) * self.targets.gait_var_px2(tr)
            bbox = tr.bbox_xywh_px
            state = tr.state if tr.state in (COASTING, LOST, TENTATIVE) else COASTING
        x, y, w, h = (float(v) for v in bbox)
        head, hcov = (det.head_px[i], det.head_cov_px2[i]) if tr.detection_index >= 0 else (_NO_HEAD, _NO_HEAD_COV)
        return TrackRow(frame.index, frame.t_s, tr.track_id, float(uv[0]), float(uv[1]), x, y, w, h,
                        float(cov[0, 0]), float(0.5 * (cov[0, 1] + cov[1, 0])), float(cov[1, 1]), state,
                        float(head[0]), float(head[1]), float(hcov[0, 0]), float(hcov[0, 1]), float(hcov[1, 1]))

    def _hold_mask(self, tracks: list[Track]) -> np.ndarray | None:
        held = [t for t in tracks if self.targets.is_held(t)]
        if not held:
            return None
        cs = self.settings.background.scale
        cw, ch = self.background.coarse_size
        hold = np.zeros((ch, cw), bool)
        m = self.settings.hold_margin_px
        for t in held:
            x, y, w, h = t.bbox_xywh_px
            # a partial view (the legs matched the background) holds the person's unoccluded size: the unseen part
            # must not be learned
            gw, gh = max(0.0, t.full_wh_px[0] - w), max(0.0, t.full_wh_px[1] - h)
            x, y, w, h = x - gw / 2, y - gh / 2, w + gw, h + gh
            xa, ya = int(max(0, (x - m) // cs)), int(max(0, (y - m) // cs))
            xb, yb = int(min(cw, -(-(x + w + m) // cs))), int(min(ch, -(-(y + h + m) // cs)))
            if xb > xa and yb > ya:
                hold[ya:yb, xa:xb] = True
        return hold


def prepared_tracker(path: str | os.PathLike, settings: HumanTrackerSettings | None = None, *,
                     background_image: np.ndarray | None = None, start: int = 0,
                     stop: int | None = None) -> HumanTracker:
    """The tracker ``track_video`` runs over frames [start, stop) of a video, before its first frame: the background
    bootstrapped from the file (``bootstrap_background``) unless given, and the expected person size learned in a
    warm-up pass over the first ``settings.size_warmup_s`` seconds (``HumanTrackerSettings.size_warmup_s``; the pass
    writes no rows). Raises ``InputError`` for unreadable video or a background image of another size."""
    settings = settings or HumanTrackerSettings()
    probe = VideoReader(path, start=start, stop=stop)
    info = probe.info
    probe.close()
    if background_image is not None and background_image.shape != (info.height_px, info.width_px, 3):
        raise InputError(f"{path}: background image is {background_image.shape[1::-1]}, the video is "
                         f"{info.width_px}x{info.height_px}")
    if background_image is None and settings.bootstrap_frames > 0:
        background_image = bootstrap_background(path, settings.bootstrap_frames, settings.bootstrap_span_s,
                                                start=start, stop=stop)
    person_size = None
    if settings.split_merged and settings.size_warmup_s > 0 and info.fps > 0:
        warm_stop = start + max(1, int(round(settings.size_warmup_s * info.fps)))
        warm_stop = warm_stop if stop is None else min(stop, warm_stop)
        warm = HumanTracker(info.width_px, info.height_px, settings, background_image)
        step = max(1, int(info.fps // WARMUP_MIN_FPS))
        for frame in VideoReader(path, start=start, stop=warm_stop, step=step):
            warm.process(frame)
        person_size = warm.person_size
    return HumanTracker(info.width_px, info.height_px, settings, background_image, person_size)


def track_video(path: str | os.PathLike, settings: HumanTrackerSettings | None = None, *,
                background_image: np.ndarray | None = None, start: int = 0, stop: int | None = None,
                on_frame: Callable[[Frame, FrameResult], None] | None = None) -> tuple[TracksTable, VideoReader]:
    """Track the people of one video; returns the tracks table and the (finished) reader.

    The reader tells whether the video was truncated (``reader.truncated``, ``reader.damage``); ``on_frame``
    is called with every frame and its result (overlays, progress). Memory is flat in the video length apart
    from the table itself (about 100 bytes per row). Raises ``InputError`` for unreadable video.

    The tracker is ``prepared_tracker``'s: background bootstrapped, expected person size learned in a warm-up pass
    over the first ``settings.size_warmup_s`` seconds (that pass writes no rows and calls no ``on_frame``).
    """
    tracker = prepared_tracker(path, settings, background_image=background_image, start=start, stop=stop)
    reader = VideoReader(path, start=start, stop=stop)
    buf = RowBuffer()
    for frame in reader:
        result = tracker.process(frame)
        buf.extend(result.rows)
        if on_frame is not None:
            on_frame(frame, result)
    return buf.table(), reader
