"""The whole job with three cameras and with one, on small renders of the presets, through the CLI."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from photogrammetry.cli import main
from photogrammetry.pipeline.demo import score_against_truth
from photogrammetry.scene import render_scene


def _trajectory_rows(out: Path) -> list[dict]:
    with (out / "georef" / "trajectory.csv").open() as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def three(tmp_path_factory) -> tuple[Path, Path]:
    """The three-cameras preset (clocks 0 / +37 / −61 ms, no timestamps) with the offsets stated in the project:
    too short a clip to estimate them (6 s), so the test is of N cameras and of ``time_offset_s``."""
    root = tmp_path_factory.mktemp("scene") / "three-cameras"
    render_scene("three-cameras", 0, 6.0, root, supersample=1, size=(480, 360))
    truth = json.loads((root / "truth" / "cameras.json").read_text())["clock"]["offsets_s"]
    text = (root / "project.toml").read_text()
    for name in ("right", "third"):
        text = text.replace(f'video = "video/{name}.avi"\n',
                            f'video = "video/{name}.avi"\ntime_offset_s = {truth[name]!r}\n')
    (root / "project.toml").write_text(text)
    out = tmp_path_factory.mktemp("job") / "out"
    assert main(["run", str(root / "project.toml"), "--out", str(out)]) == 0
    return root, out


def test_three_cameras_give_three_view_epochs_with_the_given_offsets(three):
    root, out = three
    assoc = json.loads((out / "observe" / "association.json").read_text())
    assert assoc["reference_camera"] == "left" and set(assoc["cameras"]) == {"right", "third"}
    assert assoc["clocks"] == {"right": None, "third": None}  # given, not estimated
    poses = json.loads((out / "adjust" / "poses.json").read_text())
    assert set(poses["cameras"]) == {"left", "right", "third"}
    views = [int(r["n_views"]) for r in _trajectory_rows(out)]
    assert sum(v == 3 for v in views) >= 10
    score = score_against_truth(root, out)
    assert score["overall"]["rmse_horizontal_m"] < 0.05


@pytest.fixture(scope="module")
def one(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("scene") / "one-camera"
    render_scene("one-camera", 0, 6.0, root, supersample=1, size=(480, 360))
    out = tmp_path_factory.mktemp("job") / "out"
    assert main(["run", str(root / "project.toml"), "--out", str(out)]) == 0
    return root, out


def test_one_camera_positions_every_frame_from_the_measured_height(one):
    root, out = one
    assoc = json.loads((out / "observe" / "association.json").read_text())
    assert list(assoc["track_heights"]) and assoc["pairs"] == []
    rows = _trajectory_rows(out)
    assert rows and all(int(r["n_views"]) == 1 for r in rows)
    score = score_against_truth(root, out)
    overall = score["overall"]
    assert overall["n"] >= 0.8 * 60  # a position in (nearly) every frame of the person in view
    assert overall["rmse_horizontal_m"] < 0.5
    assert 0.2 < overall["nees_per_dof_horizontal"] < 5
