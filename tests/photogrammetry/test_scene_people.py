"""The scene's people without rendering: itineraries from PersonSpec (today's shuttle reproduced, polylines,
stops, start_s, once/shuttle, corner headings), the gait's stride law, and the body from Look (height,
build, bags, antenna) with its reference points."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.scene.body import STRIDE_M, Appearance, Walker, shuttle, stride_length, walker_from_spec
from photogrammetry.scene.paths import CORNER_S, itinerary_from_spec
from photogrammetry.scene.spec import Look, PersonSpec


def _legacy_state(legs, t: float):
    """Today's (pre-ensemble) itinerary walk over shuttle legs: the oracle the new tables must match."""
    t = max(float(t), 0.0)
    walked = t0 = 0.0

    def heading_of(i):
        leg = legs[min(max(i, 0), len(legs) - 1)]
        d = np.asarray(leg.end_xy, float) - np.asarray(leg.start_xy, float)
        return 0.0 if np.linalg.norm(d) == 0 else float(np.arctan2(d[1], d[0]))

    for i, leg in enumerate(legs):
        t1 = t0 + leg.duration_s
        p, q = np.asarray(leg.start_xy, float), np.asarray(leg.end_xy, float)
        if t <= t1 or i == len(legs) - 1:
            tau = min(t - t0, leg.duration_s)
            if leg.speed_mps > 0:
                d = q - p
                ramp = min(1.0, tau / 0.4, (leg.duration_s - tau) / 0.4)
                return p + tau / leg.duration_s * d, float(np.arctan2(d[1], d[0])), walked + tau * leg.speed_mps, \
                    float(np.clip(ramp, 0.0, 1.0)) ** 0.5
            h0 = heading_of(i - 1) if i > 0 else heading_of(i + 1)
            h1 = heading_of(i + 1) if i + 1 < len(legs) else h0
            s = tau / leg.duration_s if leg.duration_s > 0 else 1.0
            return p, h0 + s * s * (3 - 2 * s) * ((h1 - h0 + np.pi) % (2 * np.pi) - np.pi), walked, 0.0
        walked += leg.speed_mps * leg.duration_s
        t0 = t1


def _wrapped(a) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("start, end, speed, stop_at, stop_s", [
    ((-4.5, 10.0), (4.5, 10.0), 1.2, 0.5, 5.0),   # paper-stop-and-go
    ((4.5, 11.5), (-4.5, 11.5), 1.05, None, 0.0),  # two-people, second walker
    ((-4.5, 6.0), (4.5, 6.0), 1.2, None, 0.0),
    ((-3.0, 7.0), (2.0, 12.0), 1.6, 0.3, 1.5),     # diagonal
])
def test_two_vertex_shuttle_reproduces_todays_motion(start, end, speed, stop_at, stop_s):
    seconds = 20.0
    legs = shuttle(start, end, speed, 1.0, seconds + 1.0, stop_at, stop_s)
    length = float(np.hypot(end[0] - start[0], end[1] - start[1]))
    stops = () if stop_at is None else ((stop_at * length, stop_s),)
    walker = walker_from_spec(PersonSpec((start, end), speed_mps=speed, stops=stops), 1, seconds)
    for t in np.arange(-0.5, seconds, 0.01):
        xy, heading, walked, gait = _legacy_state(legs, t)
        m = walker.itinerary.state(t)
        assert np.abs(m.xy - xy).max() < 1e-9
        assert abs(_wrapped(m.heading - heading)) < 1e-9
        assert abs(m.walked_m - walked) < 1e-9 and abs(m.gait - gait) < 1e-9


def test_spec_walker_poses_like_the_preset_walker():
    """Same legs through the old constructor and through the spec: the same capsules and points."""
    legs = shuttle((-4.5, 10.0), (4.5, 10.0), 1.2, 1.0, 11.0, 0.5, 5.0)
    old = Walker(3, legs, Appearance(), 0.7)
    new = walker_from_spec(PersonSpec(((-4.5, 10.0), (4.5, 10.0)), stops=((4.5, 5.0),), phase0=0.7, antenna=True),
                           3, 10.0)
    for t in (0.0, 1.3, 4.2, 6.0, 9.1):
        (c0, r0), (c1, r1) = old.pose(t), new.pose(t)
        np.testing.assert_allclose(c0.a, c1.a, atol=1e-9)
        np.testing.assert_allclose(c0.b, c1.b, atol=1e-9)
        for k in r0:
            np.testing.assert_allclose(r0[k], r1[k], atol=1e-9)


def _arc(n: int = 200, radius: float = 5.0) -> tuple[tuple[float, float], ...]:
    a = np.linspace(-0.9, 0.9, n)
    return tuple((float(radius * np.sin(x)), float(12.0 - radius * np.cos(x))) for x in a)


def _distance_to_polyline(xy: np.ndarray, pts: np.ndarray) -> float:
    p, q = pts[:-1], pts[1:]
    d = q - p
    u = np.clip(((xy - p) * d).sum(1) / (d * d).sum(1), 0, 1)
    return float(np.hypot(*(p + u[:, None] * d - xy).T).min())


def test_curved_path_positions_on_the_polyline_at_the_speed():
    pts = _arc()
    spec = PersonSpec(pts, speed_mps=1.4, mode="once")
    it = itinerary_from_spec(spec, 10.0)
    times = np.arange(0.0, 6.0, 0.05)
    xy = np.array([it.state(t).xy for t in times])
    for p in xy:
        assert _distance_to_polyline(p, np.asarray(pts)) < 1e-9
    chord = np.hypot(*np.diff(xy, axis=0).T)
    np.testing.assert_allclose(chord, 1.4 * 0.05, rtol=2e-3)
    heading = np.array([it.state(t).heading for t in times])
    turn_rate = np.abs(_wrapped(np.diff(heading))) / 0.05
    np.testing.assert_allclose(turn_rate[5:-5], 1.4 / 5.0, rtol=0.05)  # v / R on the arc


def test_stops_hold_position_for_their_duration():
    spec = PersonSpec(((0.0, 8.0), (3.0, 8.0), (3.0, 12.0)), speed_mps=1.0, mode="once", stops=((2.0, 3.0), (4.0, 1.5)))
    it = itinerary_from_spec(spec, 20.0)
    for t in np.arange(2.0, 5.0, 0.1):
        m = it.state(t)
        np.testing.assert_allclose(m.xy, (2.0, 8.0), atol=1e-12)
        assert m.gait == 0.0
    for t in np.arange(7.0, 8.5, 0.1):  # second stop (4 m along, past the corner) from 5 + 2 s to 8.5 s
        np.testing.assert_allclose(it.state(t).xy, (3.0, 9.0), atol=1e-12)
    np.testing.assert_allclose(it.state(1.0).xy, (1.0, 8.0), atol=1e-12)
    np.testing.assert_allclose(it.state(5.5).xy, (2.5, 8.0), atol=1e-12)
    np.testing.assert_allclose(it.state(9.5).xy, (3.0, 10.0), atol=1e-12)


def test_start_s_stands_at_the_first_vertex_then_walks():
    spec = PersonSpec(((1.0, 9.0), (5.0, 9.0)), speed_mps=2.0, mode="once", start_s=3.0)
    it = itinerary_from_spec(spec, 10.0)
    for t in (0.0, 1.5, 3.0):
        m = it.state(t)
        np.testing.assert_allclose(m.xy, (1.0, 9.0))
        assert m.gait == 0.0 and m.heading == 0.0
    np.testing.assert_allclose(it.state(4.0).xy, (3.0, 9.0), atol=1e-12)


def test_once_ends_standing_at_the_last_vertex():
    spec = PersonSpec(((0.0, 9.0), (2.0, 9.0), (2.0, 11.0)), speed_mps=1.0, mode="once")
    walker = walker_from_spec(spec, 1, 30.0)
    end = walker.itinerary.state(4.0)
    for t in (4.0, 10.0, 100.0):
        m = walker.itinerary.state(t)
        np.testing.assert_allclose(m.xy, (2.0, 11.0), atol=1e-12)
        assert m.gait == 0.0 and m.heading == pytest.approx(np.pi / 2) and m.walked_m == end.walked_m
    np.testing.assert_allclose(walker.pose(10.0)[0].a, walker.pose(50.0)[0].a)


def test_shuttle_turns_on_the_spot_and_walks_back():
    spec = PersonSpec(((0.0, 9.0), (3.0, 9.0)), speed_mps=1.5, mode="shuttle", turn_s=2.0)
    it = itinerary_from_spec(spec, 20.0)
    turn = [it.state(t) for t in (2.0, 3.0, 4.0)]
    for m in turn:
        np.testing.assert_allclose(m.xy, (3.0, 9.0), atol=1e-12)
    assert abs(_wrapped(turn[1].heading + np.pi / 2)) < 1e-9  # half way round, clockwise
    np.testing.assert_allclose(it.state(5.0).xy, (1.5, 9.0), atol=1e-12)
    assert abs(_wrapped(it.state(5.0).heading - np.pi)) < 1e-9
    np.testing.assert_allclose(it.state(19.5).xy, it.state(19.5 - 8.0).xy, atol=1e-9)  # period 2 × (2 + 2) s


def test_sharp_corner_turns_the_heading_smoothly():
    spec = PersonSpec(((0.0, 8.0), (4.0, 8.0), (4.0, 12.0)), speed_mps=1.0, mode="once")
    it = itinerary_from_spec(spec, 10.0)
    dt = 0.005
    times = np.arange(1.0, 7.0, dt)
    heading = np.array([it.state(t).heading for t in times])
    step = np.abs(_wrapped(np.diff(heading)))
    assert step.max() <= (np.pi / 2) / CORNER_S * dt * 1.01
    assert it.state(4.0 - CORNER_S / 2 - 0.01).heading == 0.0
    assert it.state(4.0 + CORNER_S / 2 + 0.01).heading == pytest.approx(np.pi / 2, abs=1e-12)
    assert it.state(4.0).heading == pytest.approx(np.pi / 4)
    np.testing.assert_allclose(it.state(4.0).xy, (4.0, 8.0), atol=1e-12)  # the feet still take the corner


def test_stride_law():
    assert stride_length(1.75, 1.2) == STRIDE_M
    assert stride_length(1.5, 1.2) == pytest.approx(STRIDE_M * 1.5 / 1.75)
    for speed in (0.5, 1.4, 2.0):
        stride = stride_length(1.75, speed)
        steps_per_min = 2 * 60 * speed / stride
        assert 60 < steps_per_min < 145
    assert 0.40 < stride_length(1.75, 1.4) / 2 / 1.75 < 0.45  # step ≈ 0.4–0.45 × height at a normal speed
    walker = walker_from_spec(PersonSpec(((0.0, 9.0), (20.0, 9.0)), speed_mps=2.0, look=Look(height_m=1.9)), 1, 5.0)
    assert walker.stride_m == stride_length(1.9, 2.0)


def _standing(look: Look, **kw) -> tuple:
    """Capsules and points of a person standing at the origin facing +x (body frame = site frame)."""
    walker = walker_from_spec(PersonSpec(((0.0, 0.0), (5.0, 0.0)), mode="once", start_s=5.0, look=look, **kw), 1, 5.0)
    return walker.pose(1.0)


def _extent(caps, axis: int) -> float:
    return float((np.maximum(caps.a[:, axis], caps.b[:, axis]) + caps.r).max()
                 - (np.minimum(caps.a[:, axis], caps.b[:, axis]) - caps.r).min())


def test_height_scales_lengths_and_build_scales_widths():
    base_caps, base = _standing(Look())
    tall_caps, tall = _standing(Look(height_m=2.0))
    broad_caps, broad = _standing(Look(build=1.25))
    assert tall["head_top"][2] == pytest.approx(base["head_top"][2] * 2.0 / 1.75)
    assert _extent(tall_caps, 1) == pytest.approx(_extent(base_caps, 1) * 2.0 / 1.75)
    assert broad["head_top"][2] == pytest.approx(base["head_top"][2])
    assert (broad_caps.b[:, 2] + broad_caps.r).max() == pytest.approx((base_caps.b[:, 2] + base_caps.r).max())
    assert _extent(broad_caps, 1) == pytest.approx(_extent(base_caps, 1) * 1.25)  # arms are the widest part
    assert broad_caps.r.sum() > base_caps.r.sum() * 1.1
    np.testing.assert_allclose(broad["feet"], base["feet"])


@pytest.mark.parametrize("bag", ["backpack", "shoulder", "hand"])
def test_bags_add_capsules_but_leave_the_reference_points(bag):
    plain_caps, plain = _standing(Look())
    caps, refs = _standing(Look(bag=bag, bag_colour=(0.3, 0.6, 0.2)))
    assert len(caps.r) > len(plain_caps.r)
    np.testing.assert_allclose(caps.a[: len(plain_caps.r)], plain_caps.a)
    for k in ("centroid", "feet", "head_top", "antenna"):
        np.testing.assert_allclose(refs[k], plain[k])
    extra = slice(len(plain_caps.r), None)
    assert np.all(caps.color[extra] == (0.3, 0.6, 0.2))
    if bag == "backpack":
        assert caps.a[extra, 0].max() < -0.12 - 0.06  # behind the back (person faces +x)
    elif bag == "shoulder":
        assert caps.a[extra][:2, 1].max() < -0.2  # at the right hip
    else:
        assert caps.b[extra, 2].min() < 0.6 and caps.a[extra, 1].max() < -0.2  # below the right hand


def test_hand_bag_swings_with_the_arm():
    walker = walker_from_spec(PersonSpec(((0.0, 0.0), (20.0, 0.0)), look=Look(bag="hand")), 1, 10.0)
    plain = walker_from_spec(PersonSpec(((0.0, 0.0), (20.0, 0.0))), 1, 10.0)
    offsets = []
    for t in np.arange(2.0, 4.0, 0.1):
        caps, refs = walker.pose(t)
        base = len(plain.pose(t)[0].r)
        handle = caps.a[base]  # the handle starts at the right wrist
        offsets.append(handle[0] - refs["feet"][0])
    assert np.ptp(offsets) > 0.2


def test_antenna_ball_only_when_carried_and_not_in_the_centroid():
    with_caps, with_refs = _standing(Look(), antenna=True)
    caps, refs = _standing(Look())
    assert len(with_caps.r) == len(caps.r) + 1
    np.testing.assert_allclose(with_refs["centroid"], refs["centroid"])
    assert refs["antenna"][2] == pytest.approx(refs["head_top"][2] + 0.03)


def test_crowd_poses_are_well_defined():
    rng = np.random.default_rng(4)
    walkers = []
    for i in range(50):
        pts = tuple(map(tuple, np.cumsum(rng.uniform(-3, 3, size=(rng.integers(2, 40), 2)), axis=0)))
        look = Look(height_m=rng.uniform(1.5, 2.0), build=rng.uniform(0.85, 1.25),
                    bag=("none", "backpack", "shoulder", "hand")[i % 4])
        spec = PersonSpec(pts, speed_mps=rng.uniform(0.5, 2.0), mode=("once", "shuttle")[i % 2],
                          start_s=rng.uniform(0, 2), stops=((rng.uniform(0, 5), rng.uniform(0, 2)),), look=look)
        walkers.append(walker_from_spec(spec, i, 8.0))
    for t in np.arange(0.0, 8.0, 0.8):
        for w in walkers:
            caps, refs = w.pose(t)
            assert all(np.isfinite(v).all() for v in refs.values())
            assert np.isfinite(caps.a).all() and np.isfinite(caps.b).all()
            assert 1.4 < refs["head_top"][2] < 2.05 and refs["feet"][2] == 0.0


@pytest.mark.parametrize("change", [dict(mode="loop"), dict(speed_mps=0.0), dict(waypoints_m=((1.0, 2.0), (1.0, 2.0))),
                                    dict(look=Look(bag="suitcase"))])
def test_bad_person_specs_are_input_errors(change):
    spec = dataclasses.replace(PersonSpec(((0.0, 0.0), (3.0, 0.0))), **change)
    with pytest.raises(InputError):
        walker_from_spec(spec, 1, 5.0)
