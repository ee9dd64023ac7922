"""Project file: the documented keys load, round-trip, and every mistake names file and key."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import textwrap
from pathlib import Path

import pytest

from photogrammetry.cli import main
from photogrammetry.config import config_from_dict, config_to_toml, load_config
from photogrammetry.errors import InputError

REFERENCE = textwrap.dedent(
    """\
    [project]
    name = "courtyard"
    output = "out"                          # folder for every artifact and report
    [board]
    spec = "chessboard:9x6:80mm"            # inner corners and square size
    [cameras.left]
    video = "video/left.avi"
    calibration = "calib/left/*.png"        # image glob, a video, or a calibration file
    [cameras.right]
    video = "video/right.avi"
    calibration = "calib/right/*.png"
    [stereo]
    pairs_left = "calib/stereo/left_*.png"  # synchronized pairs seen by the installed rig
    pairs_right = "calib/stereo/right_*.png"
    timestamps = "video/timestamps.csv"     # optional: frame,t_left,t_right (seconds)
    [control]
    points = "gcp/gcp_wgs84.csv"            # id + coordinates + sigma + role (control|check)
    crs = "EPSG:4979"
    marks = "gcp/gcp_pixels.csv"            # id,camera,u,v[,frame]
    [gnss]
    log = "rtk/rtk.nmea"                    # optional
    [output]
    crs = "EPSG:2100"                       # optional extra output CRS
    """
)
FILES = (
    "video/left.avi", "video/right.avi", "calib/left/a.png", "calib/right/a.png", "calib/stereo/left_0.png",
    "calib/stereo/right_0.png", "video/timestamps.csv", "gcp/gcp_wgs84.csv", "gcp/gcp_pixels.csv", "rtk/rtk.nmea",
)


VALID_TEXT = {  # `check` reads these: a small valid site near Athens
    "gcp/gcp_wgs84.csv": "id,lat,lon,h,sigma_xy,sigma_z,role\nT01,37.97811,23.78302,236.0,0.005,0.008,control\n"
                         "T02,37.97809,23.78306,236.0,0.005,0.008,control\nT03,37.97815,23.78309,236.2,0.005,0.008,"
                         "control\nT04,37.97803,23.78300,236.1,0.005,0.008,check\n",
    "gcp/gcp_pixels.csv": "id,camera,u,v\nT01,left,10,20\nT02,right,30,40\n",
    "video/timestamps.csv": "frame,t_left,t_right\n0,0.0,0.002\n1,0.04,0.042\n",
    "rtk/rtk.nmea": "$GPGGA,100000.00,3758.68702923,N,02346.97956958,E,4,14,0.7,201.7910,M,36.0000,M,1.0,0001*44\n",
}


def _video(path: Path) -> None:
    """A 3-frame MJPG video (`check` opens each video and decodes a frame)."""
    import cv2
    import numpy as np

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for k in range(3):
        writer.write(np.full((48, 64, 3), 40 * k, np.uint8))
    writer.release()


@pytest.fixture
def job(tmp_path: Path) -> Path:
    for rel in FILES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(VALID_TEXT.get(rel, "x").encode())
        if rel.endswith(".avi"):
            _video(tmp_path / rel)
    (tmp_path / "project.toml").write_text(REFERENCE)
    return tmp_path


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the CLI in-process (the subprocess entry point is tested in test_cli.py)."""
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        os.chdir(old)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def test_reference_project_file_is_accepted_with_paths_resolved(job: Path):
    config = load_config(job / "project.toml")
    assert config.project.name == "courtyard"
    assert config.project.output == job.resolve() / "out"
    assert config.cameras["left"].video == job.resolve() / "video/left.avi"
    assert config.cameras["left"].calibration_kind() == "images"
    assert config.cameras["right"].calibration_images() == [job.resolve() / "calib/right/a.png"]
    assert config.control.crs == "EPSG:4979" and config.output.crs == "EPSG:2100"
    assert config.camera_names == ("left", "right")
    assert config.adjustment.mode == "two-stage"  # documented default


def test_config_round_trip(job: Path):
    config = load_config(job / "project.toml")
    text = config_to_toml(config)
    (job / "again.toml").write_text(text)
    again = load_config(job / "again.toml")
    assert {k: v for k, v in again.__dict__.items() if k != "source"} == {
        k: v for k, v in config.__dict__.items() if k != "source"
    }


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t + "\n[extra]\nfoo = 1\n", "unknown section [extra]"),
        (lambda t: t.replace('crs = "EPSG:2100"', 'crs = "EPSG:2100"\ncolour = "red"'), "unknown key 'colour'"),
        (lambda t: t.replace('name = "courtyard"', "name = 12"), "[project] name must be a string"),
        (lambda t: t.replace('video = "video/left.avi"', 'video = "video/nope.avi"'), "video file not found"),
        (lambda t: t.replace('"calib/left/*.png"', '"calib/none/*.png"'), "no image matches"),
        (lambda t: t.replace('[board]\nspec = "chessboard:9x6:80mm"', "[board]"), "missing the key 'spec'"),
        (lambda t: t + "\n[adjustment]\nmode = \"magic\"\n", "expected one of"),
        (lambda t: t + "\n[tracking]\nbackground_scale = 2.5\n", "must be an integer"),
        (lambda t: t.replace("[project]", "[project"), "not valid TOML"),
        (lambda t: t.replace("[gnss]\n", "[gnss]\nantenna_horizontal_sigma_m = 0\n"), "it must be positive"),
    ],
)
def test_bad_config_is_one_line_error_exit_2(job: Path, edit, message):
    (job / "bad.toml").write_text(edit(REFERENCE))
    with pytest.raises(InputError, match=None) as info:
        load_config(job / "bad.toml")
    assert message in str(info.value) and str(job / "bad.toml") in str(info.value)
    result = cli("check", str(job / "bad.toml"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in result.stderr


def test_missing_project_file_through_cli(tmp_path: Path):
    result = cli("check", str(tmp_path / "nope.toml"))
    assert result.returncode == 2 and "stereotrack init" in result.stderr


def test_relative_paths_resolve_against_project_folder_not_cwd(job: Path, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("cwd")
    result = cli("check", str(job / "project.toml"), cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    assert str(job.resolve() / "out") in result.stdout


def test_one_camera_loads_and_none_is_refused(job: Path):
    tomllib = __import__("tomllib")
    text = REFERENCE.split("[cameras.right]")[0] + "[stereo]" + REFERENCE.split("[stereo]")[1]
    data = tomllib.loads(text)
    with pytest.raises(InputError, match=r"\[stereo\] calibration pairs relate the first two cameras"):
        config_from_dict(data, job / "project.toml")  # stereo pairs with one camera: which to remove
    data["stereo"] = {k: v for k, v in data["stereo"].items() if not k.startswith("pairs_")}
    config = config_from_dict(data, job / "project.toml")
    assert config.camera_names == ("left",) and config.stereo.pairs_left is None
    data["cameras"] = {}
    with pytest.raises(InputError, match="one table per camera"):
        config_from_dict(data, job / "project.toml")


def test_init_writes_a_template_that_check_understands(tmp_path: Path):
    result = cli("init", str(tmp_path / "job"))
    assert result.returncode == 0, result.stderr
    template = (tmp_path / "job" / "project.toml").read_text()
    for key in ("[project]", "[board]", "[cameras.left]", "[control]", "[gnss]", "[output]", "marks ="):
        assert key in template
    # The template is valid TOML whose only problem is the files the user still has to supply.
    result = cli("check", str(tmp_path / "job" / "project.toml"))
    assert result.returncode == 2 and "not found" in result.stderr
    assert cli("init", str(tmp_path / "job")).returncode == 2  # refuses to overwrite


def test_the_clock_estimate_is_on_only_without_timestamps_and_can_be_switched_off(job: Path):
    """The observe stage estimates the right camera's clock only without a timestamps file, unless switched off;
    the switch reaches the stage's settings, so changing it re-runs the stage."""
    from photogrammetry.pipeline import stage_observe

    def estimate(text: str) -> bool:
        (job / "project.toml").write_text(text)
        return stage_observe.settings(load_config(job / "project.toml"))["estimate_time_offset"]

    line = 'timestamps = "video/timestamps.csv"'
    assert line in REFERENCE
    assert estimate(REFERENCE) is False
    without = "\n".join(r for r in REFERENCE.splitlines() if not r.startswith(line)) + "\n"
    assert estimate(without) is True
    assert estimate(without.replace("[stereo]\n", "[stereo]\nestimate_time_offset = false\n")) is False
