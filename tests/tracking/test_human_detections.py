"""tracking.human.detections: blob measurements and the blob-derived centroid covariance."""

from __future__ import annotations

import numpy as np
import pytest

from tracking.errors import InputError
from tracking.human.detections import (
    BlobMask,
    CentroidCovarianceModel,
    Detections,
    detections_from_masks,
    measure_blob,
    measure_head,
)


def _rect(h: int, w: int, pad: int = 2) -> np.ndarray:
    m = np.zeros((h + 2 * pad, w + 2 * pad), np.float32)
    m[pad:pad + h, pad:pad + w] = 1.0
    return m


def test_centroid_bbox_and_moments_of_a_rectangle():
    bbox, c, mom, area, cov = measure_blob(BlobMask(_rect(40, 10), 100, 50))
    assert np.allclose(c, [100 + 2 + 4.5, 50 + 2 + 19.5])
    assert np.allclose(bbox, [102, 52, 10, 40])
    assert area == pytest.approx(400)
    assert mom[0] == pytest.approx((10**2 - 1) / 12) and mom[2] == pytest.approx((40**2 - 1) / 12)
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert cov[1, 1] > cov[0, 0]  # a tall blob is less certain vertically (more boundary far from c in v)


def test_soft_weights_give_subpixel_centroid():
    m = _rect(20, 20)
    m[2:22, 22] = 0.5  # a half-covered column on the right
    _, c, _, _, _ = measure_blob(BlobMask(m, 0, 0))
    expected_u = (20 * sum(range(2, 22)) + 0.5 * 20 * 22) / (400 + 10)
    assert c[0] == pytest.approx(expected_u)


def test_covariance_shrinks_with_blob_size_and_grows_when_clipped():
    _, _, _, _, small = measure_blob(BlobMask(_rect(40, 15), 0, 0))
    _, _, _, _, big = measure_blob(BlobMask(_rect(160, 60), 0, 0))
    assert np.trace(big) < np.trace(small)
    _, _, _, _, clipped = measure_blob(BlobMask(_rect(40, 15), 0, 0), clip_left=True)
    assert clipped[0, 0] > 10 * small[0, 0] and clipped[1, 1] == pytest.approx(small[1, 1])
    model = CentroidCovarianceModel(edge_sigma_px=2.0)
    _, _, _, _, doubled = measure_blob(BlobMask(_rect(40, 15), 0, 0), model=model)
    assert np.trace(doubled) > 2 * np.trace(small)


def test_detections_container_and_select():
    masks = [BlobMask(_rect(30, 10), 0, 0), BlobMask(_rect(20, 20), 50, 60)]
    det = detections_from_masks(masks, [0.9, 0.4], [(False,) * 4, (True, False, False, False)])
    assert len(det) == 2 and det.clipped.tolist() == [False, True]
    one = det.select(np.array([False, True]))
    assert len(one) == 1 and one.masks[0].x0 == 50
    assert len(Detections.empty()) == 0


def test_bad_detections_raise():
    with pytest.raises(InputError):
        measure_blob(BlobMask(np.zeros((5, 5), np.float32), 0, 0))
    with pytest.raises(InputError):
        Detections(np.zeros((1, 4)), np.zeros((1, 2)), np.zeros((1, 3)), np.ones(1), np.ones(1),
                   np.zeros((1, 2, 2)), np.zeros(1, bool))  # covariance not positive definite
    with pytest.raises(InputError):
        Detections(np.zeros((2, 4)), np.zeros((1, 2)), np.zeros((1, 3)), np.ones(1), np.ones(1),
                   np.tile(np.eye(2), (1, 1, 1)), np.zeros(1, bool))
    with pytest.raises(InputError):
        CentroidCovarianceModel(edge_sigma_px=-1)
    with pytest.raises(InputError):
        detections_from_masks([BlobMask(_rect(3, 3), 0, 0)], [], [])


def _person(shadow: int = 0) -> np.ndarray:
    """A 90 px tall silhouette: a 12 px wide head disc centred on column 20.0 above a 24 px wide body, with an
    optional ground shadow running ``shadow`` px to the right at the bottom."""
    m = np.zeros((100, 40 + shadow), np.float32)
    yy, xx = np.mgrid[0:100, 0:40 + shadow]
    m[(xx - 20) ** 2 + (yy - 11) ** 2 <= 36] = 1.0
    m[16:95, 8:33] = 1.0
    if shadow:
        m[88:95, 33:33 + shadow] = 1.0
    return m


def test_head_point_is_the_top_of_the_head_and_ignores_shadow_and_legs():
    head, cov = measure_head(BlobMask(_person(), 300, 40))
    assert head[0] == pytest.approx(320.0, abs=0.05) and head[1] == pytest.approx(40 + 5 - 0.5)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    # a ground shadow moves the centroid right and down; the head point stays
    _, c0, *_ = measure_blob(BlobMask(_person(), 300, 40))
    _, c1, *_ = measure_blob(BlobMask(_person(shadow=30), 300, 40))
    shadowed, _ = measure_head(BlobMask(_person(shadow=30), 300, 40))
    assert c1[0] - c0[0] > 2.0
    assert np.allclose(shadowed, head, atol=0.05)


def test_head_point_is_not_measured_when_the_head_is_cut():
    assert np.all(np.isnan(measure_head(BlobMask(_person(), 0, 0), clip_top=True)[0]))
    m = _person()[:, 14:]  # the head touches the left edge of a crop clipped on the left
    assert np.all(np.isnan(measure_head(BlobMask(m, 0, 0), clip_left=True)[0]))
    assert np.all(np.isfinite(measure_head(BlobMask(m, 0, 0))[0]))
    det = detections_from_masks([BlobMask(_person(), 0, 0)], [1.0], [(False, True, False, False)])
    assert det.head_px.shape == (1, 2) and np.all(np.isnan(det.head_px))


def _soft_disc_person(stature: float, cu: float, side: int, rng) -> np.ndarray:
    """A supersampled (coverage-weighted) silhouette ``stature`` px tall: a head disc of diameter 0.13 stature centred
    on column ``cu`` above a body, and a hand (a phone at the ear) beside the lower half of the head on ``side``."""
    s = 8
    h, w = int(stature) + 4, int(stature)
    yy, xx = (np.mgrid[0:h * s, 0:w * s] + 0.5) / s - 0.5
    r = 0.065 * stature
    top = 1.3
    m = (xx - cu) ** 2 + (yy - (top + r)) ** 2 <= r**2
    m |= (yy >= top + 2 * r) & (yy <= top + stature) & (np.abs(xx - cu) <= 0.13 * stature)
    hand = rng.uniform(0.6, 0.9) * r
    m |= (np.abs(yy - (top + 1.5 * r)) <= 0.4 * r) & (side * (xx - cu) >= 0.8 * r) & (side * (xx - cu) <= r + hand)
    return m.reshape(h, s, w, s).mean(axis=(1, 3)).astype(np.float32)


@pytest.mark.parametrize("seed", range(6))
def test_head_column_is_the_crowns_axis_whatever_is_beside_the_lower_head(seed):
    """Randomised statures, sub-pixel head positions and a hand on either side of the lower half of the head: the head
    point's column stays on the head's axis (the crown), within 0.25 px; its row is the silhouette's top edge (the
    first row at least half covered lies up to a pixel below the vertex of a round head)."""
    rng = np.random.default_rng(seed)
    for _ in range(5):
        stature = rng.uniform(60, 160)
        cu = rng.uniform(0.4, 0.6) * stature
        m = _soft_disc_person(stature, cu, int(rng.choice([-1, 1])), rng)
        head, cov = measure_head(BlobMask(m, 100, 50))
        assert head[0] == pytest.approx(100 + cu, abs=0.25)
        assert 50 + 1.3 - 0.5 <= head[1] <= 50 + 1.3 + 0.5 + 1e-9 and np.all(np.linalg.eigvalsh(cov) > 0)
