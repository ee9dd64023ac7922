"""Multi-target tracking of one camera: constant-velocity Kalman filters + Hungarian assignment.

Life of a track: ``tentative`` (born from an unassigned detection) → ``confirmed`` once it has enough hits and
its accumulated motion is that of a walker (net displacement large and close to the path length: swaying
vegetation and flags oscillate and are rejected, their region becomes a birth-suppression zone for a while) →
``coasting`` while it has no detection (short occlusion, merge with another person), predicted by the filter →
``lost`` after ``max_coast_s`` without a detection; a lost track that is matched again within ``lost_keep_s``
gets its identity back, otherwise it is deleted. Public identities (``track_id``) are given at confirmation,
so rejected candidates do not consume numbers.

Association cost: squared Mahalanobis distance of the detection centroid to the predicted position under the
innovation covariance (filter covariance + detection covariance + a gait term), plus log det of it, gated by
``gate_chi2``; a detection smaller than the person must also lie within half their unoccluded box (plus 3σ of the
prediction) of the predicted position: a partial view's large covariance would otherwise admit a flag nearby.
A detection gated by established tracks and larger than ``merge_area_ratio`` times each of their areas is a
merged blob (people crossing): it updates none of them (they coast). A merged blob is the union of the people it
covers, so it is no merge when each of those tracks is measured by a silhouette of its own in the same frame (a
person walking into the gate of a tracked one, whose own silhouette is separate): it is then assigned or born.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from tracking.errors import InputError
from tracking.human.detections import Detections
from tracking.human.motion import BlobMotion
from tracking.human.tracks_io import TrackState

TENTATIVE, CONFIRMED, COASTING, LOST = TrackState.TENTATIVE, TrackState.CONFIRMED, TrackState.COASTING, TrackState.LOST
_BIG = 1e9


@dataclass(frozen=True)
class MultiTargetSettings:
    """Track management parameters (times in seconds, distances in px, px/s, px/s²).

    candidate_accel_sigma_px_s2: white-noise acceleration (px/s², held over each frame interval) of a tentative
        track: a candidate is not yet known to be a person, its motion is whatever the blob does (a flag's flicker,
        a bush's sway), so that motion confirmation sees it whole.
    speed_change_heights_s: σ of an established track's (a person's) velocity change over one second, in the
        person's image heights per s (the larger of the unclipped box height and the current box height). After
        ``max_coast_s`` unseen (lost) the heading is unknown: the velocity's covariance gets the speed squared on
        both axes (the person may have turned; the restart of motion on recovery needs them inside the gate). The
        motion model is the continuous
        white-noise acceleration model, spectral density q = (this × h)² px²/s³, so the process noise does not
        depend on the frame rate. A walker's speed changes by about half a metre per second within a second
        (starts, stops, turns), about 0.3 statures/s; in pixels that scales with the person's image size (a fixed
        px value is loose for far people, whose neighbours are a few px away, and tight for near ones).
    gait_sigma_px, gait_sigma_fraction: extra σ of a centroid measurement about the body's smooth path (limb swing,
        the bob of each step): the larger of gait_sigma_px and gait_sigma_fraction × the track's unclipped box height.
    gate_chi2: association gate on the squared Mahalanobis distance (2 dof).
    min_hits: detections needed before confirmation.
    confirm_min_net_px, confirm_min_net_heights: net displacement needed for confirmation: the larger of the px and
        this many box heights (a walker covers a third of their height or more in a second; a slowly swaying bush
        drifts one way for half its period, but by a small fraction of its size).
    confirm_min_straightness: net displacement / path length needed for confirmation.
    confirm_min_age_s: a candidate is judged over at least this long (a slowly swaying bush moves one way for
        half its period); its earlier frames are released as confirmed rows when it is confirmed.
    confirm_window_s: a tentative track not confirmed within this is rejected.
    appearance_confirms: a candidate whose box the HOG people detector calls a person (``tracking.human.appearance``)
        in ``min_hits`` of its frames is confirmed without the motion test (after ``confirm_min_age_s``, on a frame
        that measures it): motion tells a walker from a swaying bush, but a person standing still has none; the
        detector's shape evidence then stands in for it.
    tentative_max_miss: frames a tentative track may miss before it is dropped.
    reject_zone_s: births are suppressed inside a rejected candidate's box for this long.
    max_coast_s: time without detection before a confirmed track is lost.
    lost_keep_s: time a lost track can be recovered before deletion.
    merge_area_ratio: detection area / track area above which a shared detection is a merge.
    merge_width_ratio: detection box width / height over the track's widest stride (``Track.stride_aspect``)
        above which a detection is a merge too (a person beside a sparse bush adds width more than area; a fuller view
        of a camouflaged person is taller as well as wider).
    stop_speed_px_s: below this speed a confirmed track counts as standing.
    stop_hold_s: a person standing longer than this is released to the background model (the project's
        ``[tracking] stop_hold_s``, same name and default).
    max_speed_px_s: detections implying a faster motion are not associated.
    reacquire_radius: a newly confirmed track within this many box heights of a coasting or lost track takes its
        identity (the person was lost because the prediction drifted, e.g. after a merge with a distractor).
    reacquire_min_area: a detection clipped by the image border that is smaller than this fraction of the track's
        reference area (``reference_area_px``) is a sliver (a foot entering, a piece of a torso split off at the
        edge): it does not recover a lost track, and its row is no measurement of the person's reference point
        (see ``is_partial``).
    area_deadband: relative area change vs the track's unoccluded area that is normal (gait); beyond it the
        measurement covariance grows (see ``measurement_cov``).
    """

    candidate_accel_sigma_px_s2: float = 200.0
    speed_change_heights_s: float = 0.3
    gait_sigma_px: float = 1.5
    gait_sigma_fraction: float = 0.02
    gate_chi2: float = 25.0
    min_hits: int = 3
    confirm_min_net_px: float = 8.0
    confirm_min_net_heights: float = 0.15
    confirm_min_age_s: float = 1.0
    confirm_min_straightness: float = 0.6
    confirm_window_s: float = 2.5
    appearance_confirms: bool = True
    tentative_max_miss: int = 2
    reject_zone_s: float = 15.0
    max_coast_s: float = 1.5
    lost_keep_s: float = 4.0
    merge_area_ratio: float = 1.2
    merge_width_ratio: float = 1.5
    stop_speed_px_s: float = 6.0
    stop_hold_s: float = 30.0
    max_speed_px_s: float = 2000.0
    area_deadband: float = 0.2
    reacquire_radius: float = 2.0
    reacquire_min_area: float = 0.25

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not np.isfinite(value) or value < 0:
                raise InputError(f"MultiTargetSettings.{name} must be finite and >= 0, got {value}")
        if self.min_hits < 1:
            raise InputError("MultiTargetSettings.min_hits must be >= 1")


@dataclass
class Track:
    """Mutable state of one track (internal to the tracker; read by the tracker for output and holds)."""

    key: int
    x: np.ndarray  # (4,) u, v, du/dt, dv/dt  [px, px/s]
    P: np.ndarray  # (4, 4)
    t_s: float
    birth_t_s: float
    state: TrackState = TENTATIVE
    track_id: int = -1
    hits: int = 1
    misses: int = 0
    last_seen_t_s: float = 0.0
    area_px: float = 0.0
    full_area_px: float = 0.0  # slowly decaying maximum of the unclipped area (the unoccluded silhouette)
    full_hits: int = 0  # detections not clipped by the image border
    peak_area_px: float = 0.0  # largest detection area so far, clipped ones included
    full_wh_px: np.ndarray = field(default_factory=lambda: np.zeros(2))  # decaying maximum of the unclipped box size
    stride_aspect: float = 0.0  # maximum of the unclipped box width / height, decaying only while walking
    bbox_xywh_px: np.ndarray = field(default_factory=lambda: np.zeros(4))
    net_px: np.ndarray = field(default_factory=lambda: np.zeros(2))
    path_px: float = 0.0
    person_hits: int = 0  # detections whose box the HOG people detector called a person
    last_moving_t_s: float = 0.0
    detection_index: int = -1  # index into this frame's detections, -1 if none
    merged: bool = False

    @property
    def established(self) -> bool:
        return self.state in (CONFIRMED, COASTING)

    def speed_px_s(self) -> float:
        return float(np.hypot(self.x[2], self.x[3]))


class MultiTargetTracker:
    """Kalman + Hungarian tracking of the detections of one camera, one frame at a time."""

    def __init__(self, settings: MultiTargetSettings | None = None) -> None:
        self.settings = settings or MultiTargetSettings()
        self.tracks: list[Track] = []
        self._next_key = 0
        self._next_id = 1
        self.reject_zones: list[tuple[np.ndarray, float]] = []  # (bbox, expiry t_s)
        self._t_s: float | None = None

    # ---------------------------------------------------------------- Kalman
    def _predict(self, tr: Track, t_s: float) -> None:
        dt = t_s - tr.t_s
        if dt <= 0:
            return
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        if tr.state == TENTATIVE:
            q = self.settings.candidate_accel_sigma_px_s2**2
            G = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * q
        else:  # a person: continuous white-noise acceleration at a walker's scale
            q = (self.settings.speed_change_heights_s * max(float(tr.full_wh_px[1]), float(tr.bbox_xywh_px[3]))) ** 2
            G = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * q
        Q = np.zeros((4, 4))
        Q[0::2, 0::2] = G  # the (u, du) block
        Q[1::2, 1::2] = G  # the (v, dv) block
        tr.x = F @ tr.x
        tr.P = F @ tr.P @ F.T + Q
        tr.bbox_xywh_px = tr.bbox_xywh_px + np.array([tr.x[2] * dt, tr.x[3] * dt, 0, 0])
        tr.t_s = t_s

    def gait_var_px2(self, tr: Track) -> float:
        """Variance (px²) of the centroid about the body's smooth path for this track (see the settings)."""
        s = self.settings
        return max(s.gait_sigma_px, s.gait_sigma_fraction * tr.full_wh_px[1]) ** 2

    def _innovation_cov(self, tr: Track, R: np.ndarray) -> np.ndarray:
        return tr.P[:2, :2] + R + np.eye(2) * self.gait_var_px2(tr)

    def _update(self, tr: Track, z: np.ndarray, R: np.ndarray) -> None:
        S = self._innovation_cov(tr, R)
        K = tr.P[:, :2] @ np.linalg.inv(S)
        tr.x = tr.x + K @ (z - tr.x[:2])
        tr.P = (np.eye(4) - K[:, :2] @ np.eye(2, 4)) @ tr.P
        tr.P = 0.5 * (tr.P + tr.P.T)

    # ---------------------------------------------------------------- frame step
    def step(self, t_s: float, det: Detections, motions: list[BlobMotion],
             persons: list[bool] | None = None) -> list[Track]:
        """Advance to time ``t_s`` with this frame's detections, their motions and (optional) whether the HOG people
        detector calls each a person (``appearance_confirms``); returns the live tracks.

        Each returned track's ``detection_index`` says which detection updated it (-1: none).
        """
        if len(motions) != len(det) or (persons is not None and len(persons) != len(det)):
            raise InputError("MultiTargetTracker.step: one BlobMotion (and person flag) per detection is needed")
        self._persons = persons if persons is not None else [False] * len(det)
        if self._t_s is not None and t_s < self._t_s:
            raise InputError(f"MultiTargetTracker.step: time went backwards ({t_s} < {self._t_s})")
        self._t_s = t_s
        self.reject_zones = [(b, exp) for b, exp in self.reject_zones if exp > t_s]
        for tr in self.tracks:
            self._predict(tr, t_s)
            tr.detection_index = -1
            tr.merged = False
        assigned = self._associate(det, t_s)
        used = set()
        for ti, di in assigned:
            tr = self.tracks[ti]
            used.add(di)
            self._apply_detection(tr, det, di, motions[di], t_s)
        for tr in self.tracks:
            if tr.detection_index < 0:
                tr.misses += 1
        for di in range(len(det)):
            if di not in used and not self._claimed_by_merge(di) and not self._suppressed(det, di):
                self._birth(det, di, t_s)
        self._manage_states(t_s)
        return list(self.tracks)

    def _associate(self, det: Detections, t_s: float) -> list[tuple[int, int]]:
        s = self.settings
        nt, nd = len(self.tracks), len(det)
        self._merge_claims: set[int] = set()
        if nt == 0 or nd == 0:
            return []
        cost = self._cost_matrix(det, t_s)
        # merged blobs: a detection in the gate of an established track and much larger than it (two people,
        # a person and a distractor), or whose box holds the predicted positions of several established tracks (a
        # camouflaged person adds little area), updates no track; its tracks coast and it gives birth to nothing
        claims: dict[int, list[int]] = {}
        for j in range(nd):
            owners = [i for i in range(nt) if cost[i, j] < _BIG and self.tracks[i].established]
            bx, by, bw, bh = det.bbox_xywh_px[j]
            covers_all = len(owners) > 1 and all(bx <= self.tracks[i].x[0] <= bx + bw and by <= self.tracks[i].x[1]
                                                  <= by + bh for i in owners)  # one blob over two predicted people
            larger = all(det.area_px[j] > s.merge_area_ratio * self.tracks[i].full_area_px
                         or _aspect(det.bbox_xywh_px[j]) > s.merge_width_ratio * self.tracks[i].stride_aspect
                         for i in owners)
            if owners and not det.clipped[j] and all(self.tracks[i].full_hits >= 5 for i in owners) and (
                    covers_all or larger):
                claims[j] = owners
        full = cost.copy()
        cost[:, list(claims)] = _BIG
        rows, cols = linear_sum_assignment(cost)
        pairs = [(int(i), int(j)) for i, j in zip(rows, cols) if cost[i, j] < _BIG]
        # a merged blob is the union of the people it covers: when every one of its owners is measured by a
        # silhouette of its own in this frame, the blob holds none of them (it is someone else: a person walking
        # into the gate of a tracked one), so it is no merge; it is assigned among the tracks left unassigned
        measured = {i for i, _ in pairs}
        free = [j for j, owners in claims.items() if all(i in measured for i in owners)]
        for j in claims:
            if j not in free:
                self._merge_claims.add(j)
                for i in claims[j]:
                    self.tracks[i].merged = True
        if free:
            left = [i for i in range(nt) if i not in measured]
            if left:
                sub = full[np.ix_(left, free)]
                for a, b in zip(*linear_sum_assignment(sub)):
                    if sub[a, b] < _BIG:
                        pairs.append((left[a], free[b]))
        return pairs

    def _cost_matrix(self, det: Detections, t_s: float) -> np.ndarray:
        """(tracks, detections) association cost (module docstring), ``_BIG`` outside the gates. Every pair's innovation
        covariance S = P + R + gait (``_innovation_cov`` with ``measurement_cov``) is formed at once as 2 x 2 arrays:
        numpy over the pairs, no Python loop over them, so a crowd's tracks x detections costs array operations."""
        s = self.settings
        tr = self.tracks
        P = np.array([t.P[:2, :2] for t in tr])  # (nt, 2, 2)
        x = np.array([t.x[:2] for t in tr])
        gait = np.array([self.gait_var_px2(t) for t in tr])
        full_area = np.array([t.full_area_px for t in tr])
        full_wh = np.array([t.full_wh_px for t in tr])
        full_hits = np.array([t.full_hits for t in tr])
        established = np.array([t.established for t in tr])
        lost = np.array([t.state == LOST for t in tr])
        dt_seen = np.maximum(t_s - np.array([t.last_seen_t_s for t in tr]), 1e-3)
        area, wh, clipped = det.area_px, det.bbox_xywh_px[:, 2:], det.clipped
        # measurement_cov for every pair: the blob's covariance plus the area-excess term of established tracks
        ref = np.where(established & (full_hits >= 5), full_area, 0.0)[:, None]  # (nt, 1)
        excess = np.where(ref > 0, np.maximum(0.0, np.abs(area[None] / np.where(ref > 0, ref, 1.0) - 1.0)
                                              - s.area_deadband), 0.0)
        half = np.maximum(wh[None], full_wh[:, None]) / 2  # (nt, nd, 2)
        S = P[:, None] + det.cov_px2[None] + gait[:, None, None, None] * np.eye(2)
        S[..., 0, 0] += (excess * half[..., 0]) ** 2
        S[..., 1, 1] += (excess * half[..., 1]) ** 2
        r = det.centroid_px[None] - x[:, None]  # (nt, nd, 2)
        a, b, d = S[..., 0, 0], 0.5 * (S[..., 0, 1] + S[..., 1, 0]), S[..., 1, 1]
        det_s = a * d - b * b
        d2 = (d * r[..., 0] ** 2 - 2 * b * r[..., 0] * r[..., 1] + a * r[..., 1] ** 2) / det_s
        sliver = lost[:, None] & clipped[None] & (area[None] < s.reacquire_min_area * full_area[:, None])
        sd = np.sqrt(np.stack([P[:, 0, 0], P[:, 1, 1]], axis=1))  # (nt, 2)
        part = ((full_hits >= 5)[:, None] & (area[None] < full_area[:, None])
                & np.any(np.abs(r) > 0.5 * full_wh[:, None] + 3 * sd[:, None], axis=2))
        far = np.hypot(r[..., 0], r[..., 1]) > s.max_speed_px_s * dt_seen[:, None] + 3 * np.sqrt(a + d)
        ok = ~sliver & ~part & (d2 <= s.gate_chi2) & ~far
        cost = d2 + np.log(np.where(ok, det_s, 1.0)) + np.where(established, 0.0, 5.0)[:, None]
        return np.where(ok, cost, _BIG)

    def _claimed_by_merge(self, di: int) -> bool:
        return di in self._merge_claims

    def _apply_detection(self, tr: Track, det: Detections, di: int, motion: BlobMotion, t_s: float) -> None:
        s = self.settings
        z = det.centroid_px[di]
        prev_c = tr.x[:2].copy()
        if tr.state == LOST:  # after a loss the person may have turned: restart the motion like a birth
            tr.x[2:] = 0.0
            tr.P[2:, :] = 0.0
            tr.P[:, 2:] = 0.0
            tr.P[2:, 2:] = np.eye(2) * 300.0**2
        self._update(tr, z, self.measurement_cov(tr, det, di))
        step = motion.flow_px if motion.measured else (z - prev_c if tr.state == TENTATIVE else tr.x[2:] * 0)
        if tr.state == TENTATIVE:
            tr.net_px = tr.net_px + step
            tr.path_px += float(np.hypot(*step))
        tr.hits += 1
        tr.person_hits += int(self._persons[di])
        tr.misses = 0
        tr.last_seen_t_s = t_s
        tr.detection_index = di
        a = det.area_px[di]
        tr.peak_area_px = max(tr.peak_area_px, float(a))
        tr.area_px = a if (tr.area_px <= 0 or det.clipped[di] or tr.hits < 5) else 0.8 * tr.area_px + 0.2 * a
        if not det.clipped[di]:
            tr.full_area_px = a if tr.full_hits == 0 else max(a, 0.97 * tr.full_area_px)
            wh = det.bbox_xywh_px[di, 2:]
            tr.full_wh_px = wh.copy() if tr.full_hits == 0 else np.maximum(wh, 0.97 * tr.full_wh_px)
            tr.full_hits += 1
        moving = tr.speed_px_s() > s.stop_speed_px_s or (motion.measured and np.hypot(*motion.flow_px) > 1.0)
        if not det.clipped[di]:  # a standing person's narrow box does not make their next stride look like a merge
            tr.stride_aspect = max(_aspect(det.bbox_xywh_px[di]), (0.97 if moving else 1.0) * tr.stride_aspect)
        tr.bbox_xywh_px = det.bbox_xywh_px[di].copy()
        if tr.state in (COASTING, LOST):
            tr.state = CONFIRMED
        if moving:
            tr.last_moving_t_s = t_s

    def measurement_cov(self, tr: Track, det: Detections, di: int) -> np.ndarray:
        """(2, 2) px² covariance of detection ``di`` as a measurement of track ``tr``: the blob's own covariance
        plus, when its area departs from the track's unoccluded area by more than ``area_deadband`` (partial
        occlusion by a pole or another person, clipping, a merge), σ = excess × half the box size per axis (the
        larger of the detection's box and the track's unclipped box: the unseen part can be anywhere in the body)."""
        cov = det.cov_px2[di].copy()
        ref = tr.full_area_px if tr.established and tr.full_hits >= 5 else 0.0
        if ref > 0:
            excess = max(0.0, abs(det.area_px[di] / ref - 1.0) - self.settings.area_deadband)
            w, h = np.maximum(det.bbox_xywh_px[di, 2:], tr.full_wh_px)
            cov += np.diag([(excess * w / 2) ** 2, (excess * h / 2) ** 2])
        return cov

    @staticmethod
    def reference_area_px(tr: Track) -> float:
        """The area (px²) a full view of the track's person has: its unoccluded area once seen unclipped five
        times, before that the largest area seen (a person entering at the border grows into view)."""
        return tr.full_area_px if tr.full_hits >= 5 else tr.peak_area_px

    def is_partial(self, tr: Track, area_px: float, clipped: bool) -> bool:
        """Whether a detection of ``tr`` is a sliver at the image border (see ``reacquire_min_area``): its
        centroid is that of a piece of the person, not of the person."""
        return bool(clipped) and area_px < self.settings.reacquire_min_area * self.reference_area_px(tr)

    def _suppressed(self, det: Detections, di: int) -> bool:
        u, v = det.centroid_px[di]
        for bbox, _ in self.reject_zones:
            x, y, w, h = bbox
            if x <= u <= x + w and y <= v <= y + h:
                return True
        # a detection inside an established track's box is a fragment of it, not a new person
        for tr in self.tracks:
            if tr.established:
                x, y, w, h = tr.bbox_xywh_px
                if x <= u <= x + w and y <= v <= y + h:
                    return True
        return False

    def _birth(self, det: Detections, di: int, t_s: float) -> None:
        clipped = bool(det.clipped[di])
        tr = Track(key=self._next_key, x=np.array([*det.centroid_px[di], 0.0, 0.0]), P=np.zeros((4, 4)), t_s=t_s,
                   birth_t_s=t_s, last_seen_t_s=t_s, area_px=float(det.area_px[di]),
                   full_area_px=float(det.area_px[di]), full_hits=int(not clipped),
                   peak_area_px=float(det.area_px[di]), stride_aspect=0.0 if clipped else _aspect(det.bbox_xywh_px[di]),
                   full_wh_px=np.zeros(2) if clipped else det.bbox_xywh_px[di, 2:].copy(),
                   bbox_xywh_px=det.bbox_xywh_px[di].copy(), last_moving_t_s=t_s, detection_index=di,
                   person_hits=int(self._persons[di]))
        tr.P = np.diag([*np.diag(det.cov_px2[di]) + self.gait_var_px2(tr), 300.0**2, 300.0**2])
        self._next_key += 1
        self.tracks.append(tr)

    def _lost_nearby(self, tr: Track, taken: set[int]) -> Track | None:
        """The nearest coasting or lost track within ``reacquire_radius`` box heights of ``tr``, if any, that
        no other track took over in this step (``taken``: keys): an identity belongs to one track."""
        best, best_d = None, np.inf
        for other in self.tracks:
            if (other is tr or other.state not in (COASTING, LOST) or other.detection_index >= 0
                    or other.key in taken):
                continue
            d = float(np.hypot(*(other.x[:2] - tr.x[:2])))
            if d <= self.settings.reacquire_radius * max(other.bbox_xywh_px[3], 1.0) and d < best_d:
                best, best_d = other, d
        return best

    def _manage_states(self, t_s: float) -> None:
        s = self.settings
        keep = []
        dropped: set[int] = set()
        for tr in self.tracks:
            if tr.state == TENTATIVE:
                net = float(np.hypot(*tr.net_px))
                need = max(s.confirm_min_net_px, s.confirm_min_net_heights * float(tr.bbox_xywh_px[3]))
                # confirmed on a frame that measures it: a candidate unseen in its last frames has no evidence now
                # (it is dropped after tentative_max_miss misses, not promoted)
                walker = net >= need and net >= s.confirm_min_straightness * tr.path_px
                person = s.appearance_confirms and tr.person_hits >= s.min_hits
                if (tr.detection_index >= 0 and tr.hits >= s.min_hits and t_s - tr.birth_t_s >= s.confirm_min_age_s
                        and (walker or person)):
                    tr.state = CONFIRMED
                    old = self._lost_nearby(tr, dropped)
                    if old is not None:  # the same person, whose track coasted off course: keep the identity
                        tr.track_id = old.track_id
                        dropped.add(old.key)
                    else:
                        tr.track_id = self._next_id
                        self._next_id += 1
                elif t_s - tr.birth_t_s > s.confirm_window_s:
                    self.reject_zones.append((self._grown(tr.bbox_xywh_px), t_s + s.reject_zone_s))
                    continue
                elif tr.misses > s.tentative_max_miss:
                    if (tr.hits >= s.min_hits and tr.path_px >= s.confirm_min_net_px
                            and net < s.confirm_min_straightness * tr.path_px):
                        # it went back and forth before it faded (a flickering flag, a bush swaying in and out of
                        # the foreground): a distractor too, although it was not seen for a whole window
                        self.reject_zones.append((self._grown(tr.bbox_xywh_px), t_s + s.reject_zone_s))
                    continue
            elif tr.detection_index < 0:
                unseen = t_s - tr.last_seen_t_s
                if tr.state == LOST and unseen > s.max_coast_s + s.lost_keep_s:
                    continue
                if tr.state in (CONFIRMED, COASTING):
                    tr.state = LOST if unseen > s.max_coast_s else COASTING
                    if tr.state == LOST:
                        # unseen this long, the person may have turned any way: their heading is unknown, their
                        # speed is not (the velocity's covariance gets the speed squared on both axes)
                        tr.P[2:, 2:] += np.eye(2) * tr.speed_px_s() ** 2
            keep.append(tr)
        self.tracks = [t for t in keep if t.key not in dropped]

    @staticmethod
    def _grown(bbox: np.ndarray, frac: float = 0.25) -> np.ndarray:
        x, y, w, h = bbox
        return np.array([x - frac * w, y - frac * h, w * (1 + 2 * frac), h * (1 + 2 * frac)])

    def is_held(self, tr: Track) -> bool:
        """Whether the background model must not learn this track's region now."""
        if tr.state == TENTATIVE:
            return True
        if tr.state == LOST:
            return False
        return (self._t_s or 0.0) - tr.last_moving_t_s <= self.settings.stop_hold_s


def _aspect(bbox_xywh_px: np.ndarray) -> float:
    """Width / height of a box (x, y, w, h)."""
    return float(bbox_xywh_px[2]) / max(float(bbox_xywh_px[3]), 1.0)
