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


def _render_and_run(preset: str, tmp_path_factory, edit=None) -> tuple[Path, Path]:
    """A 6 s, 480x360 render of ``preset`` (its project.toml text passed through ``edit`` with the scene's folder),
    run through the CLI; (scene folder, output folder)."""
    root = tmp_path_factory.mktemp("scene") / preset
    render_scene(preset, 0, 6.0, root, supersample=1, size=(480, 360))
    if edit is not None:
        (root / "project.toml").write_text(edit(root, (root / "project.toml").read_text()))
    out = tmp_path_factory.mktemp("job") / "out"
    assert main(["run", str(root / "project.toml"), "--out", str(out)]) == 0
    return root, out


def _given_offsets(root: Path, text: str) -> str:
    """The scene's true clock offsets stated as each camera's ``time_offset_s``."""
    truth = json.loads((root / "truth" / "cameras.json").read_text())["clock"]["offsets_s"]
    for name in ("right", "third"):
        line = f'video = "video/{name}.avi"\n'
        text = text.replace(line, f"{line}time_offset_s = {truth[name]!r}\n")
    return text


@pytest.fixture(scope="module")
def three(tmp_path_factory) -> tuple[Path, Path]:
    """The three-cameras preset (clocks 0 / +37 / −61 ms, no timestamps) with the offsets stated in the project:
    too short a clip to estimate them (6 s), so the test is of N cameras and of ``time_offset_s``."""
    return _render_and_run("three-cameras", tmp_path_factory, _given_offsets)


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


def test_live_mode_runs_over_three_cameras(three, tmp_path: Path):
    """Live mode over the three cameras of that run (the association's merged ids are its person numbers)."""
    root, out = three
    live = tmp_path / "live"
    assert main(["live", str(root / "project.toml"), "--run", str(out), "--out", str(live), "--fast", "--no-page",
                 "--no-record", "--quiet"]) == 0
    rows = [json.loads(line) for line in (live / "positions.jsonl").read_text().splitlines()]
    cameras = [p["cameras"] for r in rows for p in r["positions"]]
    assert sum(len(c) == 3 for c in cameras) >= 10


@pytest.fixture(scope="module")
def one(tmp_path_factory) -> tuple[Path, Path]:
    return _render_and_run("one-camera", tmp_path_factory)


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
