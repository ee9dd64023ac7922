"""MOTA / IDF1 / HOTA through tracking.mot on hand-made box sequences with known answers."""

import numpy as np
import pytest

from tracking.errors import InputError
from tracking.mot import BoxTrack, concat, mot_metrics


def _walk(ids: list[int], n: int, start: int = 0) -> list[tuple[int, int, list[float]]]:
    """Rows (frame, id, box) of ``ids`` walking right, 100 px apart, one box per frame each."""
    return [(f, tid, [10.0 + 5 * f, 100.0 * k, 20.0, 60.0]) for f in range(start, start + n)
            for k, tid in enumerate(ids)]


def _track(rows) -> BoxTrack:
    return BoxTrack(np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                    np.array([r[2] for r in rows], dtype=float).reshape(-1, 4))


def test_perfect_tracker_scores_one():
    truth = _track(_walk([1, 2], 10))
    pred = _track([(f, 10 + tid, box) for f, tid, box in _walk([1, 2], 10)])  # other id numbers: no matter
    s = mot_metrics(truth, pred)
    assert s.mota == pytest.approx(1.0) and s.idf1 == pytest.approx(1.0) and s.hota == pytest.approx(1.0)
    assert s.num_switches == 0 and s.num_misses == 0 and s.num_false_positives == 0
    assert s.recall == 1.0 and s.precision == 1.0 and s.motp == pytest.approx(1.0)


def test_one_miss():
    rows = _walk([1], 10)
    truth = _track(rows)
    pred = _track([r for r in rows if r[0] != 4])
    s = mot_metrics(truth, pred)
    assert s.num_misses == 1 and s.num_false_positives == 0 and s.num_switches == 0
    assert s.mota == pytest.approx(1 - 1 / 10)
    # IDF1 = 2 IDTP / (2 IDTP + IDFP + IDFN) = 18 / 19
    assert s.idf1 == pytest.approx(18 / 19)
    assert s.recall == pytest.approx(0.9)


def test_one_identity_switch():
    rows = _walk([1], 10)
    truth = _track(rows)
    pred = _track([(f, 1 if f < 6 else 2, box) for f, _, box in rows])  # the tracker's id changes at frame 6
    s = mot_metrics(truth, pred)
    assert s.num_switches == 1 and s.num_misses == 0 and s.num_false_positives == 0
    assert s.mota == pytest.approx(1 - 1 / 10)
    # the truth trajectory is matched to the longer piece (6 frames): IDTP 6, IDFN 4, IDFP 4 -> 12 / 20
    assert s.idf1 == pytest.approx(0.6)
    assert s.hota < 1.0


def test_false_positive_and_low_overlap():
    rows = _walk([1], 4)
    truth = _track(rows)
    shifted = [(f, 1, [b[0] + 15.0, b[1], b[2], b[3]]) for f, _, b in rows]  # IoU 5/35 < 0.5
    s = mot_metrics(truth, _track(shifted))
    assert s.num_misses == 4 and s.num_false_positives == 4 and s.mota == pytest.approx(-1.0)


def test_concat_sums_the_counts_and_keeps_identities_apart():
    a_truth = _track(_walk([1], 10))
    a_pred = _track([r for r in _walk([1], 10) if r[0] != 4])
    b_truth = _track(_walk([1], 10))
    b_pred = _track(_walk([1], 10))
    s = mot_metrics(*concat([(a_truth, a_pred), (b_truth, b_pred)]))
    assert s.num_gt == 20 and s.num_misses == 1 and s.num_switches == 0
    assert s.mota == pytest.approx(1 - 1 / 20)
    assert s.idf1 == pytest.approx(2 * 19 / (2 * 19 + 1))


def test_inputs_are_checked():
    with pytest.raises(InputError):
        BoxTrack(np.array([0, 0]), np.array([1, 1]), np.zeros((2, 4)))
    with pytest.raises(InputError):
        mot_metrics(_track([]), _track(_walk([1], 2)))


def test_coasting_boxes_count_while_their_sigma_keeps_iou_half():
    """A coasting row is reported while its position σ is at most a third of its box (IoU 0.5 at that shift)."""
    from tracking.human.tracks_io import TracksTable
    from tracking.mot import tracks_table_boxes

    rng = np.random.default_rng(2)
    n = 40
    w, h = rng.uniform(10, 40, n), rng.uniform(30, 120, n)
    s_u, s_v = rng.uniform(0, 0.6, n) * w, rng.uniform(0, 0.6, n) * h
    state = np.array(["confirmed", "coasting", "tentative", "lost"], dtype=object)[np.arange(n) % 4]
    cov = np.zeros((n, 2, 2))
    cov[:, 0, 0], cov[:, 1, 1] = s_u**2, s_v**2
    table = TracksTable(np.arange(n), np.arange(n) * 0.1, np.ones(n, int), np.zeros((n, 2)),
                        np.column_stack([np.zeros(n), np.zeros(n), w, h]), cov, state)
    got = set(tracks_table_boxes(table).frame.tolist())
    want = {i for i in range(n) if state[i] == "confirmed"
            or (state[i] == "coasting" and s_u[i] <= w[i] / 3 and s_v[i] <= h[i] / 3)}
    assert got == want and any(state[i] == "coasting" for i in want)
    assert any(state[i] == "coasting" for i in set(range(n)) - want)  # some predictions were too uncertain
    # the rule's threshold is the shift at which a box keeps IoU 0.5 with itself
    a = np.array([[0.0, 0.0, 30.0, 90.0]])
    for d in (9.9, 10.1):
        iou = mot_metrics(_track([(0, 1, a[0])]), _track([(0, 1, a[0] + [d, 0, 0, 0])])).num_matches
        assert iou == (1 if d < 10 else 0)
