"""The people tracker on real footage (PETS 2009 S2.L1 View 001) against the plain OpenCV baseline, same run."""

from pathlib import Path

import numpy as np
import pytest

from tracking.baseline import run_plain_mog2
from tracking.human.tracker import track_video
from tracking.mot import mot_metrics, read_mot_truth, tracks_table_boxes

FOLDER = "pets2009_s2l1_view001"


def _scores(shared_data: Path, stop: int):
    folder = shared_data / FOLDER
    video, truth_csv = folder / "s2l1_view001_480x360.avi", folder / "gt_train_frames_0000-0399.csv"
    if not video.is_file() or not truth_csv.is_file():
        pytest.skip(f"no PETS S2.L1 clip at {folder}")
    truth = read_mot_truth(truth_csv, stop=stop)
    table, _ = track_video(video, stop=stop)
    base, _ = run_plain_mog2(video, stop=stop)
    return mot_metrics(truth, tracks_table_boxes(table)), mot_metrics(truth, base), table


@pytest.mark.shared_data
def test_pets_first_half_beats_the_plain_baseline(shared_data):
    """Frames 0-399 (the boxes there are): the tracker beats the 40-line script measured in the same run on MOTA,
    IDF1 and precision by a clear margin (ratios, not absolute numbers: see docs/tracking.md), and writes no
    identity twice in a frame."""
    ours, base, table = _scores(shared_data, 400)
    assert ours.mota >= 1.5 * base.mota and ours.idf1 >= 1.5 * base.idf1
    assert ours.precision >= 1.15 * base.precision and ours.recall >= base.recall
    assert ours.num_switches < base.num_switches
    key = table.frame * (int(table.track_id.max()) + 1) + table.track_id
    assert len(np.unique(key)) == len(key)


@pytest.mark.shared_data
def test_pets_learned_person_size_splits_the_groups_of_the_first_seconds(shared_data):
    """The expected person size learned in a warm-up pass (``size_warmup_s``) applies from the first frame: in the
    first 15 s, where people walk in groups before enough of them were tracked alone, it finds more people at
    IoU >= 0.5 with better precision than learning it while tracking (both runs over frames 0-399)."""
    from tracking.human.tracker import HumanTrackerSettings

    folder = shared_data / FOLDER
    video, truth_csv = folder / "s2l1_view001_480x360.avi", folder / "gt_train_frames_0000-0399.csv"
    if not video.is_file() or not truth_csv.is_file():
        pytest.skip(f"no PETS S2.L1 clip at {folder}")
    truth = read_mot_truth(truth_csv, stop=150)
    scores = {}
    for warm in (0.0, 10.0):
        table, _ = track_video(video, HumanTrackerSettings(size_warmup_s=warm), stop=400)
        boxes = tracks_table_boxes(table)
        first = boxes.frame < 150
        scores[warm] = mot_metrics(truth, type(boxes)(boxes.frame[first], boxes.track_id[first], boxes.xywh_px[first]))
    assert scores[10.0].recall >= scores[0.0].recall + 0.05
    assert scores[10.0].mota >= scores[0.0].mota + 0.05 and scores[10.0].precision >= scores[0.0].precision
