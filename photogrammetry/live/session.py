"""The live loop: frames of every camera → each camera's tracker → association → the incremental estimator.

Each camera's frames go through that camera's ``HumanTracker`` as they arrive (``streams``: files played at their
frame rate or URLs). An epoch is a frame of the first (reference) camera, at its time on the common clock (frame
time plus the camera's clock offset from the finished run, ``site``); it is complete once every other camera has
tracked a frame at or after that time (or has ended), and is then associated and estimated:

- association: the batch's own (``observe.many_cameras.associate_cameras``: epipolar association, one-person
  tests, identity cuts, head centres) over the last ``window_s`` seconds of confirmed rows, with the clocks, the
  gate and the model error as the run measured them; the rows of this epoch are kept, and those of a person the
  estimator has not had yet over the last half lag (a pair is known only once several of its epochs agree: those
  epochs join the smoother late, and their positions come out with the epoch that paired them). Re-running it
  over a window keeps the decisions the batch makes from evidence over time, causally;
- estimation: ``estimator.LiveEstimator`` (the batch's trajectory factors in a fixed-lag smoother; a one-camera
  epoch is used within ``[adjustment] single_view_max_s`` after its person's last two-camera epoch, the batch's
  rule looking back only).

Every epoch's positions are emitted at once (``on_update``: local ENU, WGS84, σ, latency from the newest frame's
arrival to the emission) and the final trajectories are the fixed-lag smoothed ones.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from photogrammetry.adjustment.problem import TARGET_ID
from photogrammetry.association import INTERPOLATE_MAX_FRAMES, SAME_INSTANT_S, CameraTracks
from photogrammetry.errors import InputError
from photogrammetry.live.estimator import LiveEpoch, LiveEstimator
from photogrammetry.live.site import LiveSite
from photogrammetry.live.streams import StreamEnd, StreamFrame
from photogrammetry.observe.many_cameras import associate_cameras, single_camera_targets
from tracking.human.tracker import HumanTracker
from tracking.human.tracks_io import TrackState
from tracking.video import Frame

log = logging.getLogger("stereotrack.live")


@dataclass
class _CameraState:
    tracker: HumanTracker
    rows: deque = field(default_factory=deque)  # confirmed rows with a measured point: (t common s, TrackRow)
    tracked_s: float = -np.inf  # common-clock time of the last frame tracked
    ended: bool = False
    frames: int = 0
    boxes: list = field(default_factory=list)  # this frame's confirmed boxes (x, y, w, h, track id) for overlays
    image: np.ndarray | None = None  # the last frame tracked


class _People:
    """Stable person numbers for the estimator across the windows the association is re-run over.

    The association's target ids name the reference camera's track pieces, numbered afresh in every window: the
    jump and switch tests cut the tracker's tracks and give the pieces the next free numbers of that window, so
    one number names different people from one window to the next, and the estimator's motion prior would join
    them. A person here is a tracker track of the reference camera from one cut on: the cuts each window makes
    (its summary's ``jumps`` and ``switch_cuts``) are kept per tracker track, and a row of a piece belongs to its
    track's person from the latest kept cut at or before the row's time. A cut that has left the window is kept
    (out of sight, its evidence gone: a break in a trajectory, never two people joined); one the window still
    covers but no longer makes is taken back (``of_window``). Two cameras or one (more: the merged ids are the pairs'
    combinations, and the association's own numbers are used)."""

    def __init__(self) -> None:
        self._cuts: dict[int, list[float]] = {}  # tracker track → cut times (s) seen
        self._number: dict[tuple[int, float | None], int] = {}  # (tracker track, cut time) → person number

    def of_window(self, summary: dict, reference: str, on_reference: set[int], rows: CameraTracks | None = None):
        """A function (piece id of this window, row time s) → person number; None for an id without rows of the
        reference camera (``on_reference``: the ids that have some): another camera's unmatched track, which the
        association numbers above the reference's pieces of this window. ``rows``: the window's rows of the
        reference camera (the tracker's ids): a kept cut of one of its tracks that lies after the track's first row
        here, which this window no longer makes, is taken back (the evidence changed its mind; a cut before the
        window's rows is only out of sight, and kept)."""
        parent: dict[int, tuple[int, float]] = {}  # piece → (the piece it was cut from, cut time)
        cuts = list((summary.get("jumps") or {}).get("cuts") or []) + list(summary.get("switch_cuts") or [])
        for c in cuts:
            if c["camera"] == reference:
                parent[int(c["new_track"])] = (int(c["track"]), float(c["t_s"]))
        made: dict[int, list[float]] = {}

        def track_of(piece: int) -> int:
            for _ in range(len(parent)):  # a chain of cuts back to the tracker's track
                if piece not in parent:
                    break
                piece = parent[piece][0]
            return piece

        for piece, (_, t_cut) in parent.items():
            made.setdefault(track_of(piece), []).append(t_cut)
        if rows is not None:
            for track in np.unique(rows.track_id).tolist():
                first = float(np.min(rows.t_s[rows.track_id == track]))
                now = made.get(int(track), [])
                kept = self._cuts.get(int(track), [])
                self._cuts[int(track)] = [t for t in kept if t <= first + SAME_INSTANT_S
                                          or any(abs(t - m) <= SAME_INSTANT_S for m in now)]
        for track, now in made.items():
            times = self._cuts.setdefault(track, [])
            for t_cut in now:
                if all(abs(t_cut - t) > SAME_INSTANT_S for t in times):
                    times.append(t_cut)
            times.sort()

        def person_of(piece: int, t_s: float) -> int | None:
            return self._person(track_of(piece), t_s) if piece in on_reference else None

        return person_of

    def _person(self, track: int, t_s: float) -> int:
        earlier = [t for t in self._cuts.get(track, []) if t <= t_s + SAME_INSTANT_S]
        key = (track, earlier[-1] if earlier else None)
        return self._number.setdefault(key, len(self._number) + 1)


def _association_number(piece: int, _t_s: float) -> int:
    """Three or more cameras: the association's own number of the person (``_People``)."""
    return piece


@dataclass(frozen=True)
class EpochUpdate:
    """One epoch's output: ``t_s`` (common clock, s), the estimates, the latency (s) from the arrival of the
    newest frame it needed to its estimate, and the frames' arrival time (time.monotonic())."""

    t_s: float
    frame: int
    estimates: tuple[LiveEpoch, ...]
    latency_s: float
    arrived_s: float


class LiveTracker:
    """Feed ``StreamFrame``/``StreamEnd`` items with :meth:`push`; each completed epoch comes back from it."""

    def __init__(self, site: LiveSite, trackers: dict[str, HumanTracker], *, window_s: float = 4.0,
                 lag_s: float = 2.0):
        """``trackers``: each camera's ``HumanTracker``, ready for the stream's first frame."""
        self.site, self.window_s = site, float(window_s)
        self.late_s = 0.5 * float(lag_s)  # a person paired late brings their epochs this far back into the smoother
        self.cams = {name: _CameraState(trackers[name]) for name in site.names}
        self.estimator = LiveEstimator(site.models, site.T_cam_world, site.pose_cov, site.plane, site.settings, lag_s,
                                       site.config.adjustment.single_view_max_s)
        self._epochs: deque = deque()  # reference frames waiting for the other cameras: (t common, frame, arrived)
        self._people = _People()
        self.epochs_done = 0

    def push(self, item: StreamFrame | StreamEnd) -> list[EpochUpdate]:
        """Track one frame (or note a camera's end); returns the epochs this completes, in time order."""
        name = item.camera
        cam = self.cams.get(name)
        if cam is None:
            raise InputError(f"live: frames of camera {name!r}, which is not in the project's [cameras]")
        if isinstance(item, StreamEnd):
            cam.ended = True
            return self._complete()
        t_common = item.t_s + self.site.offsets_s.get(name, 0.0)
        result = cam.tracker.process(Frame(item.index, item.t_s, item.image))
        cam.frames += 1
        cam.tracked_s, cam.image = t_common, item.image
        cam.boxes = []
        for row in result.rows:
            if row.state != TrackState.CONFIRMED:
                continue
            if row.frame == item.index:
                cam.boxes.append((row.x_px, row.y_px, row.w_px, row.h_px, int(row.track_id)))
            point = (row.head_u_px, row.head_v_px) if self.site.point == "head" else (row.u_px, row.v_px)
            if np.all(np.isfinite(point)):
                cam.rows.append((row.t_s + self.site.offsets_s.get(name, 0.0), row))
        if name == self.site.names[0]:
            self._epochs.append((t_common, item.index, item.arrived_s))
        self._prune(t_common)
        return self._complete()

    def last_image(self, camera: str) -> np.ndarray | None:
        """The last frame ``camera``'s tracker saw (None before its first)."""
        return self.cams[camera].image

    def warm_up(self) -> None:
        """Run the association and the solver's first calls once on nothing, so that the first epoch does not
        pay for imports and first-call set-up (seconds of latency otherwise)."""
        empty = [self._window(n, 0.0) for n in self.site.names]
        if len(empty) > 1:
            associate_cameras(empty, self.site.stereos, self.site.geometry, self.site.point)

    def _complete(self) -> list[EpochUpdate]:
        out = []
        while self._epochs:
            t, frame, arrived = self._epochs[0]
            if not all(c.ended or c.tracked_s >= t - SAME_INSTANT_S for c in self.cams.values()):
                break
            self._epochs.popleft()
            out.append(self._epoch(t, frame, arrived))
        return out

    def _prune(self, t_now: float) -> None:
        keep_from = t_now - self.window_s - 1.0
        for cam in self.cams.values():
            while cam.rows and cam.rows[0][0] < keep_from:
                cam.rows.popleft()

    # ------------------------------------------------------------------ one epoch
    def _epoch(self, t: float, frame: int, arrived: float) -> EpochUpdate:
        site = self.site
        tracks = [self._window(n, t) for n in site.names]
        if len(site.names) == 1:
            reference = site.calibrations[site.names[0]].camera
            obs, summary = single_camera_targets(tracks[0], site.geometry, site.point, reference)
        else:
            obs, summary = associate_cameras(tracks, site.stereos, site.geometry, site.point,
                                             known=site.model_errors or None)
        targets = obs.of_kind("target")
        ids = [TARGET_ID.match(p) for p in targets.point_id[targets.camera == 0].tolist()]
        on_reference = {int(m.group(1)) for m in ids if m}
        person_of = (self._people.of_window(summary, site.names[0], on_reference, tracks[0]) if len(site.names) <= 2
                     else _association_number)
        now = targets.select((targets.t_s > t - self.late_s) & (targets.t_s < t + 1e-3))
        groups: dict[str, list[int]] = {}
        for i, pid in enumerate(now.point_id.tolist()):
            groups.setdefault(pid, []).append(i)
        for pid, idx in sorted(groups.items(), key=lambda g: (float(now.t_s[g[1][0]]), g[0])):
            m = TARGET_ID.match(pid)
            if m is None:
                continue
            cams = now.camera[idx]
            uv, cov = np.empty((len(idx), 2)), np.empty((len(idx), 2, 2))
            for k, (c, i) in enumerate(zip(cams.tolist(), idx)):
                uv[k], cov[k] = (a[0] for a in site.working_pixels(c, now.uv_px[i:i + 1], now.cov_px2[i:i + 1]))
            epoch_t = t if abs(float(now.t_s[idx[0]]) - t) < 1e-3 else float(np.mean(now.t_s[idx]))
            person = person_of(int(m.group(1)), float(now.t_s[idx[0]]))
            if person is not None:  # refused unless after its last epoch
                self.estimator.add(person, epoch_t, cams, uv, cov)
        estimates = tuple(self.estimator.update())
        self.epochs_done += 1
        return EpochUpdate(t, frame, estimates, time.monotonic() - arrived, arrived)

    def _window(self, name: str, t: float) -> CameraTracks:
        """The confirmed rows of camera ``name`` within the window ending at ``t`` (plus the frames the
        association may interpolate from), as the batch's ``CameraTracks``."""
        cam = self.cams[name]
        ahead = INTERPOLATE_MAX_FRAMES / max(self.site.fps[name], 1e-9)
        sel = [(tc, r) for tc, r in cam.rows if t - self.window_s < tc <= t + ahead]
        if not sel:
            return CameraTracks(name, np.zeros(0, int), np.zeros(0), np.zeros(0, int), np.zeros((0, 2)),
                                np.zeros((0, 2, 2)), np.zeros((0, 4)))
        rows = [r for _, r in sel]
        head = self.site.point == "head"
        uv = np.array([(r.head_u_px, r.head_v_px) if head else (r.u_px, r.v_px) for r in rows])
        cov = np.array([[[r.cov_head_uu_px2, r.cov_head_uv_px2], [r.cov_head_uv_px2, r.cov_head_vv_px2]] if head else
                        [[r.cov_uu_px2, r.cov_uv_px2], [r.cov_uv_px2, r.cov_vv_px2]] for r in rows])
        return CameraTracks(name, np.array([r.frame for r in rows]), np.array([tc for tc, _ in sel]),
                            np.array([r.track_id for r in rows]), uv, cov, np.array([r.bbox_xywh_px for r in rows]))
