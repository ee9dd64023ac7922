"""tracking.human.person_size: the robust linear height-vs-foot-row fit and the column split of merged people."""

import numpy as np

from tracking.human.detections import BlobMask
from tracking.human.person_size import PersonSizeModel, PersonSizeSettings, split_columns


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
    assert model.parts((0, 300 - h, 3.3 * rho * h, h)) == 3 and model.height_px(700.0) is None  # unsupported row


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
