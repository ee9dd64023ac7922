"""One-person tests of the cross-view association: two walkers on one epipolar plane cannot be paired.

Two people walk side by side east along the line 9 m north at the body-centre height 1 m, 3 m apart: the line
lies in one epipolar plane of the rig (cameras at one height, baseline along east), so the left silhouette of
one and the right silhouette of the other pass the epipolar gate exactly. Their rays meet 2.2 m above the
ground at 3.6 m range, where their boxes would be bodies 0.7 m tall: the one-person tests must reject it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from photogrammetry.association import CameraTracks, associate, epipolar_distance_px
from photogrammetry.observe.one_person import PersonGeometry, feet_hidden, one_person_test, rays_meet
from photogrammetry.observe.targets import associate_targets
from photogrammetry.poses import invert

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig  # noqa: E402

BODY_M = 1.8


def _walkers(n=40):
    t = np.arange(n) / 10.0
    a = np.column_stack([1.5 - 0.3 + 0.6 * t / t[-1], np.full(n, 9.0), np.full(n, 1.0)])
    return t, a, a - [3.0, 0.0, 0.0]


def _view(rig, cam, centre, rng, sigma=0.5):
    """Centroid pixels and the box of a BODY_M tall body whose centre is ``centre`` (N, 3)."""
    uv, ok = rig.project(cam, centre)
    top, _ = rig.project(cam, centre + [0, 0, BODY_M - 1.0])
    foot, _ = rig.project(cam, centre - [0, 0, 1.0])
    h = foot[:, 1] - top[:, 1]
    w = 0.28 * h
    box = np.column_stack([uv[:, 0] - w / 2, top[:, 1], w, h]) + rng.normal(0, 1.0, (len(uv), 4))
    return uv + rng.normal(0, sigma, uv.shape), box, ok


def _tracks(rig, cam, people, ids, t, rng):
    rows = [_view(rig, cam, p, rng) for p in people]
    n = len(t)
    uv = np.concatenate([r[0] for r in rows])
    box = np.concatenate([r[1] for r in rows])
    return CameraTracks(cam, np.tile(np.arange(n), len(people)), np.tile(t, len(people)), np.repeat(ids, n), uv,
                        np.broadcast_to(0.25 * np.eye(2), (len(uv), 2, 2)), box)


def _geometry(rig):
    return PersonGeometry(invert(rig.T_cam_world["left"]), (0.0, 0.0, 0.0))


def test_swapped_walkers_pass_the_epipolar_gate_but_not_the_one_person_test():
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(1)
    t, a, b = _walkers()
    ua, box_a, ok_a = _view(rig, "left", a, rng)
    ub, box_b, ok_b = _view(rig, "right", b, rng)
    assert ok_a.all() and ok_b.all()
    assert np.median(epipolar_distance_px(rig.stereo, ua, ub)) < 1.5  # the gate alone would pair them
    cov = np.broadcast_to(0.25 * np.eye(2), (len(t), 2, 2))
    wrong = one_person_test(rig.stereo, ua, ub, cov, cov, box_a, box_b, _geometry(rig))
    assert not wrong.consistent.any()
    assert np.all(np.abs(wrong.height_m - 2.2) < 0.1)
    ub_true, box_b_true, _ = _view(rig, "right", a, rng)
    right = one_person_test(rig.stereo, ua, ub_true, cov, cov, box_a, box_b_true, _geometry(rig))
    assert right.consistent.mean() > 0.95
    assert np.all(np.abs(right.height_m - 1.0) < 0.1)
    assert np.all(np.abs(right.body_height_m - BODY_M) < 0.15)
    # without a ground (no control) the box heights alone still reject it
    boxes_only = one_person_test(rig.stereo, ua, ub, cov, cov, box_a, box_b, PersonGeometry())
    assert boxes_only.consistent.mean() < 0.1 and set(boxes_only.reason) == {"size"}


def test_associate_rejects_the_swapped_pair_and_says_why():
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(2)
    t, a, b = _walkers()
    left = _tracks(rig, "left", (a, b), (1, 2), t, rng)
    right_only_b = _tracks(rig, "right", (b,), (5,), t, rng)  # the right tracker lost person a
    plain = associate(left, right_only_b, rig.stereo)
    assert [(la, rb) for la, rb, _ in plain.pairs] == [(1, 5)]  # the epipolar gate alone: the wrong person
    checked = associate(left, right_only_b, rig.stereo, geometry=_geometry(rig), model_sigma_px=1.0)
    assert [(la, rb) for la, rb, _ in checked.pairs] == [(2, 5)]
    both = associate(left, _tracks(rig, "right", (b, a), (5, 6), t, rng), rig.stereo, geometry=_geometry(rig))
    assert sorted((la, rb) for la, rb, _ in both.pairs) == [(1, 6), (2, 5)]
    assert {(la, rb) for la, rb, *_ in both.rejected_pairs} >= {(1, 5)}
    reasons = dict(both.rejected_pairs[[(p[0], p[1]) for p in both.rejected_pairs].index((1, 5))][4])
    assert reasons.get("height", 0) + reasons.get("size", 0) > 30
    assert both.n_inconsistent_epochs <= 2


def test_head_points_pair_at_a_heads_height_and_centroid_rules_would_refuse_them():
    """Measured at the top of the head the true pair's rays meet 1.8 m up: the head band (body heights less the
    head radius) accepts it; the centroid band (0.2–1.5 m) would call it two people."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(5)
    t, a, _ = _walkers()
    tops = a + [0.0, 0.0, BODY_M - 1.0]  # the top of the head of a body whose centre is at 1 m

    def head_tracks(cam):
        uv, ok = rig.project(cam, tops)
        _, box, _ = _view(rig, cam, a, rng)
        return CameraTracks(cam, np.arange(len(t)), t, np.ones(len(t), int), uv + rng.normal(0, 0.3, uv.shape),
                            np.broadcast_to(0.09 * np.eye(2), (len(t), 2, 2)), box)

    left, right = head_tracks("left"), head_tracks("right")
    _, head = associate_targets(left, right, rig.stereo, _geometry(rig), point="head")
    _, centroid = associate_targets(left, right, rig.stereo, _geometry(rig), point="centroid")
    assert head["pairs"] and head["point"] == "head" and head["head"]["depth_from"]["pair"] > 0
    assert not centroid["pairs"] and centroid["one_person"]["rejected_pairs"][0]["reasons"].get("height")


def _one_walker_both_views(seed: int):
    """The rig, the times, each view's centroids and boxes of the first walker, and the pixel covariance."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(seed)
    t, a, _ = _walkers()
    ul, box_l, _ = _view(rig, "left", a, rng)
    ur, box_r, _ = _view(rig, "right", a, rng)
    return rig, t, ul, box_l, ur, box_r, np.broadcast_to(0.25 * np.eye(2), (len(t), 2, 2))


def test_a_clipped_view_may_show_part_of_the_body_but_never_more_than_the_other_view_shows_whole():
    """A box touching the border measures part of the body: shorter than the unclipped view's is a person; taller
    (a silhouette merged with someone nearer, cut by the border) is not one."""
    rig, t, ul, box_l, ur, box_r, cov = _one_walker_both_views(7)

    def at_border(scale):
        return np.column_stack([np.zeros(len(t)), box_r[:, 1], box_r[:, 2], scale * box_r[:, 3]])

    part = one_person_test(rig.stereo, ul, ur, cov, cov, box_l, at_border(0.7), _geometry(rig))
    assert part.consistent.mean() > 0.95
    merged = one_person_test(rig.stereo, ul, ur, cov, cov, box_l, at_border(1.8), _geometry(rig))
    assert not merged.consistent.any() and set(merged.reason) == {"box_ratio"}
    # the merged box away from the border: the two-sided ratio refuses it too
    whole = one_person_test(rig.stereo, ul, ur, cov, cov, box_l, at_border(1.8) + [5.0, 0, 0, 0], _geometry(rig))
    assert not whole.consistent.any()


def test_a_box_that_stops_short_of_the_ground_is_a_part_of_the_body():
    """Legs hidden behind a car: the box ends above the ground below the person. It measures part of the body, as
    a border-clipped box does: shorter than the other view's whole is one person; taller is not. Without the ground
    test nothing says where the feet are, and the two-sided ratio applies."""
    rig, _, ul, box_l, ur, box_r, cov = _one_walker_both_views(11)
    legs_hidden = box_r * [1, 1, 1, 0.55]  # the top half and a bit: the feet's rows are behind the car
    meet = rays_meet(rig.stereo, rig.stereo.left.camera.normalized_from_pixels(ul),
                     rig.stereo.right.camera.normalized_from_pixels(ur))
    hidden = feet_hidden(rig.stereo, _geometry(rig), meet, [box_l, legs_hidden])
    assert not hidden[:, 0].any() and hidden[:, 1].all()
    assert not feet_hidden(rig.stereo, _geometry(rig), meet, [box_l, box_r]).any()  # whole boxes reach the ground
    part = one_person_test(rig.stereo, ul, ur, cov, cov, box_l, legs_hidden, _geometry(rig))
    assert part.consistent.mean() > 0.95
    boxes_only = one_person_test(rig.stereo, ul, ur, cov, cov, box_l, legs_hidden, PersonGeometry())
    assert boxes_only.consistent.mean() < 0.05 and set(boxes_only.reason) == {"box_ratio"}
    taller = np.column_stack([box_r[:, 0], box_r[:, 1] - 0.9 * box_r[:, 3], box_r[:, 2], 1.5 * box_r[:, 3]])
    merged = one_person_test(rig.stereo, ul, ur, cov, cov, box_l, taller, _geometry(rig))
    assert not merged.consistent.any() and set(merged.reason) == {"box_ratio"}
