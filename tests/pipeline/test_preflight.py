"""Preflight: every input is read before the long stages, so a mistake costs seconds, not the tracking."""

from __future__ import annotations

from pathlib import Path

import pytest

from photogrammetry.cli import main
from photogrammetry.scene import cached_render
from tests.pipeline.test_bad_input import base_project, dump_toml


@pytest.fixture(scope="module")
def scene() -> Path:
    return Path(cached_render("paper-track2", 1, 5.0, supersample=1, size=(640, 480)).root).resolve()


def _project(tmp_path: Path, scene: Path, change) -> Path:
    data = base_project(scene)
    change(data, tmp_path)
    path = tmp_path / "project.toml"
    path.write_text(dump_toml(data))
    return path


def test_a_corrupt_video_stops_the_run_before_any_stage(tmp_path: Path, scene: Path, capsys):
    def corrupt(data, folder):
        (folder / "right.avi").write_bytes(b"RIFF" + bytes(range(256)) * 40)
        data["cameras"]["right"]["video"] = str(folder / "right.avi")

    project = _project(tmp_path, scene, corrupt)
    assert main(["run", str(project), "--out", str(tmp_path / "out")]) == 2
    assert "right.avi" in capsys.readouterr().err
    out = tmp_path / "out"
    assert not out.exists() or not [p.name for p in out.iterdir() if p.is_dir()]  # not even the calibration ran


def test_check_refuses_greek_grid_declared_as_utm_and_names_the_output_crs(tmp_path: Path, scene: Path, capsys):
    def greek(data, folder):
        data["control"]["points"] = str(scene / "gcp" / "gcp_egsa87.csv")
        data["control"]["crs"] = "EPSG:32634"

    project = _project(tmp_path, scene, greek)
    assert main(["check", str(project)]) == 2
    err = capsys.readouterr().err.strip()
    assert "gcp_egsa87.csv" in err and "recorded 26" in err  # 264 km in #21's case
    assert "read as EPSG:2100, the [output] crs: is [control] crs EPSG:32634 wrong?" in err
    assert main(["check", str(_project(tmp_path, scene, lambda d, f: None))]) == 0
