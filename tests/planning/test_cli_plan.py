"""``stereotrack plan`` end to end on a tiny rig, from a rig description and from camera files; bad input."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from photogrammetry.cameras_io.opencv_fs import write_opencv
from photogrammetry.cli import main
from photogrammetry.planning.defaults import pixel_noise, track_model
from photogrammetry.planning.grid import Person, ground_point, predict
from photogrammetry.planning.outputs import COLUMNS
from tests.planning._rig import rig_site, write_rig

ARGS = ["--fps", "10", "--sigma-px", "1", "--extent", "-2,2,9,11", "--cell-m", "1", "--track-s", "2"]


def _rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_plan_from_a_rig_writes_the_grid_the_sidecar_and_the_map(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", "--rig", str(write_rig(tmp_path)), *ARGS, "--out", str(out)]) == 0
    assert "8 cells of 1 m: 8 seen wholly by 2+ cameras" in capsys.readouterr().out
    rows = _rows(out / "plan.csv")
    assert tuple(rows[0]) == COLUMNS and len(rows) == 8
    side = json.loads((out / "plan.json").read_text())
    assert side["frame"] == "rig east-north-up" and side["unit"] == "m" and side["fps"] == 10.0
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # each row is the library's prediction at its cell (the defaults with ARGS)
    site = rig_site(tmp_path)
    r = rows[5]
    X = ground_point(site, float(r["e_m"]), float(r["n_m"]), 1.60)
    np.testing.assert_allclose(X, [float(r["e_m"]), float(r["n_m"]), float(r["u_m"])], atol=1e-3)
    assert r["cameras_wholly"] == "+".join(n for n in ("left", "right")) and r["n_cameras"] == "2"
    white, motion = predict(site, X, ("left", "right"), pixel_noise(1.0), track_model(site, 10.0, 2.0))
    np.testing.assert_allclose([float(r["sigma_e_m"]), float(r["sigma_n_m"]), float(r["sigma_u_m"])],
                               np.sqrt(np.diag(white)), atol=1e-5)
    np.testing.assert_allclose([float(r["sigma_e_motion_m"]), float(r["sigma_n_motion_m"])],
                               np.sqrt(np.diag(motion))[:2], atol=1e-5)


def test_camera_files_give_the_same_plan_as_the_rig(tmp_path):
    site = rig_site(tmp_path)
    cams = []
    for cam in site.cameras:
        write_opencv(tmp_path / f"{cam.name}.yml", cam)
        cams += ["--camera", f"{cam.name}={tmp_path / (cam.name + '.yml')}"]
    assert main(["plan", *cams, *ARGS, "--out", str(tmp_path / "a")]) == 0
    assert main(["plan", "--rig", str(tmp_path / "rig.toml"), *ARGS, "--out", str(tmp_path / "b")]) == 0
    a, b = _rows(tmp_path / "a" / "plan.csv"), _rows(tmp_path / "b" / "plan.csv")
    assert [r["cameras_wholly"] for r in a] == [r["cameras_wholly"] for r in b]
    np.testing.assert_allclose([float(r["sigma_h_motion_m"]) for r in a], [float(r["sigma_h_motion_m"]) for r in b],
                               rtol=1e-6)


def test_person_box_decides_who_sees_the_cell(tmp_path):
    """A taller person is clipped sooner: the count of wholly seen cells can only fall."""
    site = rig_site(tmp_path)
    es, ns = np.arange(-8.0, 8.0, 0.5), np.arange(4.0, 20.0, 0.5)
    from photogrammetry.planning.grid import wholly_visible

    def count(person):
        return sum(len(wholly_visible(site, e, n, person)) for e in es for n in ns)

    assert count(Person(1.6, 2.2, 0.5)) < count(Person(1.6, 1.75, 0.5))


@pytest.mark.parametrize("extra, message", [
    (["--fps", "0"], "--fps 0.0: must be > 0"),
    (["--extent", "1,2,3"], "--extent"),
    (["--extent", "2,1,3,4"], "E0 < E1"),
    (["--check-trajectory"], "needs --project"),
    (["--sigma-px", "-1"], "--sigma-px -1.0: must be > 0"),
    (["--sigma-px", "0"], "--sigma-px 0.0: must be > 0"),
])
def test_bad_arguments_are_one_line_and_exit_2(tmp_path, capsys, extra, message):
    args = ["plan", "--rig", str(write_rig(tmp_path)), "--fps", "10", "--extent", "-2,2,9,11", "--out",
            str(tmp_path / "p")]
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("stereotrack: error:") and message in err and "\n" not in err


def test_no_frame_rate_for_a_rig_asks_for_fps(tmp_path, capsys):
    assert main(["plan", "--rig", str(write_rig(tmp_path)), "--out", str(tmp_path / "p")]) == 2
    assert "--fps" in capsys.readouterr().err


def test_a_project_folder_without_the_adjust_stage_names_the_missing_file(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    assert main(["plan", "--project", str(tmp_path / "run"), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "poses.json" in err and "stereotrack run" in err


def test_no_camera_sees_anything_says_so(tmp_path, capsys):
    path = write_rig(tmp_path, """
[cameras.up]
size_px = [640, 480]
f_px = 500.0
position_m = [0.0, 0.0, 2.0]
look_at_m = [0.0, 10.0, 8.0]
""")
    assert main(["plan", "--rig", str(path), "--fps", "10", "--out", str(tmp_path / "p")]) == 2
    assert "no camera sees a standing person wholly" in capsys.readouterr().err
