"""benchmarks.bench_pets: the plain OpenCV baseline on a synthetic clip, the skip without data, the truth reader."""

import importlib.util
from pathlib import Path

import numpy as np

from tracking.baseline import PlainMog2Tracker, box_iou

_spec = importlib.util.spec_from_file_location("bench_pets", Path(__file__).parents[2] / "benchmarks" / "bench_pets.py")
bench_pets = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_pets)
main, read_truth = bench_pets.main, bench_pets.read_truth


def _clip(n: int = 80):
    rng = np.random.default_rng(0)
    bg = np.clip(100 + rng.normal(0, 3, (120, 160, 3)), 0, 255).astype(np.uint8)
    for k in range(n):
        img = np.clip(bg.astype(int) + rng.integers(-2, 3, bg.shape), 0, 255).astype(np.uint8)
        if k < 50:  # the empty scene first: MOG2 learns its background from the frames it sees
            yield k, img, None
            continue
        x = 10 + 3 * (k - 50)
        img[30:70, x:x + 14] = (20, 40, 220)  # a 14 x 40 upright box walking right
        yield k, img, (x, 30, 14, 40)


def test_baseline_confirms_one_walker_after_three_hits():
    tr = PlainMog2Tracker()
    ids, first = set(), None
    for k, img, truth in _clip():
        out = tr.step(img)
        if truth is None:
            assert not out
            continue
        if out and first is None:
            first = k - 50
        for tid, box in out:
            ids.add(tid)
            assert box_iou(np.array([box]), np.array([truth], float))[0, 0] > 0.5
    assert first is not None and first <= 5 and len(ids) == 1


def test_box_iou():
    a = np.array([[0.0, 0, 10, 10]])
    b = np.array([[5.0, 0, 10, 10], [20.0, 20, 1, 1]])
    assert np.allclose(box_iou(a, b), [[50 / 150, 0.0]])


def test_skips_without_data(tmp_path, capsys):
    assert main(["--data", str(tmp_path)]) == 0
    assert "skipped" in capsys.readouterr().out


def test_read_truth(tmp_path):
    p = tmp_path / "gt.csv"
    p.write_text("frame,person_id,x_px,y_px,w_px,h_px\n0,1,1,2,3,4\n5,2,1,2,3,4\n")
    t = read_truth(p, stop=3)
    assert len(t) == 1 and t.track_id[0] == 1 and np.allclose(t.xywh_px[0], [1, 2, 3, 4])
