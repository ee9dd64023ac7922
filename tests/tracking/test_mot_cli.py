"""``stereotrack eval-trackers --mot-truth``: people trackers scored with MOTA/IDF1/HOTA against MOT-style boxes."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from photogrammetry.cli import main
from tracking.errors import InputError
from tracking.mot import read_mot_truth


@pytest.fixture(scope="module")
def two_walkers(tmp_path_factory):
    """MJPG video: 30 empty frames, then two upright boxes walking in opposite directions; their MOT truth."""
    root = tmp_path_factory.mktemp("mot_cli")
    rng = np.random.default_rng(1)
    bg = np.clip(110 + rng.normal(0, 3, (240, 320, 3)), 0, 255).astype(np.uint8)
    video = root / "walkers.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 240))
    lines = ["frame,person_id,x_px,y_px,w_px,h_px"]
    for k in range(90):
        img = np.clip(bg.astype(int) + rng.integers(-2, 3, bg.shape), 0, 255).astype(np.uint8)
        if k >= 30:
            for pid, (x, y, col) in {1: (20 + 3 * (k - 30), 60, (30, 30, 200)),
                                     2: (280 - 3 * (k - 30), 150, (200, 60, 20))}.items():
                img[y:y + 60, x:x + 20] = col
                lines.append(f"{k},{pid},{x},{y},20,60")
        writer.write(img)
    writer.release()
    (root / "gt.csv").write_text("\n".join(lines) + "\n")
    return root


def test_mot_mode_writes_scores_of_both_people_trackers(two_walkers, capsys):
    out = two_walkers / "eval"
    assert main(["eval-trackers", str(two_walkers / "walkers.avi"), "--mot-truth", str(two_walkers / "gt.csv"),
                 "--out", str(out)]) == 0
    rows = {r["tracker"]: r for r in csv.DictReader((out / "mot.csv").open())}
    assert set(rows) == {"stereotrack", "plain_mog2"}
    for r in rows.values():
        assert -1 <= float(r["MOTA"]) <= 1 and 0 <= float(r["IDF1"]) <= 1 and 0 <= float(r["HOTA"]) <= 1
        assert float(r["frames/s"]) > 0
    # two well separated walkers on a clean background: the baseline finds both for most of their walk
    assert float(rows["plain_mog2"]["recall"]) > 0.7
    assert "MOTA" in capsys.readouterr().out


def test_mot_mode_rejects_unknown_tracker(two_walkers, capsys):
    assert main(["eval-trackers", str(two_walkers / "walkers.avi"), "--mot-truth", str(two_walkers / "gt.csv"),
                 "--trackers", "csrt", "--out", str(two_walkers / "x")]) == 2
    assert "unknown people tracker" in capsys.readouterr().err


def test_read_mot_truth(tmp_path):
    p = tmp_path / "gt.csv"
    p.write_text("frame,person_id,x_px,y_px,w_px,h_px\n0,1,1,2,3,4\n3,2,1,2,3,4\n")
    t = read_mot_truth(p, start=1)
    assert len(t) == 1 and t.frame[0] == 3 and t.track_id[0] == 2
    (tmp_path / "bad.csv").write_text("frame,id,u_px\n0,1,2\n")
    with pytest.raises(InputError, match="missing"):
        read_mot_truth(tmp_path / "bad.csv")
