"""Evaluation harness: metrics against hand-computed values, runs on a synthetic scene, truth files, tables."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from tests.tracking._zoo_helpers import SIZE_PX, scene
from tracking.errors import InputError
from tracking.zoo.evaluation import (
    TrackerRun,
    TrackerSetup,
    mutual_occlusion_mask,
    run_trackers,
    score_against,
    score_multiple_objects,
    score_runs,
    truth_on_frames,
)
from tracking.zoo.tables import (
    abilities_table,
    accuracy_table,
    plot_inaccuracy,
    runs_from_csv,
    runs_to_csv,
    write_table,
)
from tracking.zoo.truth import read_truth_csv


def _run(label, centres, object_id=0, size=10.0, update_s=0.01):
    c = np.asarray(centres, dtype=np.float64)
    ok = np.isfinite(c).all(axis=1)
    bbox = np.column_stack([c - size / 2, np.full((len(c), 2), size)])
    bbox[~ok] = np.nan
    return TrackerRun(label, object_id, np.arange(1, len(c) + 1), ok, bbox, np.full(len(c), update_s), True)


def test_scores_match_hand_computed_values():
    nan = np.nan
    ref = np.array([[0, 0], [0, 0], [0, 0], [nan, nan], [nan, nan], [0, 0]], float)
    run = _run("t", [[3, 4], [0, 0], [nan, nan], [nan, nan], [1, 1], [90, 0]])
    s = score_against(run, ref, recovery_threshold_px=80)
    d = np.array([5.0, 0.0, 90.0])
    assert s.n_compared == 3 and s.n_frames == 6
    assert s.inaccuracy_mean_px == pytest.approx(d.mean())
    assert s.inaccuracy_std_px == pytest.approx(d.std(ddof=1))
    assert s.n_reference_lost == 2 and s.loss_report_ratio == pytest.approx(0.5)
    assert s.n_reference_seen == 4 and s.recovery_ratio == pytest.approx(2 / 4)
    assert s.fps == pytest.approx(100.0)
    masked = score_against(run, ref, 80, frame_mask=np.array([1, 1, 0, 0, 0, 0], bool))
    assert masked.n_reference_seen == 2 and masked.recovery_ratio == 1.0 and np.isnan(masked.loss_report_ratio)
    with pytest.raises(InputError, match="shape"):
        score_against(run, ref[:3])


def test_run_trackers_on_a_scene_with_an_occlusion():
    frames, boxes, bg = scene(n_frames=20, hidden=range(8, 12))
    setups = [TrackerSetup("simple_background", tuple(boxes[0]), options={"background": bg, "min_area_px": 100}),
              TrackerSetup("pattern", tuple(boxes[0])),
              TrackerSetup("hsv", tuple(boxes[0]), options={"min_area_px": 100})]
    runs = run_trackers(iter(frames), setups)
    assert [r.label for r in runs] == ["simple_background", "pattern", "hsv"]
    assert np.array_equal(runs[0].frame, np.arange(1, 20))
    assert np.array_equal(~runs[0].ok, np.isin(runs[0].frame, range(8, 12)))
    by = {s.label: s for s in score_runs(runs, reference="simple_background")}
    assert by["simple_background"].inaccuracy_mean_px == 0 and by["simple_background"].loss_report_ratio == 1
    assert by["hsv"].loss_report_ratio == 1.0 and by["hsv"].recovery_ratio == 1.0
    assert by["pattern"].loss_report_ratio == 0.0 and by["pattern"].recovery_ratio == 1.0
    assert by["pattern"].inaccuracy_mean_px < 3.0 and by["pattern"].n_compared == 15
    assert all(np.isfinite(s.fps) and s.fps > 0 for s in by.values())
    truth = {0: truth_on_frames(np.arange(20), boxes[:, :2] + SIZE_PX / 2, runs[0].frame)}
    t = {s.label: s for s in score_runs(runs, truth_centre_px=truth)}
    assert t["pattern"].inaccuracy_mean_px < 0.5 and t["simple_background"].inaccuracy_mean_px < 3.0
    with pytest.raises(InputError, match="either"):
        score_runs(runs)
    with pytest.raises(InputError, match="not run"):
        score_runs(runs, reference="kcf")


def test_run_trackers_rejects_bad_setups():
    frames, boxes, _ = scene(n_frames=3)
    with pytest.raises(InputError, match="outside"):
        run_trackers(frames, [TrackerSetup("pattern", (150, 100, 30, 30))])
    with pytest.raises(InputError, match="zero size"):
        run_trackers(frames, [TrackerSetup("pattern", (10, 10, 0, 0))])
    with pytest.raises(InputError, match="unknown tracker 'nope'; available:"):
        run_trackers(frames, [TrackerSetup("nope", tuple(boxes[0]))])
    with pytest.raises(InputError, match="duplicate"):
        run_trackers(frames, [TrackerSetup("pattern", tuple(boxes[0]))] * 2)
    with pytest.raises(InputError, match="no frames"):
        run_trackers([], [TrackerSetup("pattern", tuple(boxes[0]))])


def test_truth_interpolation_and_visibility():
    frames = np.arange(0, 7)
    got = truth_on_frames(np.array([0, 2, 4, 6]), np.array([[0, 0], [2, 4], [np.nan, np.nan], [6, 6]]), frames,
                          max_gap=2)
    assert np.allclose(got[:3], [[0, 0], [1, 2], [2, 4]])
    assert np.isnan(got[3:6]).all()  # interpolation towards an invisible row stays invisible
    assert np.allclose(got[6], [6, 6])
    sparse = truth_on_frames(np.array([0, 6]), np.array([[0, 0], [6, 6]]), frames, max_gap=2)
    assert np.isnan(sparse[1:6]).all() and np.allclose(sparse[[0, 6]], [[0, 0], [6, 6]])


def test_truth_csv_round_trip_and_errors(tmp_path):
    path = tmp_path / "truth.csv"
    path.write_text("# made by hand\nframe,object,x_px,y_px,w_px,h_px\n3,0,10,20,4,6\n1,0,0,0,2,2\n"
                    "1,1,,,,\n2,1,50,50,10,10\n")
    truth = read_truth_csv(path)
    assert np.array_equal(truth[0][0], [1, 3]) and np.allclose(truth[0][1], [[1, 1], [12, 23]])
    assert np.isnan(truth[1][1][0]).all() and np.allclose(truth[1][1][1], [55, 55])
    centre = tmp_path / "c.csv"
    centre.write_text("frame,u_px,v_px\n0,1.5,2.5\n")
    assert np.allclose(read_truth_csv(centre)[0][1], [[1.5, 2.5]])
    for text, match in [("f,u,v\n1,2,3\n", "expected header"), ("frame,u_px,v_px\nx,1,2\n", "row 2"),
                        ("frame,u_px,v_px\n1,1,2\n1,3,4\n", "more than one row"), ("frame,u_px,v_px\n", "no truth")]:
        path.write_text(text)
        with pytest.raises(InputError, match=match):
            read_truth_csv(path)


def test_multiple_objects_identity_after_mutual_occlusion():
    # Two objects swap places along x; they pass each other at frames 4-6.
    t = np.arange(11, dtype=float)
    a = np.column_stack([10 + 10 * t, np.full(11, 50)])
    b = np.column_stack([110 - 10 * t, np.full(11, 50)])
    truth = {0: a, 1: b}
    assert np.array_equal(np.flatnonzero(mutual_occlusion_mask(truth, 80)), [2, 3, 4, 5, 6, 7, 8])
    keeps = [_run("keeps", a, 0), _run("keeps", b, 1)]
    swaps = [_run("swaps", np.where(t[:, None] < 5, a, b), 0), _run("swaps", np.where(t[:, None] < 5, b, a), 1)]
    merges = [_run("merges", a, 0), _run("merges", a, 1)]
    scores = {m.label: m for m in score_multiple_objects(keeps + swaps + merges, truth, 30.0)}
    assert scores["keeps"].tracks_multiple and scores["keeps"].correct_after_occlusion
    assert scores["swaps"].tracks_multiple and not scores["swaps"].correct_after_occlusion
    assert not scores["merges"].tracks_multiple
    assert scores["keeps"].first_occlusion_frame == 5 and scores["keeps"].last_occlusion_frame == 7
    table = abilities_table([], list(scores.values()), "multi")
    rows = {r[0]: r for r in table.rows}
    assert rows["swaps"][3].startswith("Yes") and rows["swaps"][4].startswith("No (0%, 0%)")
    with pytest.raises(InputError, match="at least two"):
        score_multiple_objects(keeps, {0: a})


def test_tables_csv_markdown_plot_and_runs(tmp_path):
    ref = _run("simple_background", [[0, 0], [0, 0], [np.nan, np.nan]])
    run = _run("pattern", [[3, 4], [6, 8], [1, 1]])
    scores = score_runs([ref, run], reference="simple_background")
    acc = accuracy_table(scores, "Table 4.1")
    assert acc.rows[0][0] == "Pattern matching" and acc.rows[0][2:] == ("7.50", "3.54", "2/3")
    csv_path, md_path = write_table(acc, tmp_path / "out", "accuracy")
    assert list(csv.reader(io.StringIO(csv_path.read_text())))[1:] == [list(r) for r in acc.rows]
    assert "| Pattern matching | 100.00 | 7.50 | 3.54 | 2/3 |" in md_path.read_text()
    ab = abilities_table(scores, None, "Table 4.3")
    assert dict((r[0], r[1:3]) for r in ab.rows)["Pattern matching"] == ("No (0.00%)", "Yes (100.00%)")
    png = plot_inaccuracy([ref, run], {0: ref.centre_px}, tmp_path / "out" / "plot.png", skip=("simple_background",))
    assert png.read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader(io.StringIO(runs_to_csv([ref, run]))))
    assert len(rows) == 6 and rows[2]["ok"] == "0" and rows[2]["x_px"] == "" and rows[3]["x_px"] == "-2.00"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["accuracy.csv", "accuracy.md", "plot.png"]


def test_runs_csv_round_trip():
    runs = [_run("simple_background", [[0, 0], [np.nan, np.nan], [5, 5]], update_s=0.002),
            _run("kcf", [[1, 2], [3, 4], [np.nan, np.nan]], object_id=1, update_s=0.004)]
    back = runs_from_csv(runs_to_csv(runs))
    for a, b in zip(runs, back):
        assert (a.label, a.object_id) == (b.label, b.object_id)
        assert np.array_equal(a.frame, b.frame) and np.array_equal(a.ok, b.ok)
        assert np.allclose(a.bbox_px, b.bbox_px, equal_nan=True, atol=0.005)
        assert np.allclose(a.update_s, b.update_s, atol=1e-6)
    with pytest.raises(InputError, match="expected the columns"):
        runs_from_csv("frame,tracker\n1,kcf\n")
    text = runs_to_csv(runs)
    with pytest.raises(InputError, match="more than one row"):
        runs_from_csv(text + text.split("\n", 1)[1])
    with pytest.raises(InputError, match="row 2"):
        runs_from_csv(runs_to_csv(runs).replace("\n1,simple_background", "\nx,simple_background", 1))


def test_truth_reads_the_demo_scene_masks_layout(tmp_path):
    path = tmp_path / "masks.csv"
    path.write_text("frame,camera,t_s,track_id,bbox_x,bbox_y,bbox_w,bbox_h,centroid_u,centroid_v,area_px\n"
                    "0,left,0.0,1,0,0,0,0,nan,nan,0\n0,right,0.002,1,26,49,17,61,33.2,78.4,520\n"
                    "1,left,0.1,1,5,6,10,10,10.5,11.5,90\n")
    left = read_truth_csv(path, camera="left")
    assert list(left) == [1] and np.isnan(left[1][1][0]).all() and np.allclose(left[1][1][1], [10.5, 11.5])
    assert np.allclose(read_truth_csv(path, camera="right")[1][1], [[33.2, 78.4]])
    with pytest.raises(InputError, match="choose one"):
        read_truth_csv(path)
    with pytest.raises(InputError, match="no rows of camera 'top'"):
        read_truth_csv(path, camera="top")
