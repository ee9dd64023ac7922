"""Identity switches inside a matched track pair: cut both tracks where they stop being one person.

The association matches whole tracks, which asserts that left track a and right track b are one person over both
lives. A tracker can switch identity in one camera (two people crossing, a merge that splits the wrong way); from
then on the pair's paired epochs fail the epipolar gate or the one-person tests, and every row of both cameras
becomes a one-camera epoch of the same stereo track: two people described as one, which the motion prior and the
track's height variable force into one path, metres off with centimetre σ.

The evidence is in the paired epochs that fail the second pass's gate (``gate_px``) or the one-person tests. Two
silhouettes of one person also disagree in runs (an arm, a partial occlusion, a passer-by merged for a moment), but
such a disturbance passes: the pair comes back into agreement, and its epochs stay within the first pass's wide
gate (``wide_gate_px``: what that pass stands for as "could be one person"). A switch does neither. A run of
``SWITCH_RUN`` or more consecutive failing paired epochs is taken as a change of person when it reaches the first
or last paired epoch of the pair (it never comes back), or holds ``SWITCH_RUN`` epochs beyond the wide gate or
failing the one-person tests (clearly another person; α ≤ 1e-3 each under "one person"): both tracks are cut at the
middle of the gap between the run and its passing neighbours, and each piece gets a fresh track id. A track whose
partner was cut before (here or at a jump, ``jumps``) is cut at the same time: its rest may be the same person as
another piece of the partner's camera. The pieces are then associated again (``associate``), so a piece pairs with
whichever track in the other camera is the same person, and a piece that pairs with none is tested as a lone track.
A short run stays one pair: its epochs are already one-camera epochs of the right track.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from photogrammetry.association import MIN_PAIRED_EPOCHS, Association, CameraTracks

SWITCH_RUN = MIN_PAIRED_EPOCHS  # consecutive clear failures that cut a pair: the evidence a pair needs


@dataclass(frozen=True)
class Cut:
    """Track (piece) ``track`` of ``camera`` cut at ``t_s`` (s, common clock): its rows at or after it became
    ``new_track``."""

    camera: str
    track: int
    t_s: float
    new_track: int

    def to_dict(self) -> dict:
        return {"camera": self.camera, "track": self.track, "t_s": round(self.t_s, 4), "new_track": self.new_track}


def switch_runs(t_s: np.ndarray, distance_px: np.ndarray, gate_px: float, wide_gate_px: float,
                run: int = SWITCH_RUN) -> list[tuple[float | None, float | None, float]]:
    """The switches of one pair from its paired epochs' sorted left times and epipolar distances (px, inf: the
    one-person tests failed): per run of switch (module docstring), the cut times (s) before and after it (the
    midpoints to the epoch before and after; None at the pair's first / last epoch) and its first epoch's time."""
    t = np.asarray(t_s, dtype=float)
    d = np.asarray(distance_px, dtype=float)
    ok = d <= gate_px
    runs: list[tuple[float | None, float | None, float]] = []
    k = 0
    while k < len(ok):
        if ok[k]:
            k += 1
            continue
        end = k
        while end < len(ok) and not ok[end]:
            end += 1
        clear = int(np.sum(d[k:end] > wide_gate_px))
        if end - k >= run and (k == 0 or end == len(ok) or clear >= run):
            runs.append((0.5 * (t[k - 1] + t[k]) if k > 0 else None,
                         0.5 * (t[end - 1] + t[end]) if end < len(ok) else None, float(t[k])))
        k = end
    return runs


def cut_tracks(tracks: CameraTracks, cuts_of: dict[int, list[float]]) -> tuple[CameraTracks, list[Cut]]:
    """``tracks`` with each listed track cut at its times: the rows from each cut on get a fresh id (above
    every id of the camera)."""
    ids = tracks.track_id.copy()
    next_id = int(tracks.track_id.max(initial=0)) + 1
    done: list[Cut] = []
    for tid, times in sorted(cuts_of.items()):
        rows = tracks.track_id == tid
        piece = int(tid)
        for t in sorted(set(times)):
            after = rows & (tracks.t_s >= t)
            if not after.any() or after.sum() == rows.sum():
                continue
            ids[after] = next_id
            done.append(Cut(tracks.camera, piece, float(t), next_id))
            rows, piece = after, next_id
            next_id += 1
    return replace(tracks, track_id=ids), done


def cut_bounds(cuts: list[Cut], camera: str) -> dict[int, list[float]]:
    """Piece id → the times (s) where earlier ``cuts`` of ``camera`` start or end it."""
    out: dict[int, list[float]] = {}
    for c in cuts:
        if c.camera == camera:
            out.setdefault(c.track, []).append(c.t_s)
            out.setdefault(c.new_track, []).append(c.t_s)
    return out


def split_switched_pairs(assoc: Association, left: CameraTracks, right: CameraTracks, gate_px: float,
                         wide_gate_px: float, earlier: list[Cut] = (), run: int = SWITCH_RUN
                         ) -> tuple[CameraTracks, CameraTracks, list[Cut], set[tuple[int, int]]]:
    """Both cameras' tracks cut at the switches of ``assoc``'s matched pairs (``switch_runs``; ``gate_px`` the
    association's gate), and each matched track where its partner was cut before (``earlier``: a piece that
    begins or ends inside its partner's life, its partner's rest may be another piece's). Returns the tracks,
    the cuts made and the (left piece, right piece) pairs that hold a switch's failing run: the evidence says
    they are two people, so they must not be paired again. No cut: the inputs, an empty list and set."""
    left_cuts: dict[int, list[float]] = {}
    right_cuts: dict[int, list[float]] = {}
    firsts: dict[tuple[int, int], list[float]] = {}
    bounds_left, bounds_right = cut_bounds(list(earlier), left.camera), cut_bounds(list(earlier), right.camera)
    for (la, rb), (t, d) in (assoc.pair_epochs or {}).items():
        runs = switch_runs(t, d, gate_px, wide_gate_px, run)
        times = [c for before, after, _ in runs for c in (before, after) if c is not None]
        times += bounds_left.get(la, []) + bounds_right.get(rb, [])
        if times:  # a track paired with several pieces (``association.pieces_of_one_person``) gets every one's
            left_cuts.setdefault(la, []).extend(times)
            right_cuts.setdefault(rb, []).extend(times)
        if runs:
            firsts[(la, rb)] = [first for _, _, first in runs]
    if not left_cuts:
        return left, right, [], set()
    cut_left, cl = cut_tracks(left, left_cuts)
    cut_right, cr = cut_tracks(right, right_cuts)
    apart = {(_piece_at(left, cut_left, la, tf), _piece_at(right, cut_right, rb, tf))
             for (la, rb), times in firsts.items() for tf in times}
    return cut_left, cut_right, cl + cr, apart


def _piece_at(before: CameraTracks, after: CameraTracks, track: int, t_s: float) -> int:
    """The id, after cutting, of ``track``'s row nearest in time to ``t_s`` (cutting keeps the rows' order)."""
    rows = np.flatnonzero(before.track_id == track)
    return int(after.track_id[rows[np.argmin(np.abs(before.t_s[rows] - t_s))]])
