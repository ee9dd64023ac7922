"""tracking.human.multitarget and motion: Kalman + Hungarian life cycle, LK motion confirmation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracking.errors import InputError
from tracking.human.detections import Detections
from tracking.human.motion import NO_MOTION, BlobMotion, MotionSettings, blob_motion
from tracking.human.multitarget import COASTING, CONFIRMED, LOST, MultiTargetSettings, MultiTargetTracker


def _det(points, area=1000.0, sigma=0.3):
    n = len(points)
    if n == 0:
        return Detections.empty()
    c = np.asarray(points, float)
    bbox = np.column_stack([c[:, 0] - 10, c[:, 1] - 30, np.full(n, 20.0), np.full(n, 60.0)])
    return Detections(bbox, c, np.tile([30.0, 0.0, 300.0], (n, 1)), np.full(n, area), np.ones(n),
                      np.tile(np.eye(2) * sigma**2, (n, 1, 1)), np.zeros(n, bool))


def _sized(points, areas, width: float, heights: np.ndarray) -> Detections:
    """Detections at ``points`` with their own areas and box heights (boxes ``width`` wide, centred)."""
    c = np.asarray(points, float)
    n = len(c)
    return Detections(np.column_stack([c[:, 0] - width / 2, c[:, 1] - heights / 2, np.full(n, width), heights]), c,
                      np.tile([30.0, 0.0, 300.0], (n, 1)), np.asarray(areas, float), np.ones(n),
                      np.tile(np.eye(2) * 0.09, (n, 1, 1)), np.zeros(n, bool))


def _flow(v):
    return BlobMotion(np.asarray(v, float), 20, 0.1)


def test_walker_is_confirmed_coasts_and_keeps_identity():
    mt = MultiTargetTracker()
    dt = 0.1
    for k in range(30):
        present = not (15 <= k < 20)  # a 0.5 s occlusion
        p = [(100 + 8 * k, 200.0)] if present else []
        tracks = mt.step(k * dt, _det(p), [_flow((8, 0))] * len(p))
        if k == 4:
            assert tracks[0].state != CONFIRMED  # judged for confirm_min_age_s first
        if k == 11:
            assert tracks[0].state == CONFIRMED and tracks[0].track_id == 1
        if 15 <= k < 20:
            assert tracks[0].state == COASTING
            assert tracks[0].x[0] == pytest.approx(100 + 8 * k, abs=2.0)  # predicted through the gap
    assert [t.track_id for t in mt.tracks] == [1] and mt.tracks[0].state == CONFIRMED
    assert mt.tracks[0].x[2] == pytest.approx(80.0, abs=3.0)  # px/s


def test_oscillating_blob_is_rejected_and_suppressed():
    mt = MultiTargetTracker(MultiTargetSettings(confirm_window_s=1.0))
    for k in range(60):
        u = 300 + 6 * np.sin(2 * np.pi * 0.7 * k * 0.1)
        du = 6 * 2 * np.pi * 0.7 * 0.1 * np.cos(2 * np.pi * 0.7 * k * 0.1)
        tracks = mt.step(k * 0.1, _det([(u, 100.0)]), [_flow((du, 0))])
        assert all(t.state != CONFIRMED for t in tracks)
    assert mt.reject_zones


def test_large_blob_drifting_slowly_one_way_is_not_a_walker():
    """A bush 200 px tall drifting 12 px/s for 2 s (half a slow sway): coherent, but by far less than a walker."""
    mt = MultiTargetTracker()
    for k in range(20):
        det = _det([(300 + 1.2 * k, 200.0)])
        det = Detections(np.array([[270 + 1.2 * k, 100.0, 60.0, 200.0]]), det.centroid_px, det.moments_px2,
                         det.area_px, det.score, det.cov_px2, det.clipped)
        tracks = mt.step(k * 0.1, det, [_flow((1.2, 0))])
        assert all(t.state != CONFIRMED for t in tracks)


def test_flickering_oscillating_blob_that_fades_leaves_a_reject_zone():
    mt = MultiTargetTracker()
    for k in range(8):  # back and forth for 0.8 s, then gone (a flag fluttering in and out of the foreground)
        u = 300 + (6 if k % 2 else -6)
        mt.step(k * 0.1, _det([(u, 100.0)]), [_flow((12 if k % 2 else -12, 0))])
    for k in range(8, 12):
        mt.step(k * 0.1, _det([]), [])
    assert mt.tracks == [] and len(mt.reject_zones) == 1
    mt2 = MultiTargetTracker()
    for k in range(4):  # a walker seen briefly, then hidden: no zone
        mt2.step(k * 0.1, _det([(100 + 8 * k, 100.0)]), [_flow((8, 0))])
    for k in range(4, 8):
        mt2.step(k * 0.1, _det([]), [])
    assert mt2.tracks == [] and mt2.reject_zones == []


def test_lost_track_recovers_identity_then_is_deleted():
    s = MultiTargetSettings(max_coast_s=0.3, lost_keep_s=1.0)
    mt = MultiTargetTracker(s)
    for k in range(11):  # seen until it is confirmed (at 1.0 s, on a frame that measures it)
        mt.step(k * 0.1, _det([(100 + 5 * k, 50.0)]), [_flow((5, 0))])
    assert mt.tracks[0].state == CONFIRMED
    for k in range(11, 15):
        mt.step(k * 0.1, _det([]), [])
    assert mt.tracks[0].state == LOST
    mt.step(1.5, _det([(175.0, 50.0)]), [_flow((5, 0))])
    assert mt.tracks[0].state == CONFIRMED and mt.tracks[0].track_id == 1
    for k in range(16, 40):
        mt.step(k * 0.1, _det([]), [])
    assert mt.tracks == []


def test_person_returning_after_a_loss_restarts_its_motion_and_is_followed():
    """A walker leaves to the right and comes back walking left, first clipped by the image border (imprecise
    centroids): the recovered track must not keep the old velocity, which would carry its prediction away and gate
    out the returning walker's precise detections."""
    s = MultiTargetSettings(max_coast_s=0.3, lost_keep_s=4.0)
    mt = MultiTargetTracker(s)
    for k in range(12):
        mt.step(k * 0.1, _det([(100 + 10 * k, 50.0 - 4 * k)]), [_flow((10, -4))])
    for k in range(12, 30):
        mt.step(k * 0.1, _det([]), [])
    assert mt.tracks[0].state == LOST
    for k in range(30, 42):
        d = _det([(200 - 10 * (k - 30), 90.0)], sigma=30.0 if k < 34 else 0.3)
        tracks = mt.step(k * 0.1, d, [_flow((-10, 0))])
        assert [t.track_id for t in tracks] == [1] and tracks[0].detection_index == 0, k
    assert mt.tracks[0].x[2] == pytest.approx(-100.0, abs=15.0) and abs(mt.tracks[0].x[3]) < 15.0


def test_a_sliver_at_the_border_does_not_recover_a_lost_track():
    s = MultiTargetSettings(max_coast_s=0.3, lost_keep_s=4.0)
    mt = MultiTargetTracker(s)
    for k in range(12):
        mt.step(k * 0.1, _det([(100 + 10 * k, 200.0)], area=1000.0), [_flow((10, 0))])
    for k in range(12, 20):
        mt.step(k * 0.1, _det([]), [])
    assert mt.tracks[0].state == LOST
    sliver = _det([(300.0, 220.0)], area=100.0)
    sliver = Detections(sliver.bbox_xywh_px, sliver.centroid_px, sliver.moments_px2, sliver.area_px, sliver.score,
                        sliver.cov_px2, np.ones(1, bool))
    tracks = mt.step(2.0, sliver, [NO_MOTION])
    assert [t.state for t in tracks if t.track_id == 1] == [LOST]  # the sliver starts a candidate instead


def test_a_piece_of_a_person_entering_at_the_border_is_partial_until_they_are_in_view():
    mt = MultiTargetTracker()
    areas = [100.0, 400.0] + [1000.0] * 12
    for k, a in enumerate(areas):
        d = _det([(10 + 10 * k, 200.0)], area=a)
        d = Detections(d.bbox_xywh_px, d.centroid_px, d.moments_px2, d.area_px, d.score, d.cov_px2,
                       np.array([k < 3]))
        tr = mt.step(k * 0.1, d, [_flow((10, 0))])[0]
    assert tr.state == CONFIRMED and mt.reference_area_px(tr) == pytest.approx(1000.0)
    assert mt.is_partial(tr, 100.0, True)  # the first sliver: its centroid is not the person's
    assert not mt.is_partial(tr, 400.0, True) and not mt.is_partial(tr, 100.0, False)


def test_a_small_blob_outside_a_coasting_persons_box_is_not_a_part_of_them():
    def tall(point, area):
        d = _det([point], area=area)
        bbox = np.array([[point[0] - 30, point[1] - 100, 60.0, 200.0]])
        return Detections(bbox, d.centroid_px, d.moments_px2, d.area_px, d.score, d.cov_px2, d.clipped)

    mt = MultiTargetTracker()
    for k in range(12):
        mt.step(k * 0.1, tall((100 + 8 * k, 300.0), 10000.0), [_flow((8, 0))])
    mt.step(1.2, _det([]), [])
    assert mt.tracks[0].state == COASTING
    # a flag 150 px above the centre: a partial view's large σ would let it in, but no part of the person is there
    tracks = mt.step(1.3, tall((204.0, 150.0), 4000.0), [NO_MOTION])
    assert [t.state for t in tracks if t.track_id == 1] == [COASTING]
    tracks = mt.step(1.4, tall((212.0, 250.0), 4000.0), [NO_MOTION])  # the upper half of the body
    assert [t.state for t in tracks if t.track_id == 1] == [CONFIRMED]


def test_a_blob_much_wider_than_the_persons_stride_is_a_merge_but_a_stride_after_a_stop_is_not():
    def box(u, w, area=6000.0):
        d = _det([(u, 300.0)], area=area)
        bbox = np.array([[u - w / 2, 200.0, w, 200.0]])
        return Detections(bbox, d.centroid_px, d.moments_px2, d.area_px, d.score, d.cov_px2, d.clipped)

    mt = MultiTargetTracker()
    k = 0
    for k in range(12):  # walking: the box width swings with the stride
        mt.step(k * 0.1, box(100 + 10 * k, 60 + 50 * (k % 2)), [_flow((10, 0))])
    for k in range(12, 40):  # standing: a narrow box for a long time
        mt.step(k * 0.1, box(210.0, 40.0), [NO_MOTION])
    tr = mt.step(4.0, box(212.0, 110.0), [_flow((2, 0))])[0]  # the first stride: no merge
    assert tr.state == CONFIRMED and tr.detection_index == 0
    tr = mt.step(4.1, box(215.0, 200.0, area=6500.0), [NO_MOTION])[0]  # beside a sparse bush: wide, little area
    assert tr.state == COASTING and tr.merged


def test_partial_detection_is_weighted_by_the_tracks_full_size_and_gait_scales_with_height():
    mt = MultiTargetTracker()
    for k in range(12):
        mt.step(k * 0.1, _det([(100 + 8 * k, 200.0)]), [_flow((8, 0))])
    tr = mt.tracks[0]
    assert tr.state == CONFIRMED and tr.full_wh_px.tolist() == [20.0, 60.0]
    small = _det([(196.0, 200.0)], area=100.0)  # a tenth of the silhouette, in a box as small as it
    small = Detections(np.array([[175.0, 195.0, 10.0, 10.0]]), small.centroid_px, small.moments_px2, small.area_px,
                       small.score, small.cov_px2, small.clipped)
    cov = mt.measurement_cov(tr, small, 0)
    excess = 0.9 - mt.settings.area_deadband
    assert np.sqrt(cov[1, 1]) == pytest.approx(np.hypot(excess * 60 / 2, 0.3), rel=1e-6)
    assert mt.gait_var_px2(tr) == pytest.approx(max(mt.settings.gait_sigma_px, 0.02 * 60) ** 2)
    tr.full_wh_px = np.array([100.0, 300.0])
    assert mt.gait_var_px2(tr) == pytest.approx((0.02 * 300) ** 2)


def test_two_crossing_targets_keep_identities():
    mt = MultiTargetTracker()
    ids = {}
    for k in range(40):
        a, b = (100 + 10 * k, 200.0), (500 - 10 * k, 205.0)
        close = abs(a[0] - b[0]) < 30
        pts = [((a[0] + b[0]) / 2, 202.0)] if close else [a, b]
        det = _det(pts, area=2500.0 if close else 1000.0)
        tracks = mt.step(k * 0.1, det, [NO_MOTION if close else _flow((10 * (1 - 2 * i), 0))
                                        for i in range(len(pts))])
        for t in tracks:
            if t.track_id > 0 and t.detection_index >= 0 and not close:
                ids.setdefault(t.track_id, set()).add("ab"[t.detection_index])  # pts are ordered (a, b)
    assert len(ids) == 2 and all(len(v) == 1 for v in ids.values())


def test_blob_over_two_predicted_people_is_a_merge_even_when_barely_larger():
    """A camouflaged far walker adds little area when the near one passes in front: the merged blob must still not
    pull the near walker's track (and velocity) towards the pair's common centroid."""
    mt = MultiTargetTracker()
    for k in range(40):
        a, b = (100 + 10 * k, 200.0), (500 - 10 * k, 150.0)
        close = abs(a[0] - b[0]) < 40
        if close:
            pts, areas = [((a[0] + b[0]) / 2, 185.0)], [1050.0]  # barely larger than the near walker alone
        else:
            pts, areas = [a, b], [1000.0, 300.0]
        n = len(pts)
        det = _sized(pts, areas, 60.0, np.where(np.asarray(areas) > 1000.0, 120.0, 60.0))
        tracks = mt.step(k * 0.1, det, [NO_MOTION if close else _flow((10 * (1 - 2 * i), 0)) for i in range(n)])
        if close and all(t.established for t in tracks):
            assert all(t.detection_index < 0 for t in tracks)  # both coast through the merge
    near = [t for t in mt.tracks if t.track_id == 1][0]
    assert near.x[2] == pytest.approx(100.0, abs=15.0) and abs(near.x[3]) < 20.0


def test_bad_steps_raise():
    mt = MultiTargetTracker()
    mt.step(1.0, _det([(1.0, 1.0)]), [NO_MOTION])
    with pytest.raises(InputError, match="backwards"):
        mt.step(0.5, _det([]), [])
    with pytest.raises(InputError, match="BlobMotion"):
        mt.step(2.0, _det([(1.0, 1.0)]), [])
    with pytest.raises(InputError):
        MultiTargetSettings(gate_chi2=-1)


def test_lk_motion_of_a_shifted_texture_with_fb_check():
    rng = np.random.default_rng(3)
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (200, 200)).astype(np.float32), (0, 0), 1.5)
    prev = np.clip(tex, 0, 255).astype(np.uint8)
    M = np.float32([[1, 0, 3.4], [0, 1, -1.7]])
    cur = cv2.warpAffine(prev, M, (200, 200), borderMode=cv2.BORDER_REFLECT)
    mask = np.ones((60, 40), np.uint8)
    mo = blob_motion(prev, cur, mask, 80, 70)
    assert mo.measured and mo.n_points >= 10
    assert np.allclose(mo.flow_px, [3.4, -1.7], atol=0.15)
    flat = np.full((200, 200), 128, np.uint8)
    assert not blob_motion(flat, flat, mask, 80, 70).measured  # no corners: no motion measurement
    with pytest.raises(InputError):
        blob_motion(prev, cur[:100], mask, 0, 0)
    with pytest.raises(InputError):
        MotionSettings(max_corners=0)


def test_a_persons_process_noise_is_continuous_and_scales_with_their_image_size():
    """An established track's prediction over one second has the same covariance at 10 and at 30 frames/s, and a
    person twice as tall in the image (twice as near) gets twice the position σ: walker dynamics in statures."""
    def predicted_P(height_px: float, fps: int) -> np.ndarray:
        mt = MultiTargetTracker()
        det = _det([(100.0, 100.0)])
        det = Detections(np.array([[90.0, 100 - height_px / 2, 0.35 * height_px, height_px]]), det.centroid_px,
                         det.moments_px2, det.area_px, det.score, det.cov_px2, det.clipped)
        mt.step(0.0, det, [_flow((0, 0))])
        tr = mt.tracks[0]
        tr.state, tr.P = CONFIRMED, np.diag([1.0, 1.0, 25.0, 25.0])
        for k in range(1, fps + 1):
            mt._predict(tr, k / fps)
        return tr.P

    p10, p30 = predicted_P(60.0, 10), predicted_P(60.0, 30)
    assert np.allclose(p10, p30, rtol=1e-9)
    q = MultiTargetSettings().speed_change_heights_s * 60.0
    assert p10[2, 2] == pytest.approx(25.0 + q**2)  # velocity variance grows by q² per second
    far, near = predicted_P(60.0, 10), predicted_P(120.0, 10)
    assert (near[0, 0] - 1 - 25) == pytest.approx(4 * (far[0, 0] - 1 - 25))


def test_a_candidate_is_confirmed_only_on_a_frame_that_measures_it():
    """A walker-like candidate that vanishes just before its judging age is over (a bird leaving, a glint) is not
    promoted on frames without a detection: it is dropped after tentative_max_miss misses; seen again in time, it is
    confirmed on that frame."""
    for back in (False, True):
        mt = MultiTargetTracker()
        for k in range(9):  # 0.0-0.8 s: a straight walker-like motion, younger than confirm_min_age_s
            mt.step(k * 0.1, _det([(100 + 8 * k, 200.0)]), [_flow((8, 0))])
        for k in (9, 10):  # gone while it reaches the age: no evidence now, not confirmed
            tracks = mt.step(k * 0.1, _det([]), [])
            assert all(t.state != CONFIRMED for t in tracks)
        p = [(100 + 8 * 11, 200.0)] if back else []
        tracks = mt.step(1.1, _det(p), [_flow((8, 0))] * len(p))
        if back:
            assert [t.state for t in tracks] == [CONFIRMED] and tracks[0].detection_index == 0
        else:
            tracks = mt.step(1.2, _det([]), [])
            assert tracks == [] and all(t.track_id < 0 for t in mt.tracks)


@pytest.mark.parametrize("seed", range(5))
def test_a_larger_person_walking_into_a_tracked_persons_gate_is_born_while_that_person_is_measured(seed):
    """A near person (larger silhouette) enters the gate of a tracked far one while both silhouettes stay separate:
    the tracked person is measured by their own silhouette in every frame, so the larger one is no merge of them and
    becomes a track of its own (randomised geometry and speeds)."""
    rng = np.random.default_rng(seed)
    mt = MultiTargetTracker()
    u0, v0, vu = rng.uniform(150, 250), rng.uniform(150, 250), rng.uniform(-40, 40)
    du = rng.choice([-1, 1]) * rng.uniform(15, 25)  # the near person's horizontal offset from the far one (px)
    dv = rng.uniform(25, 35)  # ... and vertical offset (nearer: lower in the image)
    wu = rng.uniform(60, 100) * rng.choice([-1, 1])  # the near person's speed
    for k in range(60):
        t = k * 0.1
        pts, areas, flows = [(u0 + vu * t, v0)], [600.0], [_flow((vu * 0.1, 0))]
        if k >= 20:
            pts.append((u0 + vu * t + du + wu * (t - 2.0), v0 + dv))
            areas.append(1000.0)
            flows.append(_flow((wu * 0.1, 0)))
        det = _sized(pts, areas, 20.0, np.where(np.asarray(areas) > 700, 70.0, 45.0))
        tracks = mt.step(t, det, flows)
        far = [tr for tr in tracks if tr.track_id == 1]
        if k >= 15:  # confirmed by then, and measured by its own silhouette throughout
            assert far and far[0].detection_index == 0 and not far[0].merged
    near = [tr for tr in mt.tracks if tr.track_id == 2]
    assert near and near[0].state == CONFIRMED and near[0].detection_index == 1


@pytest.mark.parametrize("seed", range(5))
def test_a_still_candidate_is_confirmed_by_appearance_but_not_without_it(seed):
    """A candidate standing still (no motion: the walker test cannot pass) is confirmed once the people detector
    called it a person in min_hits frames, after confirm_min_age_s and not before; without that evidence, or with
    appearance_confirms off, it is rejected at the end of its window."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(100, 500, 2)
    dt = 1.0 / rng.choice([5.0, 10.0, 25.0])
    s = MultiTargetSettings()
    off = MultiTargetSettings(appearance_confirms=False)
    runs = {"person": (True, s), "no evidence": (False, s), "off": (True, off)}
    for name, (flag, settings) in runs.items():
        mt = MultiTargetTracker(settings)
        confirmed_at = None
        for k in range(int(round(s.confirm_window_s / dt)) + 3):
            z = [p + rng.normal(0, 0.2, 2)]
            tracks = mt.step(k * dt, _det(z), [_flow((0.0, 0.0))], [flag])
            if confirmed_at is None and any(t.state == CONFIRMED for t in tracks):
                confirmed_at = k * dt
        if name == "person":
            assert confirmed_at is not None and confirmed_at >= s.confirm_min_age_s - 1e-9
            assert confirmed_at <= s.confirm_min_age_s + dt + 1e-9
        else:
            assert confirmed_at is None and not any(t.state == CONFIRMED for t in mt.tracks)


def _pair_cost(mt: MultiTargetTracker, det: Detections, t_s: float) -> np.ndarray:
    """The association cost pair by pair (module docstring of multitarget), as a reference for the array version."""
    s = mt.settings
    cost = np.full((len(mt.tracks), len(det)), 1e9)
    for i, tr in enumerate(mt.tracks):
        dt_seen = max(t_s - tr.last_seen_t_s, 1e-3)
        for j in range(len(det)):
            if tr.state == LOST and det.clipped[j] and det.area_px[j] < s.reacquire_min_area * tr.full_area_px:
                continue
            S = mt._innovation_cov(tr, mt.measurement_cov(tr, det, j))
            r = det.centroid_px[j] - tr.x[:2]
            if (tr.full_hits >= 5 and det.area_px[j] < tr.full_area_px
                    and np.any(np.abs(r) > 0.5 * tr.full_wh_px + 3 * np.sqrt(np.diag(tr.P[:2, :2])))):
                continue
            d2 = float(r @ np.linalg.solve(S, r))
            if d2 > s.gate_chi2 or np.hypot(*r) > s.max_speed_px_s * dt_seen + 3 * np.sqrt(np.trace(S)):
                continue
            cost[i, j] = d2 + np.log(np.linalg.det(S)) + (0.0 if tr.established else 5.0)
    return cost


@pytest.mark.parametrize("seed", range(10))
def test_the_association_cost_of_all_pairs_at_once_is_the_pairwise_cost(seed):
    """Random tracks (every state, partial and full views, clipped and lost) and detections: the cost matrix formed as
    2 x 2 arrays equals the pair-by-pair cost, gates included."""
    from tracking.human.multitarget import TENTATIVE, Track

    rng = np.random.default_rng(seed)
    mt = MultiTargetTracker()
    t_s = 10.0
    for k in range(int(rng.integers(1, 15))):
        A = rng.normal(0, 1, (4, 4))
        P = A @ A.T * rng.uniform(1, 50) + np.eye(4)
        wh = rng.uniform(10, 40, 2) * np.array([0.4, 1.0])
        mt.tracks.append(Track(key=k, x=np.array([*rng.uniform(0, 300, 2), *rng.normal(0, 20, 2)]), P=P, t_s=t_s,
                               birth_t_s=0.0, state=[TENTATIVE, CONFIRMED, COASTING, LOST][int(rng.integers(4))],
                               full_hits=int(rng.integers(0, 10)), last_seen_t_s=t_s - rng.uniform(0, 3),
                               full_area_px=float(rng.uniform(100, 1500)), full_wh_px=wh))
    n = int(rng.integers(1, 20))
    c = rng.uniform(0, 300, (n, 2))
    wh = rng.uniform(5, 60, (n, 2))
    L = rng.normal(0, 1, (n, 2, 2))
    det = Detections(np.column_stack([c - wh / 2, wh]), c, np.tile([30.0, 0.0, 300.0], (n, 1)),
                     rng.uniform(50, 2000, n), np.ones(n), L @ L.transpose(0, 2, 1) + 0.1 * np.eye(2),
                     rng.random(n) < 0.3)
    got, want = mt._cost_matrix(det, t_s), _pair_cost(mt, det, t_s)
    assert np.array_equal(got >= 1e9, want >= 1e9)
    assert np.allclose(got[want < 1e9], want[want < 1e9], rtol=1e-9, atol=1e-9)
