"""Stereo association of two cameras' per-camera tracks into target rows of ``Observations``.

Epochs are paired by timestamp (nearest, one-to-one, within a tolerance), never by frame number. Every (left track,
right track) pair is scored by the median symmetric epipolar distance (px, undistorted, from the stereo calibration)
over their paired epochs; tracks are matched one-to-one by the Hungarian method
(``scipy.optimize.linear_sum_assignment``) among pairs under the gate with at least ``MIN_PAIRED_EPOCHS`` epochs
under it: one or two epochs on an epipolar line prove little when many tracks share the views (the gate's band of a
few px covers about 1 % of the image, so an unrelated track passes one epoch by coincidence about that often, per
candidate), as one or two failing epochs do not make a switch (``observe.switches``). One-to-one holds per instant,
not per track: a track may then pair with further tracks of the other camera on the epochs that no matched pair
holds (``pieces_of_one_person``: a person's track in one camera is often several in the other). A matched pair's
epochs share one point id ``trk<left track id>@t=<left time>``. A paired epoch whose own epipolar distance exceeds
the gate (or that fails the one-person tests) is not triangulated: its rows become single-camera epochs of the
track, each cut at the track's height (measured on the train split: keeping them is more accurate than leaving
either or both out, 7.7 against 8.2 and 8.4 cm pooled). A track has one position per instant, so where the two rows
carry the same time (genlocked cameras, or frame / fps on both) the left row (the reference camera's) stays alone.
Any epoch seen by one camera only becomes a single-camera epoch with its own id (a right row's carries the camera's
name, ``single_view_id``, apart from a left row of the same time). Right tracks left unmatched get fresh ids above
every left id.

With a ``PersonGeometry`` the epipolar gate is not enough: a candidate pair must also be geometrically one
person (``photogrammetry.observe.one_person``: the rays meet at a body-centre height above the ground, the
two boxes give one body height at the triangulated range). A pair failing that is rejected before the
matching (so its tracks may pair with their true partners); an epoch of an accepted pair failing it is split
as over the gate (an identity switch, a hidden or clipped body), counted by reason.

Cameras that are not genlocked expose at different times (a timestamps file with ``t_right ≠ t_left``): a
person walking 1.3 m/s moves 5 cm in 40 ms, and triangulating two exposures 40 ms apart as one point puts it
5 cm × range / base off (25 cm at 10 m from 2 m). A paired epoch's right measurement is therefore the right
track's reference point at the **left** exposure time: interpolated linearly between the right track's two rows
nearest in time, one on each side (at the track's ends, the two nearest), when they lie within
``INTERPOLATE_MAX_FRAMES`` frame intervals of it; the pixel covariance is kept (conservative: interpolating
averages two rows' noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from photogrammetry._validate import as_float_array, as_int_array
from photogrammetry.camera import StereoCalibration
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.observe.one_person import PersonGeometry, one_person_test
from photogrammetry.triangulation import fundamental_from_poses, undistort_to_pixels

MIN_PAIRED_EPOCHS = 3  # epochs under the gate a pair needs, and failing ones that cut it (``observe.switches``)
SAME_INSTANT_S = 1e-6  # two rows' times closer than this are one instant (s)
INTERPOLATE_MAX_FRAMES = 2.5  # rows further from the left exposure than this (frame intervals) are not used


def target_id(track_id: int, t_s: float) -> str:
    """Point id of one epoch of one track: ``"trk<id>@t=<t_s to ms>"``."""
    return f"trk{int(track_id)}@t={float(t_s):.3f}"


def single_view_id(track_id: int, t_s: float, camera: str) -> str:
    """Point id of an epoch that only ``camera`` measured: ``"trk<id>@t=<t_s>~<camera>"``. The camera's name
    keeps it apart from the other camera's row at the same time (synchronised cameras stamp equal times),
    which would otherwise share its id and be triangulated with it."""
    return f"{target_id(track_id, t_s)}~{camera}"


@dataclass(frozen=True)
class CameraTracks:
    """One camera's tracks (the tracks table of docs/formats.md): N rows.

    Attributes:
        camera: camera name; frame: (N,) frame numbers; t_s: (N,) epoch times (s, common clock);
        track_id: (N,) track ids of this camera; uv_px: (N, 2) reference point (distorted px);
        cov_px2: (N, 2, 2) its covariance (px²); box_xywh_px: (N, 4) the silhouette's box (px) or None.
    """

    camera: str
    frame: np.ndarray
    t_s: np.ndarray
    track_id: np.ndarray
    uv_px: np.ndarray
    cov_px2: np.ndarray
    box_xywh_px: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = as_int_array(self.frame, "CameraTracks.frame").shape[0]
        object.__setattr__(self, "frame", as_int_array(self.frame, "CameraTracks.frame", n))
        object.__setattr__(self, "t_s", as_float_array(np.ravel(self.t_s), "CameraTracks.t_s", (n,)))
        object.__setattr__(self, "track_id", as_int_array(self.track_id, "CameraTracks.track_id", n))
        object.__setattr__(self, "uv_px", as_float_array(self.uv_px, "CameraTracks.uv_px", (n, 2)))
        object.__setattr__(self, "cov_px2", as_float_array(self.cov_px2, "CameraTracks.cov_px2", (n, 2, 2)))
        if self.box_xywh_px is not None:
            object.__setattr__(self, "box_xywh_px", as_float_array(self.box_xywh_px, "CameraTracks.box_xywh_px",
                                                                   (n, 4)))
        key = np.stack([self.track_id, self.frame], axis=1)
        if len(np.unique(key, axis=0)) != n:
            raise InputError(f"CameraTracks {self.camera!r}: a track has two rows in the same frame")

    def select(self, keep: np.ndarray) -> CameraTracks:
        """The rows where ``keep`` (an (N,) mask or indices)."""
        box = None if self.box_xywh_px is None else self.box_xywh_px[keep]
        return CameraTracks(self.camera, self.frame[keep], self.t_s[keep], self.track_id[keep], self.uv_px[keep],
                            self.cov_px2[keep], box)


@dataclass(frozen=True)
class Association:
    """Result of ``associate``.

    Attributes:
        observations: target rows of both cameras (camera names ``(left, right)``).
        pairs: (left track id, right track id, median epipolar distance px) of the matched tracks.
        right_track_ids: right track id → stereo track id (matched: the left id; unmatched: a fresh id).
        n_paired_epochs: epochs with both views under one id; n_gated_epochs: paired epochs over the gate (split
            into one-camera epochs).
        rejected_pairs: (left id, right id, epochs, consistent fraction, {reason: epochs}) of candidate pairs
            under the epipolar gate that the one-person tests rejected.
        n_inconsistent_epochs: epochs of accepted pairs split because they failed the one-person tests, and
            inconsistent_reasons their count per failing test.
        pair_epochs: per matched pair (left id, right id): the left times (s, sorted) of its paired epochs and
            their symmetric epipolar distances (px; inf where the one-person tests failed), for
            ``photogrammetry.observe.switches``.
    """

    observations: Observations
    pairs: tuple[tuple[int, int, float], ...]
    right_track_ids: dict[int, int]
    n_paired_epochs: int
    n_gated_epochs: int
    rejected_pairs: tuple[tuple[int, int, int, float, dict], ...] = ()
    n_inconsistent_epochs: int = 0
    inconsistent_reasons: dict | None = None
    pair_epochs: dict | None = None


def _nearest(values: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Index into ``values`` of the nearest value to each query."""
    order = np.argsort(values)
    v = values[order]
    hi = np.clip(np.searchsorted(v, queries), 0, len(v) - 1)
    lo = np.clip(hi - 1, 0, len(v) - 1)
    pick = np.where(np.abs(v[lo] - queries) <= np.abs(v[hi] - queries), lo, hi)
    return order[pick]


def pair_epochs(t_a_s: np.ndarray, t_b_s: np.ndarray, tolerance_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one pairs (i, j) of times with |t_a[i] − t_b[j]| ≤ tolerance, each the other's nearest."""
    a, b = np.asarray(t_a_s, float), np.asarray(t_b_s, float)
    if len(a) == 0 or len(b) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    j = _nearest(b, a)
    ok = (np.abs(b[j] - a) <= tolerance_s) & (_nearest(a, b[j]) == np.arange(len(a)))
    return np.flatnonzero(ok), j[ok]


def signed_epipolar_distance_px(stereo: StereoCalibration, uv_left_px: np.ndarray,
                                uv_right_px: np.ndarray) -> np.ndarray:
    """(N,) signed symmetric epipolar distance (undistorted px): the mean of both point-to-line distances with
    the sign of the algebraic residual ``x_rᵀ F x_l``."""
    cl, cr = stereo.left.camera, stereo.right.camera
    F = fundamental_from_poses(cl, cr, np.eye(4), stereo.T_right_left)
    xl = np.column_stack([undistort_to_pixels(cl, uv_left_px), np.ones(len(uv_left_px))])
    xr = np.column_stack([undistort_to_pixels(cr, uv_right_px), np.ones(len(uv_right_px))])
    lr = xl @ F.T  # lines in the right image
    ll = xr @ F  # lines in the left image
    alg = np.sum(xr * lr, axis=1)
    return 0.5 * (alg / np.hypot(lr[:, 0], lr[:, 1]) + alg / np.hypot(ll[:, 0], ll[:, 1]))


def epipolar_distance_px(stereo: StereoCalibration, uv_left_px: np.ndarray, uv_right_px: np.ndarray) -> np.ndarray:
    """(N,) symmetric epipolar distance (mean of both point-to-line distances, undistorted px)."""
    return np.abs(signed_epipolar_distance_px(stereo, uv_left_px, uv_right_px))


def associate(
    left: CameraTracks,
    right: CameraTracks,
    stereo: StereoCalibration,
    gate_px: float = 3.0,
    tolerance_s: float | None = None,
    geometry: PersonGeometry | None = None,
    model_sigma_px: float = 0.0,
    apart: frozenset[tuple[int, int]] = frozenset(),
    pieces: bool = True,
) -> Association:
    """Associate the left and right cameras' tracks (see the module docstring).

    Args:
        left, right: the two cameras' tracks; their camera names must be the stereo calibration's.
        stereo: the stereo calibration (epipolar geometry).
        gate_px: largest symmetric epipolar distance of a match (px).
        tolerance_s: largest time difference of paired epochs; default: half the left camera's median frame
            interval.
        apart: (left id, right id) pairs known to be two people (``observe.switches``): never matched.
        pieces: also pair a track with further pieces of its person (``pieces_of_one_person``); False: whole
            tracks one-to-one only.
    Raises InputError on mismatched camera names or a non-positive gate.
    """
    if (left.camera, right.camera) != (stereo.left.camera.name, stereo.right.camera.name):
        raise InputError(
            f"associate: tracks of ({left.camera!r}, {right.camera!r}) but the stereo calibration is of "
            f"({stereo.left.camera.name!r}, {stereo.right.camera.name!r})"
        )
    if not gate_px > 0:
        raise InputError(f"associate: gate_px must be > 0, got {gate_px}")
    if tolerance_s is None:
        dt = np.diff(np.unique(left.t_s))
        tolerance_s = 0.5 * float(np.median(dt)) if len(dt) else 1e-3
    lt, rt = np.unique(left.t_s), np.unique(right.t_s)
    ia, ib = pair_epochs(lt, rt, tolerance_s)
    t_right_of_left = dict(zip(lt[ia].tolist(), rt[ib].tolist()))
    left_ids, right_ids = np.unique(left.track_id), np.unique(right.track_id)
    cost = np.full((len(left_ids), len(right_ids)), np.inf)
    dist_of: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    rejected: list[tuple[int, int, int, float, dict]] = []
    reasons_of: dict[tuple[int, int], dict] = {}
    for a, la in enumerate(left_ids.tolist()):
        rows_l = np.flatnonzero(left.track_id == la)
        for b, rb in enumerate(right_ids.tolist()):
            if (la, rb) in apart:
                continue
            rows_r = np.flatnonzero(right.track_id == rb)
            by_t = {t: r for t, r in zip(right.t_s[rows_r].tolist(), rows_r.tolist())}
            pl = [r for r in rows_l.tolist() if by_t.get(t_right_of_left.get(left.t_s[r])) is not None]
            if not pl:
                continue
            pr = [by_t[t_right_of_left[left.t_s[r]]] for r in pl]
            d = epipolar_distance_px(stereo, left.uv_px[pl], right.uv_px[pr])
            ok = np.ones(len(pl), bool)
            if geometry is not None and np.median(d) <= gate_px:
                ok, fraction, reasons = _one_person(left, right, stereo, pl, pr, d <= gate_px, geometry,
                                                    model_sigma_px)
                if fraction < geometry.min_consistent_fraction:
                    rejected.append((int(la), int(rb), int(np.sum(d <= gate_px)), round(fraction, 3), reasons))
                    continue
                reasons_of[(la, rb)] = reasons
            dist_of[(la, rb)] = (np.array(pl), np.array(pr), np.where(ok, d, np.inf))
            if np.median(d) <= gate_px and np.sum(d <= gate_px) >= MIN_PAIRED_EPOCHS:
                cost[a, b] = float(np.median(d))
    finite = np.where(np.isfinite(cost), cost, 1e9)
    ra, cb = linear_sum_assignment(finite) if cost.size else (np.zeros(0, int), np.zeros(0, int))
    pairs = [(int(left_ids[a]), int(right_ids[b]), float(cost[a, b]))
             for a, b in zip(ra, cb) if np.isfinite(cost[a, b])]
    candidates = [(float(cost[a, b]), int(left_ids[a]), int(right_ids[b]))
                  for a, b in zip(*np.nonzero(np.isfinite(cost)))]
    if pieces:
        pairs += pieces_of_one_person(pairs, candidates, dist_of, gate_px)
    next_id = int(max(left_ids.max(initial=0), 0)) + 1
    right_map: dict[int, int] = {}
    for la, rb, _ in pairs:
        right_map.setdefault(rb, la)
    for rb in right_ids.tolist():
        if rb not in right_map:
            right_map[rb] = next_id
            next_id += 1
    partner = _partner_of_rows(right, pairs, dist_of, gate_px, right_map)
    pid_left = [target_id(i, t) for i, t in zip(left.track_id.tolist(), left.t_s.tolist())]
    pid_right = [single_view_id(p, t, right.camera) for p, t in zip(partner.tolist(), right.t_s.tolist())]
    n_paired = n_gated = n_inconsistent = 0
    over_gate_same_instant = np.zeros(len(right.t_s), bool)
    paired_right = np.zeros(len(right.t_s), bool)
    for la, rb, _ in pairs:
        pl, pr, d = dist_of[(la, rb)]
        for r_l, r_r, dd in zip(pl.tolist(), pr.tolist(), d.tolist()):
            if dd <= gate_px:
                pid_right[r_r] = pid_left[r_l]
                paired_right[r_r] = True
                n_paired += 1
                continue
            if abs(right.t_s[r_r] - left.t_s[r_l]) < SAME_INSTANT_S:  # one position per instant of a track
                over_gate_same_instant[r_r] = True
            if np.isinf(dd):
                n_inconsistent += 1
            else:
                n_gated += 1
    keep_right = ~over_gate_same_instant | paired_right  # another piece's pair may hold the row
    epoch_reasons: dict[str, int] = {}
    for la, rb, _ in pairs:
        for reason, count in reasons_of.get((la, rb), {}).items():
            epoch_reasons[reason] = epoch_reasons.get(reason, 0) + count
    names = (left.camera, right.camera)
    uv_right, t_right = right.uv_px.copy(), right.t_s.copy()
    frame_s = float(np.median(np.diff(np.unique(right.t_s)))) if len(np.unique(right.t_s)) > 1 else 0.0
    for la, rb, _ in pairs:
        pl, pr, d = dist_of[(la, rb)]
        use = d <= gate_px
        uv_right[pr[use]], moved = right_at_times(right, rb, left.t_s[pl[use]], INTERPOLATE_MAX_FRAMES * frame_s)
        t_right[pr[use][moved]] = left.t_s[pl[use][moved]]
    k = keep_right
    obs = Observations(
        names,
        np.concatenate([np.zeros(len(left.t_s), np.int64), np.ones(int(k.sum()), np.int64)]),
        np.concatenate([left.frame, right.frame[k]]),
        np.concatenate([left.t_s, t_right[k]]),
        np.array(pid_left + [p for p, keep in zip(pid_right, k.tolist()) if keep], dtype=str),
        np.full(len(pid_left) + int(k.sum()), "target"),
        np.concatenate([left.uv_px, uv_right[k]]),
        np.concatenate([left.cov_px2, right.cov_px2[k]]),
    )
    epochs_of_pair = {}
    for la, rb, _ in pairs:
        pl, _, d = dist_of[(la, rb)]
        order = np.argsort(left.t_s[pl], kind="stable")
        epochs_of_pair[(la, rb)] = (left.t_s[pl][order], d[order])
    return Association(obs, tuple(pairs), right_map, n_paired, n_gated, tuple(rejected), n_inconsistent,
                       epoch_reasons, epochs_of_pair)


def pieces_of_one_person(pairs: list[tuple[int, int, float]], candidates: list[tuple[float, int, int]],
                         dist_of: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]],
                         gate_px: float) -> list[tuple[int, int, float]]:
    """The candidate pairs that pair the epochs one-to-one matching left unpaired: one person at one instant is
    one track in each camera, but over a sequence their track in one camera may be several in the other (the
    tracker loses and finds them again; the jump and switch tests cut tracks). Whole-track one-to-one matching
    gives a long track one of its pieces' partners only; the rest of that person's epochs are then lost.

    Candidates (median distance, left id, right id; under the gate with ``MIN_PAIRED_EPOCHS`` epochs under it)
    not matched in ``pairs`` are taken in order of their median distance (the matching's own cost); each keeps
    the epochs whose left and right rows no accepted pair has paired under the gate, and is accepted when
    ``MIN_PAIRED_EPOCHS`` of those are under the gate and their median is (the evidence a whole pair needs).
    ``dist_of`` is updated to the accepted pairs' kept epochs. Returns the accepted pairs (left id, right id,
    median distance of the kept epochs, px)."""
    used_left: set[int] = set()
    used_right: set[int] = set()
    for la, rb, _ in pairs:
        pl, pr, d = dist_of[(la, rb)]
        used_left.update(pl[d <= gate_px].tolist())
        used_right.update(pr[d <= gate_px].tolist())
    matched = {(la, rb) for la, rb, _ in pairs}
    extra = []
    for _, la, rb in sorted(candidates):
        if (la, rb) in matched:
            continue
        pl, pr, d = dist_of[(la, rb)]
        free = np.array([a not in used_left and b not in used_right for a, b in zip(pl.tolist(), pr.tolist())],
                        dtype=bool)
        if not free.any():
            continue
        pl, pr, d = pl[free], pr[free], d[free]
        if np.sum(d <= gate_px) < MIN_PAIRED_EPOCHS or not np.median(d) <= gate_px:
            continue
        dist_of[(la, rb)] = (pl, pr, d)
        used_left.update(pl[d <= gate_px].tolist())
        used_right.update(pr[d <= gate_px].tolist())
        extra.append((la, rb, float(np.median(d))))
    return extra


def _partner_of_rows(right: CameraTracks, pairs: list[tuple[int, int, float]],
                     dist_of: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]], gate_px: float,
                     right_map: dict[int, int]) -> np.ndarray:
    """(N,) stereo track id of each right row that no pair holds: its track's partner (``right_map``), or, for a
    track paired with several left pieces (``pieces_of_one_person``), the piece whose paired epochs lie nearest
    in time to the row."""
    out = np.array([right_map[i] for i in right.track_id.tolist()], dtype=np.int64)
    pieces: dict[int, list[tuple[int, np.ndarray]]] = {}
    for la, rb, _ in pairs:
        pl, pr, d = dist_of[(la, rb)]
        pieces.setdefault(rb, []).append((la, right.t_s[pr[d <= gate_px]]))
    for rb, of in pieces.items():
        if len(of) < 2:
            continue
        rows = np.flatnonzero(right.track_id == rb)
        gaps = np.array([[np.min(np.abs(t - right.t_s[r])) for _, t in of] for r in rows])
        out[rows] = np.array([la for la, _ in of])[np.argmin(gaps, axis=1)]
    return out


def right_at_times(right: CameraTracks, track_id: int, t_s: np.ndarray, max_gap_s: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) reference point of ``right``'s track at times ``t_s`` (module docstring: linear between the two
    rows nearest in time, one on each side where there are both) and (N,) whether it was interpolated (False:
    the nearest row's own value, when no two rows lie within ``max_gap_s``)."""
    rows = np.flatnonzero(right.track_id == track_id)
    rows = rows[np.argsort(right.t_s[rows], kind="stable")]
    t, uv = right.t_s[rows], right.uv_px[rows]
    out = uv[_nearest(t, t_s)] if len(t) else np.full((len(t_s), 2), np.nan)
    moved = np.zeros(len(t_s), bool)
    if len(t) < 2:
        return out, moved
    hi = np.clip(np.searchsorted(t, t_s), 1, len(t) - 1)
    lo = hi - 1
    ok = (np.abs(t[lo] - t_s) <= max_gap_s) & (np.abs(t[hi] - t_s) <= max_gap_s) & (t[hi] > t[lo])
    w = np.where(ok, (t_s - t[lo]) / np.where(t[hi] > t[lo], t[hi] - t[lo], 1.0), 0.0)
    out = np.where(ok[:, None], (1 - w)[:, None] * uv[lo] + w[:, None] * uv[hi], out)
    return out, ok


def _one_person(left: CameraTracks, right: CameraTracks, stereo: StereoCalibration, pl: list, pr: list,
                under_gate: np.ndarray, geometry: PersonGeometry, model_sigma_px: float
                ) -> tuple[np.ndarray, float, dict]:
    """One-person test of a candidate pair's epochs under the gate: (N,) ok, consistent fraction, reasons."""
    ok = np.ones(len(pl), bool)
    idx = np.flatnonzero(under_gate)
    if len(idx) == 0:
        return ok, 1.0, {}
    il, ir = np.asarray(pl)[idx], np.asarray(pr)[idx]
    extra = model_sigma_px**2 * np.eye(2)
    boxes = (left.box_xywh_px[il], right.box_xywh_px[ir]) \
        if left.box_xywh_px is not None and right.box_xywh_px is not None else (None, None)
    test = one_person_test(stereo, left.uv_px[il], right.uv_px[ir], left.cov_px2[il] + extra,
                           right.cov_px2[ir] + extra, boxes[0], boxes[1], geometry)
    ok[idx] = test.consistent
    names, counts = np.unique(test.reason[~test.consistent], return_counts=True)
    return ok, float(np.mean(test.consistent)), dict(zip(names.tolist(), counts.tolist()))


def paired_rows(obs: Observations, stereo: StereoCalibration
                ) -> tuple[Observations, Observations, np.ndarray, np.ndarray]:
    """The left and right rows of ``obs`` and the indices (into each) of the epochs both cameras measured."""
    left, right = obs.of_camera(stereo.left.camera.name), obs.of_camera(stereo.right.camera.name)
    index = {pid: k for k, pid in enumerate(right.point_id.tolist())}
    pairs = [(k, index[pid]) for k, pid in enumerate(left.point_id.tolist()) if pid in index]
    il, ir = (np.array(pairs, dtype=np.int64).T if pairs else (np.zeros(0, np.int64), np.zeros(0, np.int64)))
    return left, right, il, ir
