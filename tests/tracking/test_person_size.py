"""tracking.human.person_size: the robust linear height-vs-foot-row fit and the column split of merged people."""

import numpy as np
import pytest

from tracking.human.detections import BlobMask
from tracking.human.person_size import PersonSizeModel, PersonSizeSettings, group_fragments, split_columns


def test_fit_recovers_the_ground_plane_line_despite_outliers():
    rng = np.random.default_rng(3)
    a, b, rho = -20.0, 0.35, 0.38  # horizon at row 57
    model = PersonSizeModel(PersonSizeSettings(min_samples=30, refit_every=10))
    for k in range(300):
        v = rng.uniform(120, 360)
        h = (a + b * v) * rng.normal(1, 0.05)  # stature spread
        if k % 7 == 0:
            h *= 0.5  # a person cut by an occluder: an outlier the biweight rejects
        model.add((100.0, v - h, rho * h * rng.normal(1, 0.05), h))
    assert model.ready
    for v in (150.0, 300.0):
        assert abs(model.height_px(v) - (a + b * v)) < 0.04 * (a + b * v)
    assert abs(model.width_ratio - rho) < 0.05
    h = a + b * 300
    assert model.parts((0, 300 - h, rho * h, h)) == 1
    assert model.parts((0, 300 - h, 3.3 * rho * h, h)) == 3  # floor: every part at least one person wide
    # 300 independent people (no source given) make the line certain far beyond their rows: it is the camera's
    assert abs(model.height_px(700.0) - (a + b * 700)) < 0.04 * (a + b * 700)


def test_few_people_seen_over_many_frames_support_only_rows_near_theirs():
    """The boxes of one track are one draw of a person's size: three tracks are three samples, whatever their
    number of frames; the line is used only where its own σ is at most the people's spread (n_eff - 1 = 2)."""
    rng = np.random.default_rng(5)
    a, b, rho = -20.0, 0.35, 0.38
    model = PersonSizeModel(PersonSizeSettings(min_samples=30, refit_every=10))
    for key in range(3):
        stature = rng.normal(1, 0.05)
        for v in np.linspace(180 + 20 * key, 240 + 20 * key, 60):
            h = (a + b * v) * stature
            model.add((0.0, v - h, rho * h, h), source=key)
    assert model.ready
    lo, hi = model.rows_px
    assert lo < 200 < 260 < hi  # the rows the people walked on
    assert model.height_px(hi + 1.0) is None and model.height_px(lo - 1.0) is None
    assert model.height_px(400.0) is None and model.height_px(100.0) is None
    other = PersonSizeModel(PersonSizeSettings(min_samples=30, refit_every=10))
    for v in np.linspace(180, 280, 180):  # the same rows from independent samples reach further
        h = a + b * v
        other.add((0.0, v - h, rho * h, h))
    assert other.rows_px[1] - other.rows_px[0] > 3 * (hi - lo)


def _model(rho=0.4):
    rng = np.random.default_rng(11)
    model = PersonSizeModel(PersonSizeSettings(min_samples=30, refit_every=10))
    for _ in range(200):
        v = rng.uniform(100, 300)
        h = (10 + 0.25 * v) * rng.normal(1, 0.04)
        model.add((0.0, v - h, rho * h * rng.normal(1, 0.08), h))
    return model


def test_fragments_of_one_person_are_grouped_and_people_side_by_side_are_not():
    model = _model()
    h = 10 + 0.25 * 200.0  # 60 px at foot row 200
    w = 0.4 * h
    # a person cut by a pole (left and right halves), and one cut by a sign (head and torso above, legs below)
    pole = [(100, 140, 0.45 * w, h), (100 + 0.55 * w, 141, 0.45 * w, h - 1)]
    sign = [(200, 140, w, 0.45 * h), (202, 140 + 0.65 * h, w - 4, 0.35 * h)]
    # two people walking side by side, 3 px apart, and a third one metres away
    pair = [(300, 140, w, h), (303 + w, 141, w, h - 1), (400, 140, w, h)]
    assert group_fragments(pole, model.fits_one) == [[0, 1]]
    assert group_fragments(sign, model.fits_one) == [[0, 1]]
    assert sorted(group_fragments(pair, model.fits_one)) == [[0], [1], [2]]
    assert sorted(group_fragments(pole + pair, model.fits_one)) == [[0, 1], [2], [3], [4]]
    assert model.fits_one((0, 140, w, h)) and not model.fits_one((0, 140, 2 * w, h))
    assert not model.fits_one((0, 200 - 1.5 * h, w, 1.5 * h))  # taller than a person at that row


def test_no_model_keeps_a_cluster_one_silhouette():
    model = PersonSizeModel()
    boxes = [(0, 0, 20, 50), (23, 0, 20, 50)]
    assert model.fits_one(boxes[0]) is None
    assert group_fragments(boxes, model.fits_one) == [[0, 1]]


def test_not_ready_means_no_split_and_wide_boxes_are_no_samples():
    model = PersonSizeModel()
    for _ in range(100):
        model.add((0, 0, 50, 50))  # merged pairs (as wide as tall) teach nothing
    assert not model.ready and model.parts((0, 0, 200, 50)) == 1


def test_split_columns_cuts_at_the_gap_between_two_people():
    w = np.zeros((60, 45), np.float32)
    w[:, 2:18] = 1.0
    w[5:, 24:42] = 1.0
    w[30:34, 18:24] = 1.0  # touching arms
    parts = split_columns(BlobMask(w, 100, 50), 2, 20.0)
    assert len(parts) == 2
    assert parts[0].x0 == 100 and 100 + 16 <= parts[1].x0 <= 100 + 24
    assert parts[1].y0 == 55  # tightened to the second person's rows
    assert sum(float(p.weights.sum()) for p in parts) == float(w.sum())


def test_a_box_too_wide_for_one_person_holds_the_nearest_count_of_people():
    model = _model()
    h = 10 + 0.25 * 200.0
    we = model.width_ratio * h
    w_max = (model.width_ratio + 3 * model.width_ratio_sigma) * h
    assert model.parts((0, 200 - h, 0.98 * w_max, h)) == 1  # a wide stride still fits one person
    assert model.parts((0, 200 - h, max(1.02 * w_max, 1.7 * we), h)) == 2  # under two widths, but not one person
    assert model.parts((0, 200 - h, 2.6 * we, h)) == 3
    assert model.parts((0, 200 - 1.6 * h, we, 1.6 * h)) == 1  # only too tall: no row of people to cut in columns


def test_smallest_whole_person_scales_with_the_expected_size_at_the_row():
    rng = np.random.default_rng(17)
    model = PersonSizeModel(PersonSizeSettings(min_samples=30, refit_every=10))
    rho, fill = 0.4, 0.55
    for _ in range(200):
        v = rng.uniform(100, 300)
        h = (10 + 0.25 * v) * rng.normal(1, 0.04)
        w = rho * h
        model.add((0.0, v - h, w, h), area_px=fill * w * h * rng.normal(1, 0.05))
    lo_far, lo_near = model.min_area_px(120.0), model.min_area_px(280.0)
    h_far, h_near = 10 + 0.25 * 120, 10 + 0.25 * 280
    assert lo_near / lo_far == pytest.approx((h_near / h_far) ** 2, rel=0.02)  # area grows as height squared
    # below a whole person's area at the row (the spread of fill and stature), above a fraction of it
    assert 0.5 * fill * rho * h_far**2 < lo_far < 0.95 * fill * rho * h_far**2
    assert PersonSizeModel().min_area_px(200.0) is None
    no_areas = _model()
    assert no_areas.ready and no_areas.min_area_px(200.0) is None  # boxes alone say nothing about areas


def test_a_box_that_is_no_whole_person_widens_its_centroid_covariance_by_half_the_missing_extent():
    model = _model()
    h = model.height_px(200.0)  # the fitted whole person at foot row 200
    w = model.width_ratio * h
    assert np.allclose(model.shape_cov_px2((0, 200 - h, w, h)), 0.0)  # a whole person adds nothing
    k_s = 3 * model.height_sigma_px
    cov = model.shape_cov_px2((0, 200 - 0.5 * h, w, 0.5 * h))  # legs unseen: the lower half is missing
    assert cov[0, 0] == 0.0 and cov[1, 1] == pytest.approx(((0.5 * h - k_s) / 2) ** 2)
    wide = model.shape_cov_px2((0, 200 - h, 2 * w, h))  # two people not split
    assert wide[1, 1] == 0.0 and wide[0, 0] == pytest.approx(((w - 3 * model.width_ratio_sigma * h) / 2) ** 2)
    assert np.allclose(PersonSizeModel().shape_cov_px2((0, 0, 10, 30)), 0.0)


def _pinhole_box(hc_m, tilt_rad, d_m, stature_m, f_px=900.0, cy_px=480.0):
    """(foot row, image height) of a person standing d_m ahead of a camera hc_m up, pitched down by tilt_rad."""
    def row(y_m):
        z = -(y_m - hc_m) * np.sin(tilt_rad) + d_m * np.cos(tilt_rad)
        return cy_px + f_px * (-(y_m - hc_m) * np.cos(tilt_rad) - d_m * np.sin(tilt_rad)) / z
    return row(0.0), row(0.0) - row(stature_m)


@pytest.mark.parametrize("seed", range(6))
def test_the_prediction_interval_splits_people_nearer_than_those_it_learned_from(seed):
    """Randomised camera heights and tilts: four people walk 14-22 m away and teach the line; at 8 m (rows the
    range-limited ``height_px`` refuses) a whole person fits one, two side by side do not, and the prediction's σ
    there is wider than at the samples' rows."""
    rng = np.random.default_rng(seed)
    hc, tilt, rho = rng.uniform(3, 10), np.radians(rng.uniform(10, 30)), rng.uniform(0.3, 0.45)
    model = PersonSizeModel(PersonSizeSettings(min_samples=30, refit_every=10))
    for key in range(4):
        stature = rng.normal(1.72, 0.07)
        for d in np.linspace(14, 22, 40) + rng.uniform(-1, 1):
            v, h = _pinhole_box(hc, tilt, d, stature)
            model.add((0.0, v - h, rho * h * rng.normal(1, 0.05), h), source=key)
    assert model.ready
    v, h = _pinhole_box(hc, tilt, 8.0, 1.72)
    assert model.height_px(v) is None  # beyond the rows where the line is as certain as a person's size
    he, sh = model.predicted_px(v)
    assert abs(he - h) <= 3 * sh and sh > model.predicted_px(float(np.mean(model.rows_px)))[1]
    w = rho * h
    assert model.fits_one((100.0, v - h, w, h))
    assert not model.fits_one((100.0, v - h, 2 * w + 0.2 * w, h))  # two people side by side
    assert model.parts((100.0, v - h, 2 * w + 0.2 * w, h)) == 2


def _greedy_reference(boxes, fits_one):
    """The plain O(k³) agglomeration group_fragments implements on arrays: least gap first, first pair on ties."""
    def gap(a, b):
        gx = max(0.0, max(a[0], b[0]) - min(a[0] + a[2], b[0] + b[2]))
        gy = max(0.0, max(a[1], b[1]) - min(a[1] + a[3], b[1] + b[3]))
        return max(gx, gy)

    def union(a, b):
        x0, y0 = min(a[0], b[0]), min(a[1], b[1])
        return (x0, y0, max(a[0] + a[2], b[0] + b[2]) - x0, max(a[1] + a[3], b[1] + b[3]) - y0)

    groups, gbox = [[i] for i in range(len(boxes))], [tuple(map(float, b)) for b in boxes]
    while len(groups) > 1:
        best = None
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                g = gap(gbox[i], gbox[j])
                if (best is None or g < best[0]) and fits_one(union(gbox[i], gbox[j])) is not False:
                    best = (g, i, j, union(gbox[i], gbox[j]))
        if best is None:
            break
        _, i, j, u = best
        groups[i], gbox[i] = groups[i] + groups[j], u
        del groups[j], gbox[j]
    return groups


@pytest.mark.parametrize("seed", range(20))
def test_group_fragments_takes_the_plain_greedy_decisions(seed):
    """Randomised fragments (integer boxes, so that gaps tie) and a random size limit: the array version joins the
    same groups in the same order as the plain agglomeration, also with a model that cannot say (None)."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 25))
    boxes = [(int(rng.integers(0, 200)), int(rng.integers(0, 100)), int(rng.integers(2, 30)), int(rng.integers(4, 60)))
             for _ in range(k)]
    w_max, h_max = rng.uniform(10, 60), rng.uniform(30, 120)

    def fits(u):
        return None if u[2] > 2.5 * w_max else (u[2] <= w_max and u[3] <= h_max)

    assert group_fragments(boxes, fits) == _greedy_reference(boxes, fits)
