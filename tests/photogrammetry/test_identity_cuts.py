"""Identity cuts before the adjustment: switches inside a matched pair, jumps inside one camera's track.

Synthetic truth: the seeded rig of ``_synthetic_rig`` (two cameras 3 m up, 2 m apart, people 6-10 m away).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.association import CameraTracks, associate
from photogrammetry.observe.jumps import WALKER_MAX_SPEED_M_S, ground_points, jump_cuts_and_outliers
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.observe.switches import cut_tracks, switch_runs
from photogrammetry.observe.targets import associate_targets
from photogrammetry.poses import invert

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig  # noqa: E402

GATE, WIDE = 3.0, 20.0


def switch_times(t, d, gate, wide):
    """The cut times of ``switch_runs``, in time order."""
    return [c for before, after, _ in switch_runs(t, d, gate, wide) for c in (before, after) if c is not None]


def test_a_failing_run_that_never_comes_back_is_a_switch_and_a_passing_disturbance_is_not():
    t = np.arange(12) * 0.2
    ok = np.zeros(12)
    tail = ok.copy()
    tail[8:] = [5, 7, 9, 12]  # over the tight gate to the end: the pair never agrees again
    assert switch_times(t, tail, GATE, WIDE) == [pytest.approx(1.5)]
    passing = ok.copy()
    passing[3:8] = [6, 7, 5, 8, 4]  # a disturbance within the wide gate that passes
    assert switch_times(t, passing, GATE, WIDE) == []
    clear = ok.copy()
    clear[3:7] = [40, np.inf, 35, 60]  # clearly another person (or failing the one-person tests), then back
    assert switch_times(t, clear, GATE, WIDE) == [pytest.approx(0.5), pytest.approx(1.3)]
    short = ok.copy()
    short[10:] = [50, 50]  # two epochs: not enough to call it
    assert switch_times(t, short, GATE, WIDE) == []
    head = ok.copy()
    head[:3] = [9, 9, 9]  # a pair that starts on someone else
    assert switch_times(t, head, GATE, WIDE) == [pytest.approx(0.5)]
    first = [f for _, _, f in switch_runs(t, clear, GATE, WIDE)]
    assert first == [pytest.approx(t[3])]  # the run's first epoch: where its pieces are told apart


def test_cut_tracks_gives_each_piece_a_fresh_id_and_keeps_the_rows():
    n = 10
    tracks = CameraTracks("left", np.r_[np.arange(n), np.arange(n)], np.r_[np.arange(n), np.arange(n)] * 0.1,
                          np.r_[np.full(n, 3), np.full(n, 7)], np.zeros((2 * n, 2)), np.tile(np.eye(2), (2 * n, 1, 1)))
    cut, done = cut_tracks(tracks, {3: [0.35, 0.75]})
    assert [c.new_track for c in done] == [8, 9]
    assert cut.track_id[:n].tolist() == [3] * 4 + [8] * 4 + [9] * 2
    assert cut.track_id[n:].tolist() == [7] * n


def test_ground_points_invert_the_projection_at_the_given_height():
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-3, 3, 30), rng.uniform(5, 11, 30), np.full(30, 1.7)])
    for cam in ("left", "right"):
        uv, ok = rig.project(cam, P)
        G = ground_points(rig.calibrations[cam].camera, invert(rig.T_cam_world[cam]), (0.0, 0.0, 0.0), uv[ok], 1.7)
        assert np.max(np.abs(G - P[ok, :2])) < 1e-6


def _walker_on_ground(rng, n=40, dt=0.2, speed=1.4, noise_m=0.02):
    t = np.arange(n) * dt
    xy = np.column_stack([speed * t, np.zeros(n)]) + rng.normal(0, noise_m, (n, 2))
    cov = np.broadcast_to(noise_m**2 * np.eye(2), (n, 2, 2))
    return t, xy, cov


@pytest.mark.parametrize("seed", range(5))
def test_a_walker_is_never_cut_a_glitch_is_dropped_and_a_jump_that_stays_is_cut(seed):
    rng = np.random.default_rng(seed)
    t, xy, cov = _walker_on_ground(rng)
    cuts, outlier = jump_cuts_and_outliers(t, xy, cov)
    assert cuts == [] and not outlier.any()
    glitch = xy.copy()
    glitch[17] += [0.0, 1.5]  # one row on a passer-by's head, 1.5 m away
    cuts, outlier = jump_cuts_and_outliers(t, glitch, cov)
    assert cuts == [] and np.flatnonzero(outlier).tolist() == [17]
    switched = xy.copy()
    switched[25:] += [0.0, 2.0]  # the track carried over to someone 2 m away
    cuts, outlier = jump_cuts_and_outliers(t, switched, cov)
    assert cuts == [pytest.approx(0.5 * (t[24] + t[25]))] and not outlier.any()
    fast = np.column_stack([2.0 * WALKER_MAX_SPEED_M_S * t, np.zeros(len(t))])
    assert len(jump_cuts_and_outliers(t, fast, cov)[0]) > 0  # faster than a walker: pieces


BODY_M = 1.8


def _rows(rig, cam, centres, rng, sigma=0.5):
    uv, ok = rig.project(cam, centres)
    top, _ = rig.project(cam, centres + [0, 0, BODY_M - 1.0])
    foot, _ = rig.project(cam, centres - [0, 0, 1.0])
    h = foot[:, 1] - top[:, 1]
    box = np.column_stack([uv[:, 0] - 0.14 * h, top[:, 1], 0.28 * h, h])
    assert ok.all()
    return uv + rng.normal(0, sigma, uv.shape), box


def _tracks(rig, cam, pieces, t, rng):
    """CameraTracks from (track id, (N, 3) body centres, (N,) frame mask) pieces."""
    out = {k: [] for k in ("frame", "t", "id", "uv", "box")}
    for tid, centres, mask in pieces:
        uv, box = _rows(rig, cam, centres[mask], rng)
        out["frame"].append(np.flatnonzero(mask))
        out["t"].append(t[mask])
        out["id"].append(np.full(mask.sum(), tid))
        out["uv"].append(uv)
        out["box"].append(box)
    uv = np.concatenate(out["uv"])
    return CameraTracks(cam, np.concatenate(out["frame"]), np.concatenate(out["t"]), np.concatenate(out["id"]), uv,
                        np.broadcast_to(0.25 * np.eye(2), (len(uv), 2, 2)), np.concatenate(out["box"]))


@pytest.mark.parametrize("with_ground", [True, False])
def test_a_right_tracker_that_swaps_two_people_gives_pieces_that_pair_with_their_own_person(with_ground):
    """Two walkers 3 m apart in depth; the right camera's tracker swaps their identities 60 % of the way (a
    pair is matched on its median). Without the cuts the whole-track association pairs one person's left track
    with the other's right rows after the swap; with them every two-view epoch is one person (the cut found by
    the jump test with a ground, by the switch test without)."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(5)
    n = 40
    t = np.arange(n) * 0.2
    a = np.column_stack([-1.2 + 0.3 * t, np.full(n, 9.0), np.full(n, 1.0)])
    b = np.column_stack([1.2 - 0.3 * t, np.full(n, 6.0), np.full(n, 1.0)])
    every, first, second = np.ones(n, bool), t < 4.7, t >= 4.7  # most of each track right
    left = _tracks(rig, "left", [(1, a, every), (2, b, every)], t, rng)
    right = _tracks(rig, "right", [(5, a, first), (5, b, second), (6, b, first), (6, a, second)], t, rng)
    geometry = PersonGeometry(invert(rig.T_cam_world["left"]), (0.0, 0.0, 0.0)) if with_ground else None
    obs, summary = associate_targets(left, right, rig.stereo, geometry)
    left_obs, right_obs = obs.of_camera("left"), obs.of_camera("right")
    left_person = {pid: ("a" if np.min(np.abs(uv - rig.project("left", a)[0]).sum(1)) < 5 else "b")
                   for pid, uv in zip(left_obs.point_id.tolist(), left_obs.uv_px)}
    right_person = {pid: ("a" if np.min(np.abs(uv - rig.project("right", a)[0]).sum(1)) < 5 else "b")
                    for pid, uv in zip(right_obs.point_id.tolist(), right_obs.uv_px)}
    both = sorted(set(left_person) & set(right_person))
    assert len(both) > 0.6 * 2 * n  # most epochs still seen in both views
    assert all(left_person[p] == right_person[p] for p in both)
    cuts = summary["switch_cuts"] + (summary["jumps"]["cuts"] if with_ground else [])
    assert cuts, "the swap must be found"


def test_pieces_known_to_be_two_people_are_never_paired():
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(6)
    n = 30
    t = np.arange(n) * 0.2
    a = np.column_stack([-1.2 + 0.3 * t, np.full(n, 9.0), np.full(n, 1.0)])
    every = np.ones(n, bool)
    left = _tracks(rig, "left", [(1, a, every)], t, rng)
    right = _tracks(rig, "right", [(5, a, every)], t, rng)
    assert [(la, rb) for la, rb, _ in associate(left, right, rig.stereo).pairs] == [(1, 5)]
    assert associate(left, right, rig.stereo, apart=frozenset({(1, 5)})).pairs == ()
