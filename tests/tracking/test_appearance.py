"""tracking.human.appearance: the HOG people detector as a verifier of one box."""

from pathlib import Path

import numpy as np
import pytest

from tracking.human.appearance import HogPersonVerifier
from tracking.mot import read_mot_truth
from tracking.video import iter_frames


@pytest.mark.parametrize("seed", range(3))
def test_a_box_of_featureless_or_noisy_background_is_no_person(seed):
    """Random boxes on a flat or noise image score below the decision boundary (one-sided evidence: the detector
    must not call texture a person)."""
    rng = np.random.default_rng(seed)
    flat = np.full((360, 480, 3), rng.integers(30, 220), np.uint8)
    noise = rng.integers(0, 256, (360, 480, 3), dtype=np.uint8)
    v = HogPersonVerifier()
    for image in (flat, noise):
        for _ in range(20):
            h = rng.uniform(20, 200)
            box = (rng.uniform(0, 400), rng.uniform(0, 300), h * rng.uniform(0.3, 0.5), h)
            assert not v.is_person(image, box)


@pytest.mark.shared_data
def test_pets_people_score_above_random_boxes(shared_data: Path):
    """On PETS S2.L1 frames 0-399 (sampled), true person boxes score higher than the same boxes moved elsewhere in
    the frame, and some of them above the boundary while almost no moved box does."""
    folder = shared_data / "pets2009_s2l1_view001"
    video, truth_csv = folder / "s2l1_view001_480x360.avi", folder / "gt_train_frames_0000-0399.csv"
    if not video.is_file() or not truth_csv.is_file():
        pytest.skip(f"no PETS S2.L1 clip at {folder}")
    truth = read_mot_truth(truth_csv, stop=400)
    rng = np.random.default_rng(0)
    v = HogPersonVerifier()
    pos, neg = [], []
    for frame in iter_frames(video, stop=400, step=40):
        for box in truth.xywh_px[truth.frame == frame.index]:
            pos.append(v.score(frame.image, box))
            moved = (rng.uniform(0, 480 - box[2]), rng.uniform(0, 360 - box[3]), box[2], box[3])
            neg.append(v.score(frame.image, moved))
    pos, neg = np.array(pos), np.array(neg)
    assert np.median(pos) > np.median(neg) + 0.5
    assert np.mean(pos > 0) >= 0.1 and np.mean(neg > 0) <= 0.05
