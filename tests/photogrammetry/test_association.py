"""Stereo association: timestamp pairing, epipolar gating, Hungarian track matching, then an adjustment."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.adjustment import adjust
from photogrammetry.association import (
    CameraTracks,
    associate,
    epipolar_distance_px,
    pair_epochs,
    single_view_id,
    target_id,
)
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig, observe  # noqa: E402


def _tracks(rig, cam, ids, rng, dt_s=0.0, frame_offset=0, sigma=0.5):
    frames, times, tids, uvs = [], [], [], []
    for tr, tid in zip(rig.tracks, ids):
        uv, ok = rig.project(cam, tr.xyz_m)
        frames += (tr.frame[ok] + frame_offset).tolist()
        times += (tr.t_s[ok] + dt_s).tolist()
        tids += [tid] * int(ok.sum())
        uvs.append(uv[ok] + rng.normal(0, sigma, uv[ok].shape))
    uv = np.concatenate(uvs)
    return CameraTracks(cam, frames, times, tids, uv, np.broadcast_to(sigma**2 * np.eye(2), (len(uv), 2, 2)))


def test_pair_epochs_by_time_not_frame():
    a = np.array([0.0, 0.1, 0.2, 0.3])
    b = np.array([0.003, 0.103, 0.25, 0.5])
    i, j = pair_epochs(a, b, 0.02)
    assert i.tolist() == [0, 1] and j.tolist() == [0, 1]
    assert pair_epochs(a, np.array([]), 0.1)[0].size == 0


def test_epipolar_distance_is_small_for_true_matches_only():
    rig = make_rig(n_epochs=50)
    X = rig.tracks[1].xyz_m
    ul, ok_l = rig.project("left", X)
    ur, ok_r = rig.project("right", X)
    ok = ok_l & ok_r
    d_true = epipolar_distance_px(rig.stereo, ul[ok], ur[ok])
    assert np.max(d_true) < 1e-6
    d_wrong = epipolar_distance_px(rig.stereo, ul[ok], ur[ok] + [0.0, 15.0])
    assert np.min(d_wrong) > 5


def test_associate_tracks_with_offsets_and_clutter_then_adjust():
    rig = make_rig(n_epochs=120, seed=4)
    rng = np.random.default_rng(0)
    left = _tracks(rig, "left", (1, 2), rng)
    right = _tracks(rig, "right", (7, 9), rng, dt_s=0.002, frame_offset=5)
    clutter = CameraTracks("right", np.arange(30), rig.tracks[0].t_s[:30] + 0.002, np.full(30, 4),
                           np.column_stack([np.linspace(100, 900, 30), np.full(30, 100.0)]),
                           np.broadcast_to(0.25 * np.eye(2), (30, 2, 2)))
    right = CameraTracks("right", np.concatenate([right.frame, clutter.frame]),
                         np.concatenate([right.t_s, clutter.t_s]), np.concatenate([right.track_id, clutter.track_id]),
                         np.concatenate([right.uv_px, clutter.uv_px]), np.concatenate([right.cov_px2, clutter.cov_px2]))
    assoc = associate(left, right, rig.stereo)
    assert sorted((a, b) for a, b, _ in assoc.pairs) == [(1, 7), (2, 9)]
    assert assoc.right_track_ids[4] == 3  # unmatched right track gets a fresh id
    assert assoc.n_paired_epochs > 80 and assoc.n_gated_epochs < 3
    # the adjustment consumes the association's rows directly
    static = observe(rig, rng).select(observe(rig, rng).kind != "target")
    obs = Observations.concat([assoc.observations, static])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = adjust(obs, rig.calibrations, rig.control_points(rng))
    tr = res.trajectory(2)
    truth = rig.tracks[1]
    err = tr.xyz_m[tr.n_views == 2] - truth.xyz_m[np.isin(truth.frame, tr.frame[tr.n_views == 2])]
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.05  # ≈ 2.5 cm predicted, mostly common-mode (cameras)
    assert target_id(2, 1.25) == "trk2@t=1.250"


def test_associate_bad_input():
    rig = make_rig(n_epochs=10)
    rng = np.random.default_rng(0)
    left = _tracks(rig, "left", (1, 2), rng)
    with pytest.raises(InputError, match="stereo calibration"):
        associate(left, left, rig.stereo)
    with pytest.raises(InputError, match="gate_px"):
        associate(left, _tracks(rig, "right", (1, 2), rng), rig.stereo, gate_px=0)
    with pytest.raises(InputError, match="same frame"):
        CameraTracks("left", [0, 0], [0.0, 0.0], [1, 1], np.zeros((2, 2)), np.broadcast_to(np.eye(2), (2, 2, 2)))


def test_right_measurements_are_taken_at_the_left_exposure_time():
    """A right camera exposing 40 ms late sees a walker 5 cm further along; the association's right rows are
    the right track interpolated to the left times (the projection there), not the late exposures."""
    rig = make_rig(n_epochs=120, seed=2, smooth_turns=True)
    late = 0.04
    rows_l, rows_r = [], []
    for tr in rig.tracks[:1]:  # one walker: every frame of a camera shares one exposure time
        xyz_late = np.column_stack([np.interp(tr.t_s + late, tr.t_s, tr.xyz_m[:, k]) for k in range(3)])
        for cam, pts, dt, out in (("left", tr.xyz_m, 0.0, rows_l), ("right", xyz_late, late, rows_r)):
            uv, ok = rig.project(cam, pts)
            keep = ok & (tr.t_s + late <= tr.t_s[-1])
            out.append((tr.frame[keep], tr.t_s[keep] + dt, np.full(keep.sum(), tr.track_id), uv[keep]))
    cams = []
    for cam, rows in (("left", rows_l), ("right", rows_r)):
        f, t, i, uv = (np.concatenate(c) for c in zip(*rows))
        cams.append(CameraTracks(cam, f, t, i, uv, np.broadcast_to(0.25 * np.eye(2), (len(uv), 2, 2))))
    assoc = associate(cams[0], cams[1], rig.stereo, gate_px=3.0, tolerance_s=0.05)
    obs = assoc.observations
    left, right = obs.of_camera("left"), obs.of_camera("right")
    shared = sorted(set(left.point_id) & set(right.point_id))
    assert len(shared) > 30
    raw_gap, errors = [], []
    for pid in shared:
        tr = next(t for t in rig.tracks if pid.startswith(f"trk{t.track_id}@"))
        t_left = float(left.t_s[left.point_id == pid][0])
        truth = rig.project("right", np.array([[np.interp(t_left, tr.t_s, tr.xyz_m[:, k]) for k in range(3)]]))[0][0]
        errors.append(np.linalg.norm(right.uv_px[right.point_id == pid][0] - truth))
        raw = rig.project("right", np.array([[np.interp(t_left + late, tr.t_s, tr.xyz_m[:, k]) for k in range(3)]]))
        raw_gap.append(np.linalg.norm(raw[0][0] - truth))
    assert np.median(raw_gap) > 3.0  # the late exposure is pixels away
    assert np.percentile(errors, 95) < 0.3  # the interpolated measurement is at the left time


@pytest.mark.parametrize("right_dt_s", [0.0, 0.002])
def test_a_gated_epoch_is_not_triangulated_and_leaves_one_position_per_instant(right_dt_s):
    """A paired epoch over the gate is not triangulated, even when both cameras stamp the same time (genlocked
    cameras, or frame / fps on both: one shared id would triangulate it anyway). Its rows stay one-camera epochs
    of the track, but one instant holds one position: with equal stamps the right row is left out."""
    rig = make_rig(n_epochs=60, seed=4)
    rng = np.random.default_rng(1)
    left = _tracks(rig, "left", (1, 2), rng)
    right = _tracks(rig, "right", (7, 9), rng, dt_s=right_dt_s)
    both = np.flatnonzero((right.track_id == 7) & np.isin(right.frame, left.frame[left.track_id == 1]))
    bad = int(both[len(both) // 2])
    uv = right.uv_px.copy()
    uv[bad] += 25.0  # off the epipolar line: over the gate
    right = CameraTracks("right", right.frame, right.t_s, right.track_id, uv, right.cov_px2)
    assoc = associate(left, right, rig.stereo)
    assert assoc.n_gated_epochs >= 1
    obs = assoc.observations
    t_left = right.t_s[bad] - right_dt_s
    left_row = np.flatnonzero(obs.point_id == target_id(1, t_left))
    assert len(left_row) == 1 and obs.camera[left_row[0]] == 0  # the left row alone under the epoch's id
    kept = single_view_id(1, right.t_s[bad], "right") in obs.point_id
    assert kept == (right_dt_s > 0)  # its own one-camera epoch at its own instant; none at the left's


def test_a_track_pairs_with_every_piece_of_its_person_one_per_instant():
    """One person, one right track, three left tracks: the tracker lost the person once (pieces 1 and 3) and
    a duplicate blob (5) follows them for a while during piece 3. Whole-track one-to-one matching would pair the
    right track with one piece only (the duplicate's median is the lowest) and lose the rest; each instant's
    right row pairs with one left row, and the right track pairs with every piece where it is free."""
    rig = make_rig(n_epochs=100, seed=4)
    rng = np.random.default_rng(2)
    one = _tracks(rig, "left", (1, 2), rng)
    right = _tracks(rig, "right", (7, 9), rng)
    right = right.select(right.track_id == 7)
    person = one.track_id == 1
    frames = one.frame[person]
    seen = np.intersect1d(frames, right.frame)  # the frames both cameras see the person
    split, dup = np.quantile(seen, 0.4), (np.quantile(seen, 0.7), np.quantile(seen, 0.8))
    ids = np.where(frames < split, 1, 3)
    in_dup = (frames >= dup[0]) & (frames <= dup[1])
    uv = one.uv_px[person]
    left = CameraTracks("left", np.concatenate([frames, frames[in_dup]]),
                        np.concatenate([one.t_s[person], one.t_s[person][in_dup]]),
                        np.concatenate([ids, np.full(int(in_dup.sum()), 5)]),
                        np.concatenate([uv, rig.project("left", rig.tracks[0].xyz_m)[0][
                            np.isin(rig.tracks[0].frame, frames[in_dup])] + 0.05]),
                        np.broadcast_to(0.25 * np.eye(2), (len(frames) + int(in_dup.sum()), 2, 2)))
    assoc = associate(left, right, rig.stereo)
    assert {(a, b) for a, b, _ in assoc.pairs} == {(1, 7), (3, 7), (5, 7)}
    obs = assoc.observations
    pid_right = obs.point_id[obs.camera == 1]
    pid_left = set(obs.point_id[obs.camera == 0].tolist())
    assert len(set(pid_right.tolist())) == len(pid_right)  # one left row per right row: one position an instant
    both = np.isin(obs.frame[obs.camera == 1], frames)
    assert all(p in pid_left for p in pid_right[both])  # every epoch both cameras see is paired
    assert {p.split("@")[0] for p in pid_right} == {"trk1", "trk3", "trk5"}
