"""``stereotrack live`` end to end on the small rendered scene: streams in, JSON lines out, the run's artifacts from
the live estimates, and the batch re-run of the recorded frames agreeing with them."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import cv2
import pytest

from photogrammetry.cli import main


@pytest.fixture(scope="module")
def project(good: Path) -> Path:
    """The project file of the finished run ``good`` (its folder holds both)."""
    return good.parent / "project.toml"


@pytest.fixture(scope="module")
def live(project: Path, good: Path, tmp_path_factory) -> tuple[Path, list[str]]:
    out = tmp_path_factory.mktemp("live") / "out"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["live", str(project), "--run", str(good), "--out", str(out), "--fast", "--no-page"])
    assert code == 0
    return out, buffer.getvalue().splitlines()


def test_every_epoch_is_a_json_line_with_georeferenced_positions(live, scene: Path):
    out, lines = live
    messages = [json.loads(line) for line in lines if line.startswith("{")]
    frames = int(cv2.VideoCapture(str(scene / "video" / "left.avi")).get(cv2.CAP_PROP_FRAME_COUNT))
    assert len(messages) == frames  # one per frame of the reference camera: none dropped
    positions = [p for m in messages for p in m["positions"]]
    assert len(positions) > 0.3 * frames
    for p in positions:
        assert p["lat"] is not None and p["lon"] is not None and p["sigma_h_m"] > 0
        assert len(p["cov_en_m2"]) == 2 and p["cameras"]
    summary = json.loads((out / "live.json").read_text())
    assert all(cam["frames"] == frames and cam["lost_frames"] == 0 for cam in summary["streams"].values())
    assert summary["latency_ms"]["n"] == frames


def test_the_live_run_writes_the_artifacts_of_a_run(live):
    out, _ = live
    for name in ("trajectory.csv", "trajectory.geojson", "trajectory.kml", "trajectory.gpx", "trajectory_local.csv"):
        assert (out / "georef" / name).stat().st_size > 0, name
    assert (out / "report" / "report.html").stat().st_size > 0
    assert (out / "positions.jsonl").read_text().count("\n") == json.loads((out / "live.json").read_text())["epochs"]
    for camera in ("left", "right"):
        assert cv2.VideoCapture(str(out / "recorded" / f"{camera}.avi")).read()[0]


def test_the_final_live_trajectory_is_within_the_batch_sigma(live):
    out, lines = live
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["matched"] >= 0.8 * comparison["live_epochs"] > 0
    # causal: no epoch before the association has seen a pair agree, none before the tracker confirmed the person
    assert comparison["live_epochs"] >= 0.5 * comparison["batch_epochs"]
    assert comparison["within_batch_sigma"] >= 0.9, comparison
    assert any("within the batch's 1 sigma" in line for line in lines)


def test_live_needs_a_finished_run_and_says_which_command(project: Path, tmp_path: Path, capsys):
    assert main(["live", str(project), "--run", str(tmp_path / "nothing"), "--fast", "--no-page"]) == 2
    err = capsys.readouterr().err
    assert "stereotrack run" in err and "live mode needs a finished run" in err


@pytest.mark.parametrize("source, expected", [("left", "NAME=URL_OR_FILE"), ("front=x.avi", "not in")])
def test_a_bad_source_is_refused_in_one_line(project: Path, good: Path, tmp_path: Path, capsys, source, expected):
    code = main(["live", str(project), "--run", str(good), "--out", str(tmp_path / "o"), "--source", source,
                 "--fast", "--no-page"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0]


def test_a_missing_stream_file_names_it(project: Path, good: Path, tmp_path: Path, capsys):
    code = main(["live", str(project), "--run", str(good), "--out", str(tmp_path / "o"), "--source",
                 f"left={tmp_path / 'absent.avi'}", "--fast", "--no-page"])
    assert code == 2
    assert "absent.avi" in capsys.readouterr().err

