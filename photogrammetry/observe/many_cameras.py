"""Target observations of any number of cameras: every camera associated with a reference camera.

Two cameras are one pair (``targets.associate_pair``: the two-pass association, one-person tests, identity
cuts, clock offset, head centres, model error). With N ≥ 3 the first camera is the reference and each other
camera j is associated with it as the pair (reference, j), through their relative pose; an epoch of a
reference track then carries every camera that pairs with it at that time, under one point id: an N-view
epoch. Every pair of cameras measures the difference of their clock offsets (``clock_lag``); the offsets
against the reference are solved from all of them (``clock_network``), so every camera's rows are placed on the
reference's clock.

The pairs cut the reference tracks independently (jumps, identity switches); a cut by any pair is a cut of the
person's track, so the merged pieces are the intersection of the pairs' pieces: a reference row's piece is the
tuple of its piece ids in every pair, and each distinct tuple becomes one track id. A row the reference camera
saw is taken from a pair that paired it (its head-centre depth then comes from a triangulation), else from the
first pair. A row of a non-reference camera whose track is matched, at a time the reference did not see the
person, is that person's (identity is transitive): such rows of several cameras at one time are one epoch,
seen by those cameras. Tracks of a non-reference camera that pair with no reference track keep one-camera
epochs under fresh ids; two non-reference cameras are not associated directly (a person the reference never
sees is measured one camera at a time).

One camera has no pair: its tracks are tested for a person's height over the ground plane (``lone_tracks``),
each row is one one-camera epoch (``single_camera_targets``), and each track's head-centre height is measured
in that view (``track_height``) for the adjustment's track height priors.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from scipy.stats import chi2

from photogrammetry.association import CameraTracks, target_id
from photogrammetry.camera import CameraModel, StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.observe.clock_lag import MAX_SIGMA_S
from photogrammetry.observe.control import stereo_from_poses
from photogrammetry.observe.head import head_centre_single_view
from photogrammetry.observe.jumps import cut_jumps
from photogrammetry.observe.lone_tracks import lone_track_records
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.observe.targets import TARGET_POINTS, KnownModelError, associate_pair, jump_height_m
from photogrammetry.observe.timing_error import timing_sigma_s, with_timing_error
from photogrammetry.observe.track_height import measure_track_height
from photogrammetry.poses import invert

_ID = re.compile(r"^trk(-?\d+)@t=([^~]+)(~.*)?$")
LOOP_ALPHA = 0.999  # confidence of the clock network's loop-closure χ² test


def associate_cameras(tracks: list[CameraTracks], stereos: list[StereoCalibration], geometry: PersonGeometry | None,
                      point: str = "centroid", estimate_clock: bool | Sequence[bool] = False,
                      known: Sequence[KnownModelError | None] | None = None) -> tuple[Observations, dict]:
    """Target rows of every camera (camera names in the order of ``tracks``) and the association summary.

    ``tracks``: two or more cameras' (one camera: ``single_camera_targets``). ``stereos[j - 1]``: the relative
    pose of the pair (``tracks[0]``'s camera, ``tracks[j]``'s camera), its left camera the reference.
    ``estimate_clock``: whether each
    non-reference camera's clock offset is estimated (one flag for all, or one per camera j = 1 … N − 1). A camera
    whose offset is estimated but stays undetermined exposes at an unknown time up to ±0.25 s off: its target rows
    would put a walker up to 0.5 m off in every epoch it joins, so they are left out (``untimed_cameras``; it
    still serves ties and control) while another camera is timed; with none timed all are kept, taken as
    synchronised and said so, as for two cameras, the unknown offset in their rows' covariance (``timing_error``:
    each pair's own estimate, as ``associate_pair`` leaves it). A camera timed by the network carries the
    network's σ in its rows. The summary is the first pair's (what the adjust and report
    stages read), with ``cameras``: every non-reference camera's pair summary, ``clocks``: camera name → its clock
    estimate against the reference (None without one), and ``untimed_cameras``. ``known[j - 1]``: pair j's model
    error as a finished run measured it (``targets.KnownModelError``; live mode), else measured here."""
    names = tuple(t.camera for t in tracks)
    if len(tracks) < 2:
        raise ValueError("associate_cameras needs two or more cameras' tracks; one camera: single_camera_targets")
    flags = ([bool(estimate_clock)] * (len(tracks) - 1) if isinstance(estimate_clock, bool)
             else [bool(f) for f in estimate_clock])
    known = list(known) if known is not None else [None] * (len(tracks) - 1)
    results = [associate_pair(tracks[0], other, stereo, geometry, point, flag, k)
               for other, stereo, flag, k in zip(tracks[1:], stereos, flags, known)]
    if len(results) == 1:
        return results[0].observations, results[0].summary
    clocks = {name: r.summary.get("clock") for name, r in zip(names[1:], results)}
    if any(flags):
        network = clock_network(tracks, stereos, geometry, point, flags, clocks)
        redo = [j for j in range(1, len(tracks)) if network.get(names[j], {}).get("determined")]
        for j in redo:  # each camera at its network offset (its σ in its rows), nothing estimated again
            shifted = with_timing_error(replace(tracks[j], t_s=tracks[j].t_s + network[names[j]]["offset_s"]),
                                        timing_sigma_s(network[names[j]], applied=True))
            results[j - 1] = associate_pair(tracks[0], shifted, stereos[j - 1], geometry, point, False)
        clocks = {n: network.get(n, clocks[n]) for n in names[1:]}
    timed = [j for j in range(1, len(tracks)) if not flags[j - 1] or (clocks[names[j]] or {}).get("determined")]
    kept = timed if timed else list(range(1, len(tracks)))  # nothing timed: as synchronised, as for two cameras
    summary = dict(results[0].summary)
    summary["cameras"] = {name: r.summary for name, r in zip(names[1:], results)}
    summary["clocks"] = clocks
    summary["clock"] = clocks[names[1]]
    summary["reference_camera"] = names[0]
    summary["untimed_cameras"] = [names[j] for j in range(1, len(tracks)) if j not in kept]
    merged = merge_pairs((names[0],) + tuple(names[j] for j in kept), [results[j - 1] for j in kept])
    return merged.on_cameras(names), summary


def clock_network(tracks: list[CameraTracks], stereos: list[StereoCalibration], geometry: PersonGeometry | None,
                  point: str, flags: list[bool], reference_clocks: dict) -> dict:
    """Every estimated camera's clock offset against the first camera from all pairs of cameras, with its σ.

    Each pair (i, j) of cameras measures δ_j − δ_i (``clock_lag`` on their own association; the pairs with the
    first camera are ``reference_clocks``, δ_0 = 0), with a σ, where its people move across its epipolar lines.
    One pair can be blind where another sees (a camera far to the side of the reference sees the walk along its
    epipolar lines), so the offsets are the weighted least-squares solution of all determined pair differences,
    σ from its normal matrix (scaled by the a-posteriori variance factor where the loops make it larger than 1);
    the differences must close around the network's loops (``network_loops``: a pair that does not is left out
    where it can be located, else the offsets are undetermined); a camera no chain of determined pairs ties to the
    first camera stays undetermined (``reached_cameras``). A camera whose
    offset is not estimated (``flags`` False: given or switched off) enters as known, δ = 0 on its times.
    Returns camera name → clock record (``ClockOffset.to_dict`` keys, plus ``pairs``: the differences used, and
    ``loops``: the loop test's record with the pairs it left out)."""
    names = [t.camera for t in tracks]
    n = len(tracks)
    T_cam_ref = [np.eye(4)] + [s.T_right_left for s in stereos]
    calib = [stereos[0].left] + [s.right for s in stereos]
    measured = [(0, j, reference_clocks[names[j]]) for j in range(1, n)]
    for i in range(1, n):
        for j in range(i + 1, n):
            if not (flags[i - 1] or flags[j - 1]):
                continue
            pair = stereo_from_poses(calib[i], calib[j], T_cam_ref[i], T_cam_ref[j])
            geo = None
            if geometry is not None and geometry.T_world_left is not None:
                geo = replace(geometry, T_world_left=geometry.T_world_left @ invert(T_cam_ref[i]))
            measured.append((i, j, associate_pair(tracks[i], tracks[j], pair, geo, point, True).summary.get("clock")))
    free = [j for j in range(1, n) if flags[j - 1]]
    col = {j: k for k, j in enumerate(free)}
    rows, rhs, weights, used, pair_names = [], [], [], {j: [] for j in free}, []
    for i, j, clock in measured:
        if not clock or not clock.get("determined") or (i not in col and j not in col):
            continue
        pair_names.append([names[i], names[j]])
        a = np.zeros(len(free))
        if j in col:
            a[col[j]] = 1.0
        if i in col:
            a[col[i]] = -1.0
        rows.append(a)
        rhs.append(clock["offset_s"])
        weights.append(clock["sigma_s"] ** -2)
        for k in (i, j):
            if k in col:
                used[k].append({"cameras": [names[i], names[j]], "offset_s": clock["offset_s"],
                                "sigma_s": clock["sigma_s"]})
    if not rows:
        return {}
    A, b = np.array(rows), np.array(rhs)
    C = pair_covariance([tuple(names.index(c) for c in p) for p in pair_names], np.array(weights) ** -0.5)
    keep, loops = network_loops(A, b, C)
    rejected = [pair_names[i] for i in np.flatnonzero(~keep)]
    x, N, Ninv, _ = _gls(A[keep], b[keep], C[np.ix_(keep, keep)])
    cov = Ninv * max(1.0, loops["variance_factor"])
    sub = reached_cameras(N)
    epochs = int(sum(c["epochs"] for *_, c in measured if c and c.get("determined")))
    out = {}
    for k in sub.tolist():
        j = free[k]
        sigma = float(np.sqrt(max(cov[k, k], 0.0)))
        out[names[j]] = {"offset_s": float(x[k]), "sigma_s": sigma, "epochs": epochs,
                         "residual_sigma_px": float("nan"),
                         "determined": bool(sigma <= MAX_SIGMA_S and loops["closed"]),
                         "constant": True, "pairs": [p for p in used[j] if p["cameras"] not in rejected],
                         "loops": dict(loops, rejected_pairs=rejected)}
    return out


def reached_cameras(N: np.ndarray) -> np.ndarray:
    """Indices of the offsets the network's normal matrix ``N`` determines: those a chain of determined pairs ties
    to the first camera. A pair of two other cameras measures only their difference; where no chain reaches the
    first camera, the two (and their component) float together and have no offset, only a difference: the
    minimum-norm solution would split it between them at a σ of half the pair's. Offset k is estimable when the
    unit vector e_k lies in the row space of N (N⁺ N e_k = e_k)."""
    P = np.linalg.pinv(N) @ N
    return np.flatnonzero(np.all(np.abs(P - np.eye(len(N))) < 1e-8, axis=0))


def pair_covariance(cameras: list[tuple[int, int]], sigma_s: np.ndarray) -> np.ndarray:
    """(m, m) covariance (s²) of m pair differences δ_j − δ_i (``cameras``: (i, j) each, σ each).

    Two pairs with a camera in common are not independent: that camera's tracks (its silhouettes' errors, its
    frame times) enter both. Each pair's variance is taken as shared in equal thirds by its two cameras and by the
    pair itself (its association, its relative pose), so pairs p, q sharing camera c covary by s_p s_q σ_p σ_q / 3
    (s: +1 where c is the pair's j, −1 where its i). The network's loops then close better than independent pairs
    would claim, and an offset measured by two pairs through one camera is not counted twice."""
    m = len(cameras)
    C = np.diag(np.asarray(sigma_s, float) ** 2)
    for p in range(m):
        for q in range(p + 1, m):
            share = sum((1 if c == cameras[p][1] else -1) * (1 if c == cameras[q][1] else -1)
                        for c in set(cameras[p]) & set(cameras[q]))
            C[p, q] = C[q, p] = share * sigma_s[p] * sigma_s[q] / 3.0
    return C


def network_loops(A: np.ndarray, b: np.ndarray, C: np.ndarray, alpha: float = LOOP_ALPHA
                  ) -> tuple[np.ndarray, dict]:
    """The loop-closure test of the clock network's pair differences ``b`` (s, covariance ``C``, design ``A``).

    With more pairs than unknown offsets the differences must close around every loop; their residuals' χ² (vᵀ C⁻¹
    v) over the redundancy r is tested at ``alpha``. A failure with r ≥ 2 locates its pair: the largest
    standardised residual (Baarda's w: (C⁻¹ v)_i over its σ, from the residuals' cofactor C − A N⁻¹ Aᵀ) is left out
    and the test repeated; with r = 1 every pair of the loop has the same standardised residual and none can be
    blamed, so the network is not closed (its offsets are then undetermined). Returns (pairs kept (m,) bool, a
    record: χ², r, the a-posteriori variance factor χ²/r (1 without redundancy; the caller scales the offsets'
    covariance by it when above 1), whether the loops close)."""
    keep = np.ones(len(b), bool)
    while True:
        Ak, bk, Ck = A[keep], b[keep], C[np.ix_(keep, keep)]
        x, N, Ninv, Ci = _gls(Ak, bk, Ck)
        v = bk - Ak @ x
        dof = int(len(bk) - np.linalg.matrix_rank(N))
        q = float(v @ Ci @ v)
        record = {"chi2": q, "redundancy": dof, "variance_factor": q / dof if dof > 0 else 1.0, "closed": True}
        if dof < 1 or q <= chi2.ppf(alpha, dof):
            return keep, record
        if dof < 2:
            return keep, dict(record, closed=False)
        Qw = Ci @ (Ck - Ak @ Ninv @ Ak.T) @ Ci
        standardised = np.abs(Ci @ v) / np.sqrt(np.maximum(np.diag(Qw), 1e-30))
        keep[np.flatnonzero(keep)[int(np.argmax(standardised))]] = False


def _gls(A: np.ndarray, b: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Generalised least squares of ``A x = b`` under covariance ``C``: (x, normal matrix N = Aᵀ C⁻¹ A, its
    pseudo-inverse (the minimum-norm solution where N is singular), C⁻¹)."""
    Ci = np.linalg.inv(C)
    N = A.T @ Ci @ A
    Ninv = np.linalg.pinv(N)
    return Ninv @ (A.T @ Ci @ b), N, Ninv, Ci


def merge_pairs(names: tuple[str, ...], results: list) -> Observations:
    """One table of every camera's target rows from the pairs (reference, j) (module docstring)."""
    piece_of = []  # per pair: (piece id, t to ms) → row key of the reference camera (frame, u, v)
    keys: dict[tuple, list] = {}
    for j, r in enumerate(results):
        lp = r.left_pieces
        mine = {}
        for tid, t, f, uv in zip(lp.track_id.tolist(), lp.t_s.tolist(), lp.frame.tolist(), lp.uv_px.tolist()):
            key = (int(f), float(uv[0]), float(uv[1]))
            mine[(int(tid), f"{t:.3f}")] = key
            keys.setdefault(key, [None] * len(results))[j] = int(tid)
        piece_of.append(mine)
    combos: dict[tuple, int] = {}
    new_of_key = {}
    for key in sorted(keys, key=lambda k: k[0]):
        new_of_key[key] = combos.setdefault(tuple(keys[key]), len(combos))
    fresh = len(combos)
    rows_ref: dict[str, tuple[int, int, bool]] = {}  # new ref id → (pair, row, paired there)
    other: list[tuple[int, int, str]] = []  # (pair, row, new id)
    for j, r in enumerate(results):
        obs = r.observations
        by_piece = _piece_times(piece_of[j], new_of_key)
        unmatched: dict[int, int] = {}
        shared = set(obs.point_id[obs.camera == 1].tolist())
        for i, (cam, pid) in enumerate(zip(obs.camera.tolist(), obs.point_id.tolist())):
            m = _ID.match(pid)
            tid, t_text, suffix = int(m.group(1)), m.group(2), m.group(3) or ""
            if cam == 0:
                new = target_id(new_of_key[piece_of[j][(tid, t_text)]], float(t_text))
                paired = pid in shared
                if new not in rows_ref or (paired and not rows_ref[new][2]):
                    rows_ref[new] = (j, i, paired)
                continue
            if tid in by_piece:  # a row of a matched track: the reference's person at that time
                times, ids = by_piece[tid]
                new_tid = int(ids[np.argmin(np.abs(times - float(t_text)))])
                other.append((j, i, target_id(new_tid, float(t_text)), suffix))
            else:
                if tid not in unmatched:
                    unmatched[tid] = fresh
                    fresh += 1
                other.append((j, i, target_id(unmatched[tid], float(t_text)) + suffix, ""))
    parts = []
    for new, (j, i, _) in rows_ref.items():
        parts.append((results[j].observations, i, 0, new))
    for j, i, new in _one_row_per_instant(other, set(rows_ref)):
        parts.append((results[j].observations, i, j + 1, new))
    return _table(names, parts)


def _one_row_per_instant(rows: list[tuple[int, int, str, str]], reference_ids: set[str]
                         ) -> list[tuple[int, int, str]]:
    """(pair, row, point id) of the non-reference rows, one per camera, person and instant. A row of a matched
    track takes the person's merged id (``rows``: (pair, row, that id, the one-camera suffix its pair gave it,
    "" where the pair paired it)); a trajectory has one position per instant, and a camera sees a person once
    there:
    - a row its pair did not pair, at an instant the reference camera saw the person (``reference_ids``), is left
      out: the pair judged it not the reference's row of that person (merging it would pass it by the gate);
    - where a pair holds two rows of one camera at one id (a second track of the camera that the pieces gave the
      same person, seen beside the paired one), the paired row is the person and the other is left out."""
    taken, keep = set(), set()
    for k in sorted(range(len(rows)), key=lambda k: rows[k][3] != ""):  # paired rows first
        j, _, pid, suffix = rows[k]
        if (j, pid) not in taken and not (suffix and pid in reference_ids):
            taken.add((j, pid))
            keep.add(k)
    return [(rows[k][0], rows[k][1], rows[k][2]) for k in range(len(rows)) if k in keep]


def _piece_times(piece_of: dict, new_of_key: dict) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Piece id of one pair → (times s, merged track ids) of its reference rows."""
    out: dict[int, tuple[list, list]] = {}
    for (tid, t_text), key in piece_of.items():
        times, ids = out.setdefault(tid, ([], []))
        times.append(float(t_text))
        ids.append(new_of_key[key])
    return {k: (np.array(t), np.array(i)) for k, (t, i) in out.items()}


def _table(names: tuple[str, ...], parts: list) -> Observations:
    if not parts:
        return Observations.empty(names)
    cam = np.array([c for _, _, c, _ in parts], dtype=np.int64)
    return Observations(names, cam, np.array([o.frame[i] for o, i, _, _ in parts]),
                        np.array([o.t_s[i] for o, i, _, _ in parts]), np.array([p for *_, p in parts], dtype=str),
                        np.full(len(parts), "target"), np.array([o.uv_px[i] for o, i, _, _ in parts]),
                        np.array([o.cov_px2[i] for o, i, _, _ in parts]))


def single_camera_targets(tracks: CameraTracks, geometry: PersonGeometry | None, point: str = "centroid",
                          camera: CameraModel | None = None) -> tuple[Observations, dict]:
    """One camera's target rows: its tracks cut at their jumps, those whose boxes are no person's height over
    the ground plane dropped (``lone_tracks``), and, for ``point`` "head", the head tops moved to the head
    centre's image at the depth where the ray is at a head centre's height (``head.head_centre_single_view``).
    Needs the ground test (``geometry.T_world_left``: the camera resected on the control marks) for all three;
    without it the rows are kept as measured. ``camera``: the camera's model (required with the ground test)."""
    if point not in TARGET_POINTS:
        raise ValueError(f"point must be one of {TARGET_POINTS}, got {point!r}")
    names = (tracks.camera,)
    summary: dict = {"pairs": [], "paired_epochs": 0, "gated_epochs": 0, "point": point, "head": None,
                     "lone_tracks": [], "switch_cuts": [], "clock": None, "centroid_offset": None,
                     "jumps": {"cuts": [], "glitch_rows": {}}, "model_sigma_px": 0.0, "one_person": None}
    grounded = geometry is not None and geometry.T_world_left is not None and camera is not None
    if grounded:
        tracks, cuts, glitch = cut_jumps(tracks, camera, geometry.T_world_left, geometry.ground_plane,
                                         jump_height_m(point))
        summary["jumps"] = {"cuts": [c.to_dict() for c in cuts], "glitch_rows": {tracks.camera: glitch}}
        if tracks.box_xywh_px is not None:
            summary["lone_tracks"] = lone_track_records(tracks, camera, geometry.T_world_left, geometry)
            gone = [r["track"] for r in summary["lone_tracks"] if not r["person"]]
            tracks = tracks.select(~np.isin(tracks.track_id, gone)) if gone else tracks
        if point == "head" and tracks.box_xywh_px is not None:
            summary["track_heights"], summary["track_height_records"] = measured_heights(tracks, camera, geometry)
    ids = [target_id(t, s) for t, s in zip(tracks.track_id.tolist(), tracks.t_s.tolist())]
    obs = Observations(names, np.zeros(len(ids), np.int64), tracks.frame, tracks.t_s, np.array(ids, dtype=str),
                       np.full(len(ids), "target"), tracks.uv_px, tracks.cov_px2)
    if point == "head" and grounded:
        obs, summary["head"] = head_centre_single_view(obs, camera, geometry)
    return obs, summary


def measured_heights(tracks: CameraTracks, camera: CameraModel, geometry: PersonGeometry) -> tuple[dict, list]:
    """Each track's head-centre height measured in this one view over the ground plane (``track_height``):
    ``{"<track id>": [mean m, σ m]}`` of the priors for the adjustment (the measurement combined with the adult
    population's), and one record per track (the measurement, or why there is none). ``tracks.uv_px`` are the
    head tops."""
    priors, records = {}, []
    for tid in np.unique(tracks.track_id).tolist():
        rows = tracks.track_id == tid
        th = measure_track_height(camera, geometry.T_world_left, geometry.ground_plane, tracks.box_xywh_px[rows],
                                  tracks.uv_px[rows], tracks.frame[rows])
        if th is None:
            records.append({"track": int(tid), "measured": False})
            continue
        priors[str(int(tid))] = list(th.prior_m())
        records.append({"track": int(tid), "measured": True, **th.to_dict()})
    return priors, records
