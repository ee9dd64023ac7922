"""Target observations of N cameras: pairs with a reference camera merged into N-view epochs; one camera alone.

Synthetic truth: the seeded rig of ``_synthetic_rig`` (two cameras 3 m up, 2 m apart, people 6-10 m away) with a
third camera 3 m to the west of the left one, turned towards the walkers.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from photogrammetry.adjustment import adjust
from photogrammetry.adjustment.problem import parse_epochs
from photogrammetry.association import CameraTracks
from photogrammetry.camera import StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.observe.clock_lag import clock_text
from photogrammetry.observe.many_cameras import associate_cameras, network_loops, reached_cameras, single_camera_targets
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.poses import invert

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import _T_cam_world, make_rig, observe, walker_tracks  # noqa: E402


def _three_camera_rig(n_epochs=80, seed=4):
    rig = make_rig(n_epochs=n_epochs, seed=seed)
    left = rig.calibrations["left"]
    third = replace(left, camera=replace(left.camera, name="third"))
    cals = {**rig.calibrations, "third": third}
    poses = {**rig.T_cam_world, "third": _T_cam_world(np.array([-3.5, -1.5, 3.5]), 12.0, 9.0)}
    return replace(rig, calibrations=cals, T_cam_world=poses)


def _stereo(rig, a, b):
    T = rig.T_cam_world[b] @ invert(rig.T_cam_world[a])
    return StereoCalibration(rig.calibrations[a], rig.calibrations[b], T[:3, :3], T[:3, 3], rms_px=0.3)


def _tracks(rig, cam, ids, rng, sigma=0.4, dt_s=0.0, switch_at=None, unbounded=False, frame_times=False):
    """One camera's tracks of the rig's walkers (``unbounded``: also where they are outside the image;
    ``frame_times``: rows stamped frame / 10 fps, every track of the camera alike, instead of the walkers' own
    times; ``switch_at``: the first two ids exchange their people from that frame on)."""
    frames, times, tids, uvs = [], [], [], []
    for tr, tid in zip(rig.tracks, ids):
        uv, ok = rig.project(cam, tr.xyz_m)
        ok = np.all(np.isfinite(uv), axis=1) if unbounded else ok
        frames += tr.frame[ok].tolist()
        times += (tr.t_s[ok] + dt_s).tolist()
        tids += [tid] * int(ok.sum())
        uvs.append(uv[ok] + rng.normal(0, sigma, uv[ok].shape))
    tids, frames = np.array(tids), np.array(frames)
    uv = np.concatenate(uvs)
    if frame_times:
        times = frames / 10.0
    if switch_at is not None:
        a, b = ids
        for f in range(switch_at, int(frames.max()) + 1):
            ra, rb = np.flatnonzero((frames == f) & (tids == a)), np.flatnonzero((frames == f) & (tids == b))
            if len(ra) and len(rb):
                uv[[ra[0], rb[0]]] = uv[[rb[0], ra[0]]]
    return CameraTracks(cam, frames, times, tids, uv, np.broadcast_to(sigma**2 * np.eye(2), (len(uv), 2, 2)))


def test_three_cameras_give_three_view_epochs_and_a_better_adjustment():
    rig = _three_camera_rig()
    rng = np.random.default_rng(0)
    tracks = [_tracks(rig, "left", (1, 2), rng), _tracks(rig, "right", (7, 9), rng),
              _tracks(rig, "third", (4, 5), rng)]
    obs, summary = associate_cameras(tracks, [_stereo(rig, "left", "right"), _stereo(rig, "left", "third")], None)
    assert obs.camera_names == ("left", "right", "third")
    assert set(summary["cameras"]) == {"right", "third"} and summary["reference_camera"] == "left"
    ids, views = np.unique(obs.point_id, return_counts=True)
    seen_by_all = sum(int(np.sum(np.all([rig.project(c, tr.xyz_m)[1] for c in obs.camera_names], axis=0)))
                      for tr in rig.tracks)
    assert seen_by_all > 50 and np.sum(views == 3) >= 0.95 * seen_by_all  # every epoch all three see is 3-view
    for pid in ids[views == 3][:20]:  # one person per epoch: every row's track part is the left track's
        assert len({obs.camera[i] for i in np.flatnonzero(obs.point_id == pid)}) == 3
    static = observe(rig, rng)
    static = static.select(static.kind != "target")
    rows = []  # the third camera's marks of the control points it sees
    for pid, xyz in rig.control_xyz_m.items():
        uv, ok = rig.project("third", xyz[None])
        if ok[0]:
            rows.append(("third", 0, 0.0, pid, "control", *(uv[0] + rng.normal(0, 0.3, 2)), 0.3))
    assert len(rows) >= 6
    static = Observations.concat([Observations.empty(obs.camera_names),
                                  Observations(obs.camera_names, static.camera, static.frame, static.t_s,
                                               static.point_id, static.kind, static.uv_px, static.cov_px2),
                                  Observations.from_rows(obs.camera_names, rows)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = adjust(Observations.concat([obs, static]), rig.calibrations, rig.control_points(rng))
    err3 = []
    for tr, truth in zip(sorted(res.trajectories, key=lambda t: t.track_id), rig.tracks):
        three = tr.n_views == 3
        sel = np.isin(truth.frame, tr.frame[three])
        err3.append(tr.xyz_m[three] - truth.xyz_m[sel])
    err3 = np.concatenate(err3)
    assert len(err3) >= 0.95 * seen_by_all
    assert np.sqrt(np.mean(np.sum(err3[:, :2] ** 2, axis=1))) < 0.03


def test_a_switch_seen_by_one_pair_cuts_the_merged_track():
    rig = _three_camera_rig(n_epochs=100, seed=5)
    rng = np.random.default_rng(1)
    common = {"unbounded": True, "frame_times": True}
    tracks = [_tracks(rig, "left", (1, 2), rng, **common), _tracks(rig, "right", (7, 9), rng, **common),
              _tracks(rig, "third", (4, 5), rng, switch_at=70, **common)]
    obs, summary = associate_cameras(tracks, [_stereo(rig, "left", "right"), _stereo(rig, "left", "third")], None)
    assert summary["cameras"]["third"]["switch_cuts"]  # the (left, third) pair found the exchange
    track = np.array([p.split("@")[0] for p in obs.point_id.tolist()])
    left_rows = obs.camera == 0
    before = set(track[left_rows & (obs.frame < 65)].tolist())
    after = set(track[left_rows & (obs.frame > 75)].tolist())
    assert not before & after  # the merged left tracks are cut at the exchange
    _, views = np.unique(obs.point_id, return_counts=True)
    assert np.sum(views == 3) >= 0.9 * 2 * 100  # and still seen by all three on both sides of it


def test_one_camera_rows_are_one_view_epochs_and_a_non_person_is_dropped():
    rig = make_rig(n_epochs=60, seed=2)
    rng = np.random.default_rng(3)
    tracks = _tracks(rig, "left", (1, 2), rng)
    cam = rig.calibrations["left"].camera
    T_world_cam = invert(rig.T_cam_world["left"])
    geometry = PersonGeometry(T_world_cam, (0.0, 0.0, 0.0))

    def box(xyz_top, xyz_foot):
        top, _ = rig.project("left", xyz_top)
        foot, _ = rig.project("left", xyz_foot)
        h = foot[:, 1] - top[:, 1]
        return np.column_stack([top[:, 0] - 0.2 * h, top[:, 1], 0.4 * h, h])

    boxes = []
    for tr in rig.tracks:  # people 1.75 m tall; track 2 stands in for a 0.4 m high object (a dog, a shadow)
        tall = 1.75 if tr.track_id == 1 else 0.4
        _, ok = rig.project("left", tr.xyz_m)
        foot = tr.xyz_m[ok] * [1, 1, 0]
        boxes.append(box(foot + [0, 0, tall], foot))
    tracks = replace(tracks, box_xywh_px=np.concatenate(boxes))
    obs, summary = single_camera_targets(tracks, geometry, "centroid", cam)
    assert obs.camera_names == ("left",)
    kept = {p.split("@")[0] for p in obs.point_id.tolist()}
    assert kept == {"trk1"}
    assert [r["person"] for r in sorted(summary["lone_tracks"], key=lambda r: r["track"])] == [True, False]
    assert len(np.unique(obs.point_id)) == len(obs)  # every row its own one-camera epoch
    head_obs, head_summary = single_camera_targets(replace(tracks, uv_px=tracks.box_xywh_px[:, :2]
                                                           + tracks.box_xywh_px[:, 2:] * [0.5, 0.0]),
                                                   geometry, "head", cam)
    measured = head_summary["track_heights"]  # the person's head-centre height from this one view, for the prior
    assert set(measured) <= {"1"} and abs(measured["1"][0] - (1.75 - 0.09)) < 0.1 and 0 < measured["1"][1] < 0.12
    top_v = tracks.box_xywh_px[tracks.track_id == 1, 1]
    assert len(head_obs) == len(top_v) and np.all(head_obs.uv_px[:, 1] > top_v + 1)  # centre below the top


def test_where_the_reference_misses_a_person_the_others_see_one_epoch():
    rig = _three_camera_rig(n_epochs=80, seed=6)
    rng = np.random.default_rng(2)
    common = {"unbounded": True, "frame_times": True}
    left = _tracks(rig, "left", (1, 2), rng, **common)
    gap = (left.track_id == 1) & (left.frame >= 30) & (left.frame < 40)  # the left camera loses walker 1 there
    left = left.select(~gap)
    tracks = [left, _tracks(rig, "right", (7, 9), rng, **common), _tracks(rig, "third", (4, 5), rng, **common)]
    obs, _ = associate_cameras(tracks, [_stereo(rig, "left", "right"), _stereo(rig, "left", "third")], None)
    ep = parse_epochs(obs)
    for tr in np.unique(ep.track_id):
        assert np.all(np.diff(np.sort(ep.t_s[ep.track_id == tr])) > 0)  # one position per instant of a track
    in_gap = (ep.frame >= 30) & (ep.frame < 40)
    two = np.isin(ep.point_id, obs.point_id[obs.camera == 1]) & np.isin(ep.point_id, obs.point_id[obs.camera == 2])
    assert np.sum(in_gap & two) >= 9  # walker 1 in the gap: right and third together, no left row


WALKERS = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0)), ((2.0, 7.0, 1.0), (-0.5, 0.9, 0.0))]  # crossing diagonally
PACING_S = 4.0  # the clock walkers turn round every 2 s: a straight walk's constant image velocity measures nothing


def test_every_cameras_clock_offset_from_the_network_of_pairs():
    """Each pair of cameras measures the difference of their offsets; the offsets against the first camera are
    their least-squares solution (right +37 ms, third −61 ms), each from both of its pairs. The walkers pace back
    and forth: only changes of their image velocity measure an offset. Over eight noise draws every offset is
    within 5 ms, and the errors are within their stated σ (RMS of error / σ ≤ 2: measured 0.8 and 1.6, the third
    camera's two pairs sharing its tracks)."""
    rig = _three_camera_rig()
    true = {"right": 0.037, "third": -0.061}
    stereos = [_stereo(rig, "left", "right"), _stereo(rig, "left", "third")]
    z = {name: [] for name in true}
    for seed in range(8):
        rng = np.random.default_rng(seed)
        tracks = [walker_tracks(rig, cam, WALKERS, offset, rng, period_s=PACING_S)
                  for cam, offset in (("left", 0.0), ("right", true["right"]), ("third", true["third"]))]
        _, summary = associate_cameras(tracks, stereos, None, estimate_clock=True)
        for name, offset in true.items():
            clock = summary["clocks"][name]
            assert clock["determined"] and clock["loops"]["closed"], (seed, name, clock)
            assert abs(clock["offset_s"] - offset) < 0.005, (seed, name, clock)
            z[name].append((clock["offset_s"] - offset) / clock["sigma_s"])
        assert summary["clock"] == summary["clocks"]["right"]
    assert all(np.sqrt(np.mean(np.square(v))) <= 2.0 for v in z.values()), z
    _, fixed = associate_cameras(tracks, stereos, None, estimate_clock=[False, False])
    assert fixed["clocks"] == {"right": None, "third": None}


def _pair_design(n_cameras: int, offsets_s: np.ndarray, sigma_s: float, rng, bias_s: dict | None = None):
    """Every pair (i, j) of ``n_cameras`` measuring δ_j − δ_i (δ_0 = 0) with noise σ, plus ``bias_s`` on some."""
    rows, rhs = [], []
    for i in range(n_cameras):
        for j in range(i + 1, n_cameras):
            a = np.zeros(n_cameras - 1)
            if j:
                a[j - 1] = 1.0
            if i:
                a[i - 1] = -1.0
            rows.append(a)
            true = (offsets_s[j - 1] if j else 0.0) - (offsets_s[i - 1] if i else 0.0)
            rhs.append(true + rng.normal(0, sigma_s) + (bias_s or {}).get((i, j), 0.0))
    return np.array(rows), np.array(rhs), np.eye(len(rhs)) * sigma_s**2


def test_the_clock_loops_locate_a_biased_pair_and_leave_it_out():
    """Four cameras, six pairs, redundancy 3: one pair 30 ms off (15 σ) is found and left out; the rest close."""
    rng = np.random.default_rng(2)
    offsets = np.array([0.037, -0.061, 0.012])
    A, b, w = _pair_design(4, offsets, 0.002, rng, {(2, 3): 0.030})
    keep, record = network_loops(A, b, w)
    assert record["closed"] and record["redundancy"] == 2
    assert keep.tolist() == [True, True, True, True, True, False]  # the pair (third, fourth)
    x = np.linalg.lstsq(A[keep], b[keep], rcond=None)[0]
    assert np.all(np.abs(x - offsets) < 0.005)


def test_one_loop_that_does_not_close_blames_no_pair():
    """Three cameras, one loop (redundancy 1): a biased pair fails the test, but every pair of the loop has the
    same standardised residual, so none is left out and the network is not closed."""
    rng = np.random.default_rng(3)
    A, b, w = _pair_design(3, np.array([0.037, -0.061]), 0.002, rng, {(1, 2): 0.030})
    keep, record = network_loops(A, b, w)
    assert keep.all() and not record["closed"] and record["redundancy"] == 1
    consistent = network_loops(*_pair_design(3, np.array([0.037, -0.061]), 0.002, rng))
    assert consistent[1]["closed"] and consistent[0].all()


def test_a_camera_whose_clock_stays_unknown_gives_no_target_rows():
    """The third camera sees a person for eight frames only: its offset is undetermined, so its exposures are
    anywhere in ±0.25 s and its rows would put the walker up to 0.5 m off; they are left out and the summary
    says so. The timed right camera keeps its rows."""
    rig = _three_camera_rig()
    rng = np.random.default_rng(4)
    tracks = [walker_tracks(rig, cam, WALKERS, offset, rng, period_s=PACING_S)
              for cam, offset in (("left", 0.0), ("right", 0.037), ("third", -0.061))]
    tracks[2] = tracks[2].select(np.arange(8))
    stereos = [_stereo(rig, "left", "right"), _stereo(rig, "left", "third")]
    obs, summary = associate_cameras(tracks, stereos, None, estimate_clock=True)
    assert summary["clocks"]["right"]["determined"] and summary["untimed_cameras"] == ["third"]
    assert obs.camera_names == ("left", "right", "third")
    assert not np.any(obs.camera == 2) and np.sum(obs.camera == 1) > 100
    text = clock_text(summary["clocks"]["third"], "third", left_out=True)
    assert text.startswith("ATTENTION") and "left out" in text and "[cameras.third] time_offset_s" in text


def test_a_pair_of_two_other_cameras_alone_gives_them_no_offset():
    """Pairs (first, right) and (third, fourth) only: the third and fourth cameras' difference is measured but
    nothing ties them to the first camera, so neither has an offset (the minimum-norm solution would split the
    difference between them, at half its σ). One pair (first, third) ties both."""
    A = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 1.0]])
    assert reached_cameras(A.T @ A).tolist() == [0]
    tied = np.vstack([A, [0.0, 1.0, 0.0]])
    assert reached_cameras(tied.T @ tied).tolist() == [0, 1, 2]


def test_a_camera_gives_a_person_one_row_per_instant_when_two_of_its_tracks_map_to_them():
    """In the pair (reference, third) two third-camera tracks map to the reference's track 12: one paired at
    t = 1.0 s, the other (a second silhouette the pieces gave the same person) seen alone at that instant. The
    merge gave both the person's merged id, and the adjustment refused the run ("a camera measured the same
    target epoch twice": test-3cam-000-reduced; with the second row kept under its one-camera id the track then
    had two positions at one instant). The paired row is the person, the other is left out. A lone row at 1.1 s,
    where the reference saw the person and the pair did not pair it, is left out too (merging it would pass it by
    the pair's gate); one at 1.15 s, where the reference has no row, joins the person."""
    from photogrammetry.association import CameraTracks
    from photogrammetry.observations import Observations
    from photogrammetry.observe.many_cameras import merge_pairs
    from photogrammetry.observe.targets import PairTargets

    eye = np.tile(np.eye(2), (2, 1, 1))
    ref = CameraTracks("left", np.array([10, 11]), np.array([1.0, 1.1]), np.array([12, 12]),
                       np.array([[100.0, 200.0], [102.0, 200.0]]), eye)
    names = ("left", "third")
    obs = Observations(names, np.array([0, 0, 1, 1, 1, 1]), np.array([10, 11, 10, 10, 11, 12]),
                       np.array([1.0, 1.1, 1.0, 1.0, 1.1, 1.15]),
                       np.array(["trk12@t=1.000", "trk12@t=1.100", "trk12@t=1.000", "trk12@t=1.000~third",
                                 "trk12@t=1.100~third", "trk12@t=1.150~third"]),
                       np.full(6, "target"),
                       np.array([[100.0, 200], [102, 200], [300, 210], [340, 212], [301, 210], [302, 210]]),
                       np.tile(np.eye(2), (6, 1, 1)))
    merged = merge_pairs(names, [PairTargets(obs, {}, ref)])
    third = merged.of_camera("third")
    ids = third.point_id.tolist()
    assert len(ids) == len(set(ids)) == 2  # one row per person and instant
    assert sorted(third.uv_px[:, 0].tolist()) == [300.0, 302.0]  # the paired row and the one at 1.15 s
    person = merged.of_camera("left").point_id.tolist()
    at_115 = ids[int(np.argmax(third.uv_px[:, 0]))]
    assert ids[int(np.argmin(third.uv_px[:, 0]))] == person[0]  # the paired row: the reference's epoch at 1.0 s
    assert at_115.split("@")[0] == person[0].split("@")[0] and at_115 not in person  # the person's, alone
