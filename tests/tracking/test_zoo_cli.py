"""``stereotrack eval-trackers``: outputs on a synthetic video and the thesis clip, one-line errors, exit 2."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from photogrammetry.cli import main
from tests.tracking._zoo_helpers import SIZE_PX, scene


@pytest.fixture(scope="module")
def synthetic_video(tmp_path_factory):
    """MJPG video of the moving square (hidden in frames 10-13), its background and a truth file."""
    root = tmp_path_factory.mktemp("zoo_cli")
    frames, boxes, bg = scene(n_frames=20, hidden=range(10, 14))
    video = root / "square.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (bg.shape[1], bg.shape[0]))
    for frame in frames:
        writer.write(frame)
    writer.release()
    cv2.imwrite(str(root / "empty.png"), bg)
    lines = ["frame,u_px,v_px"] + [f"{k}," + ("," if np.isnan(b[0]) else f"{b[0] + SIZE_PX / 2},{b[1] + SIZE_PX / 2}")
                                   for k, b in enumerate(boxes)]
    (root / "truth.csv").write_text("\n".join(lines) + "\n")
    return root, boxes


def test_eval_trackers_writes_tables_plot_and_runs(synthetic_video, capsys):
    root, boxes = synthetic_video
    out = root / "out"
    bbox = ",".join(str(int(v)) for v in boxes[0])
    rc = main(["eval-trackers", str(root / "square.avi"), "--bbox", bbox, "--background", str(root / "empty.png"),
               "--trackers", "pattern,hsv,kcf", "--option", "hsv.min_area_px=100",
               "--option", "simple_background.min_area_px=100", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "speed and inaccuracy vs reference simple_background" in text
    assert sorted(p.name for p in out.iterdir()) == ["abilities.csv", "abilities.md", "accuracy.csv", "accuracy.md",
                                                     "inaccuracy.png", "runs.csv"]
    acc = {r["Tracker"]: r for r in csv.DictReader((out / "accuracy.csv").open())}
    assert set(acc) == {"Simple background", "Pattern matching", "HSV", "KCF"}
    assert float(acc["Pattern matching"]["mean X [px]"]) < 4.0
    ab = {r["Tracker"]: r for r in csv.DictReader((out / "abilities.csv").open())}
    assert ab["HSV"]["Report object lost (ratio of successful detections)"] == "Yes (100.00%)"
    assert ab["Pattern matching"]["Report object lost (ratio of successful detections)"] == "No (0.00%)"
    runs = list(csv.DictReader((out / "runs.csv").open()))
    assert len(runs) == 4 * 19


def test_eval_trackers_against_truth(synthetic_video, capsys):
    root, boxes = synthetic_video
    out = root / "truth_out"
    rc = main(["eval-trackers", str(root / "square.avi"), "--bbox", ",".join(str(int(v)) for v in boxes[0]),
               "--truth", str(root / "truth.csv"), "--trackers", "pattern", "--out", str(out)])
    assert rc == 0
    acc = {r["Tracker"]: r for r in csv.DictReader((out / "accuracy.csv").open())}
    assert set(acc) == {"Pattern matching"} and float(acc["Pattern matching"]["mean X [px]"]) < 1.5
    assert "vs truth" in capsys.readouterr().out
    late = root / "late"
    assert main(["eval-trackers", str(root / "square.avi"), "--start", "5", "--bbox",
                 ",".join(str(int(v)) for v in boxes[5]), "--truth", str(root / "truth.csv"), "--trackers", "pattern",
                 "--out", str(late)]) == 0
    frames = [int(r["frame"]) for r in csv.DictReader((late / "runs.csv").open())]
    assert frames == list(range(6, 20))
    acc = {r["Tracker"]: r for r in csv.DictReader((late / "accuracy.csv").open())}
    assert acc["Pattern matching"]["frames compared"] == "10/14"  # frames 10-13 hidden


def test_rescore_saved_runs_against_another_reference(synthetic_video, capsys):
    root, boxes = synthetic_video
    first = root / "first"
    assert main(["eval-trackers", str(root / "square.avi"), "--bbox", ",".join(str(int(v)) for v in boxes[0]),
                 "--trackers", "pattern,kcf", "--reference", "kcf", "--out", str(first)]) == 0
    again = root / "again"
    assert main(["eval-trackers", "--from-runs", str(first / "runs.csv"), "--reference", "pattern",
                 "--out", str(again)]) == 0
    acc = {r["Tracker"]: r for r in csv.DictReader((again / "accuracy.csv").open())}
    assert acc["Pattern matching"]["mean X [px]"] == "0.00" and float(acc["KCF"]["mean X [px]"]) > 0
    capsys.readouterr()
    assert main(["eval-trackers", "--from-runs", str(first / "runs.csv"), "--reference", "mil",
                 "--out", str(again)]) == 2
    assert "reference tracker 'mil' was not run" in capsys.readouterr().err


def test_median_background_feeds_the_background_trackers(synthetic_video):
    root, boxes = synthetic_video
    out = root / "median"
    assert main(["eval-trackers", str(root / "square.avi"), "--bbox", ",".join(str(int(v)) for v in boxes[0]),
                 "--background", "median", "--trackers", "simple_background,gmm_human", "--reference", "gmm_human",
                 "--option", "simple_background.min_area_px=100", "--out", str(out)]) == 0
    acc = {r["Tracker"]: r for r in csv.DictReader((out / "accuracy.csv").open())}
    assert set(acc) == {"Simple background", "GMM human"}


@pytest.mark.parametrize("extra, message", [
    (["--bbox", "150,100,30,30"], "outside the 160x120 image"),
    (["--bbox", "10,10,0,8"], "zero size"),
    (["--bbox", "10,10,8"], "expected four numbers"),
    (["--bbox", "20,30,32,32", "--trackers", "pattern,warp9"], "unknown or unavailable tracker(s) warp9; available: "),
    (["--bbox", "20,30,32,32", "--option", "pattern=3"], "expected NAME.KEY=VALUE"),
    (["--bbox", "20,30,32,32", "--tracker-bbox", "hsv:1,2,3,4"], "expected NAME=x,y,w,h"),
    ([], "at least one --bbox"),
])
def test_bad_input_is_one_line_and_exit_2(synthetic_video, capsys, extra, message):
    root, _ = synthetic_video
    rc = main(["eval-trackers", str(root / "square.avi"), "--trackers", "pattern", *extra, "--out", str(root / "bad")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("stereotrack: error:") and message in err, err
    assert "hsv" in err or "available" not in message


def test_list_shows_every_tracker_and_why_missing(capsys):
    assert main(["eval-trackers", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("simple_background", "hsv", "pattern", "boosting", "mil", "kcf", "csrt", "tld", "medianflow",
                 "mosse", "dlib"):
        assert name in out
    assert "available" in out


@pytest.mark.shared_data
def test_thesis_clip_all_trackers_run(shared_data, tmp_path, capsys):
    d = shared_data / "thesis_tracker_videos"
    rc = main(["eval-trackers", str(d / "robot.avi"), "--bbox", "239,202,147,139", "--background",
               str(d / "empty.jpg"), "--tracker-bbox", "hsv=345,226,7,28", "--max-frames", "6",
               "--out", str(tmp_path)])
    assert rc == 0
    acc = {r["Tracker"]: r for r in csv.DictReader((tmp_path / "accuracy.csv").open())}
    assert len(acc) >= 10  # 3 of the thesis + 7 OpenCV (+ dlib when installed)
    assert all(r["frames compared"].endswith("/5") for r in acc.values())
    # On the first frames every tracker still sits on the robot (TLD wobbles by ~20 px; HSV follows the
    # battery, ~45 px from the robot's centre). The GMM human tracker needs the robot to move first.
    assert "GMM human" in acc
    for name, row in acc.items():
        if name != "GMM human":
            assert float(row["mean X [px]"]) < (60.0 if name == "HSV" else 30.0), (name, row)


@pytest.mark.slow
@pytest.mark.shared_data
def test_thesis_table_4_2_fast_trackers_reproduce(shared_data, tmp_path):
    """Experiment 2 (orange cap) over the whole clip: the published HSV/Mosse/Pattern numbers come back.

    Thesis Table 4.2: HSV 20.26 ± 2.05 px, Mosse 154.97 ± 121.61, Pattern matching 136.91 ± 182.31.
    """
    d = shared_data / "thesis_tracker_videos"
    assert main(["eval-trackers", str(d / "robot2.avi"), "--bbox", "193,188,168,165", "--background",
                 str(d / "empty2.jpg"), "--tracker-bbox", "hsv=243,232,54,36", "--trackers", "hsv,mosse,pattern",
                 "--out", str(tmp_path)]) == 0
    acc = {r["Tracker"]: r for r in csv.DictReader((tmp_path / "accuracy.csv").open())}
    assert 15.0 < float(acc["HSV"]["mean X [px]"]) < 26.0 and float(acc["HSV"]["sigma X [px]"]) < 6.0
    assert 120.0 < float(acc["Mosse"]["mean X [px]"]) < 190.0
    assert 100.0 < float(acc["Pattern matching"]["mean X [px]"]) < 170.0
