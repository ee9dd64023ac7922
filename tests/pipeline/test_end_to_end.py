"""The whole job on a small rendered scene, through the CLI, as a user runs it: outputs, resume, report."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.cli import main
from photogrammetry.commands.demo import PRESET_NAMES
from photogrammetry.pipeline import STAGE_NAMES
from photogrammetry.pipeline.demo import score_against_truth
from photogrammetry.scene import PRESETS, render_scene

OUTPUTS = ("georef/trajectory.csv", "georef/trajectory.geojson", "georef/trajectory.kml", "georef/trajectory.gpx",
           "georef/trajectory.meta.json", "report/report.html", "report/report.json", "adjust/qc.json",
           "calibrate/left.json", "calibrate/stereo.json", "track/tracks_left.csv", "observe/observations.csv")


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("scene") / "paper-track2"
    render_scene("paper-track2", 1, 5.0, root, supersample=1, size=(640, 480))
    # a steep chessboard view too small to detect is skipped, as a user would: the scene's project says so
    assert "skip_missing = true" in (root / "project.toml").read_text()
    return root


@pytest.fixture(scope="module")
def job(scene: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("job") / "out"
    assert main(["run", str(scene / "project.toml"), "--out", str(out)]) == 0
    return out


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_run_writes_every_output(job: Path):
    for rel in OUTPUTS:
        assert (job / rel).is_file(), rel
    assert (job / "stereotrack.log").read_text().count("stage report: done") == 1
    header = (job / "georef/trajectory.csv").read_text().splitlines()[0].split(",")
    for col in ("track_id", "frame", "t_s", "lat_deg", "lon_deg", "h_ell_m", "e_m", "n_m", "u_m", "sigma_e_m",
                "sigma_n_m", "sigma_u_m", "n_views", "easting_m", "northing_m"):
        assert col in header


def test_rerun_skips_every_stage_and_keeps_outputs_identical(job: Path, scene: Path, capsys):
    before = {rel: digest(job / rel) for rel in OUTPUTS}
    assert main(["run", str(scene / "project.toml"), "--out", str(job)]) == 0
    out = capsys.readouterr().out
    assert all(f"{name} skipped" in out for name in STAGE_NAMES)
    assert {rel: digest(job / rel) for rel in OUTPUTS} == before


def test_redo_from_adjust_reproduces_the_same_trajectory(job: Path, scene: Path, capsys):
    before = digest(job / "georef/trajectory.csv")
    assert main(["run", str(scene / "project.toml"), "--out", str(job), "--from", "adjust"]) == 0
    out = capsys.readouterr().out
    assert "track skipped" in out and "adjust ran" in out
    assert digest(job / "georef/trajectory.csv") == before


def test_positions_are_scored_against_the_scene_truth(job: Path, scene: Path):
    acc = score_against_truth(scene, job)
    two_view = acc["seen_by_2"]
    assert two_view["n"] >= 10
    # A gross-failure guard at 640x480 (the accuracy targets are measured on full-size renders by the demo).
    assert two_view["rmse_horizontal_m"] < 0.25


def test_report_json_numbers_trace_to_the_artifacts(job: Path):
    report = json.loads((job / "report/report.json").read_text())
    qc = json.loads((job / "adjust/qc.json").read_text())
    assert report["adjustment"]["network"] == qc["network"]
    georef = json.loads((job / "georef/georef.json").read_text())
    assert report["georef"]["accuracy"] == georef["accuracy"]


def test_report_loads_in_headless_chromium(job: Path, chromium):
    dom, console = chromium(job / "report/report.html")
    assert console == []
    figures = int(re.search(r'data-figures="(\d+)"', dom).group(1))
    assert figures >= 3
    assert re.search(r'data-figures-decoded="(\d+)"', dom).group(1) == str(figures)
    for anchor in ("calibration", "adjustment", "accuracy", "trajectory"):
        assert f'id="{anchor}"' in dom


def test_demo_command_lists_every_preset():
    assert sorted(PRESET_NAMES) == sorted(PRESETS)


def test_the_marking_page_reviews_the_run(job: Path, scene: Path):
    """The review draws each mark's residual through the adjusted camera (px), the trajectory over each frame and
    a plan view; the residuals are the adjustment's (small), the trajectory inside the image."""
    from photogrammetry.config import load_config
    from photogrammetry.marking.session import MarkingSession

    review = MarkingSession(load_config(scene / "project.toml"), job).review()
    assert review["available"]
    for name in ("left", "right"):
        cam = review["cameras"][name]
        res = [(r["du"], r["dv"]) for r in cam["residuals"]]
        assert len(res) >= 6 and np.sqrt(np.mean(np.sum(np.square(res), axis=1))) < 1.0
        uv = np.array(cam["trajectory_px"])
        assert len(uv) and np.all((uv > -50) & (uv < 700))
    assert {p["role"] for p in review["points"]} == {"control", "check"}
    assert all(len(cam["trajectory_px"]) == len(review["trajectory_en_m"]) for cam in review["cameras"].values())
