"""The georef stage's RTK part (#21): a comparison that cannot be made (clock offset undetermined) leaves the
rest of the stage standing, is a warning, and is recorded with its reason where the summary and the report
read it; ``[gnss] clock_offset_s`` skips the estimation."""

from __future__ import annotations

import json
import logging
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.config import GnssSection, load_config
from photogrammetry.pipeline import stage_georef
from photogrammetry.pipeline.runner import RunSummary
from photogrammetry.pipeline.summary import summary_lines
from photogrammetry.points import Trajectory

sys.path.insert(0, str(Path(__file__).parent))
from _georef_helpers import ATHENS, nmea_lines, write_lines  # noqa: E402

START = 1_700_000_000.0
TRUE_S = START + 0.7  # t_log - t_video


def _straight(t: np.ndarray) -> np.ndarray:
    """A straight walk at 1.3 m/s: the clock offset is not in it (without the horizontal offsets known)."""
    return np.column_stack([1.3 * t, 0.5 * t, np.ones(t.size)])


@pytest.fixture
def job(tmp_path, toy_config):
    t = np.arange(0.0, 8.0, 0.2)
    traj = Trajectory(1, t, np.arange(t.size), _straight(t), np.tile(np.eye(3) * 4e-4, (t.size, 1, 1)),
                      np.full(t.size, 2))
    t_log = np.round(TRUE_S + np.arange(-1.0, 10.0, 0.1), 2)
    log = write_lines(tmp_path / "rtk.nmea", nmea_lines(t_log, ATHENS.geodetic_from_enu(
        _straight(t_log - TRUE_S) + [0.0, 0.0, 0.8])))
    return replace(toy_config, gnss=GnssSection(log=log)), [traj], tmp_path / "georef" / "rtk"


def test_an_undetermined_clock_offset_is_a_recorded_warning_not_an_error(job, caplog):
    config, trajs, out = job
    with caplog.at_level(logging.WARNING):
        info = stage_georef._rtk(config, out, trajs, ATHENS)
    assert info["status"] == "failed" and "clock offset undetermined" in info["reason"]
    assert "[gnss] clock_offset_s" in info["reason"]
    recorded = json.loads((out / "rtk_comparison.json").read_text())
    assert recorded["status"] == "failed" and recorded["clock"]["status"] == "undetermined"
    assert recorded["clock"]["candidates"]  # what the search found, for the reader
    assert any("RTK comparison not done" in r.getMessage() for r in caplog.records if r.levelname == "WARNING")
    geo = out.parent
    (geo / "georef.json").write_text(json.dumps({"georeferenced": True, "rtk": info}))
    lines = summary_lines(geo.parent, RunSummary(actions={}, seconds=0.0))
    assert any(line.startswith("vs RTK: NOT compared: ") and "undetermined" in line for line in lines)


def test_tracks_of_one_epoch_each_are_a_recorded_warning_not_an_error(job, caplog):
    """A run stopped early (live mode's Ctrl-C) may leave tracks of one epoch: nothing moves to time the log by."""
    config, trajs, out = job
    one = [Trajectory(k, trajs[0].t_s[k:k + 1], trajs[0].frame[k:k + 1], trajs[0].xyz_m[k:k + 1],
                      trajs[0].cov_m2[k:k + 1], trajs[0].n_views[k:k + 1]) for k in range(3)]
    with caplog.at_level(logging.WARNING):
        info = stage_georef._rtk(config, out, one, ATHENS)
    assert info["status"] == "failed" and "two or more epochs" in info["reason"]
    assert json.loads((out / "rtk_comparison.json").read_text())["status"] == "failed"


def test_a_known_clock_offset_is_used_as_given(job):
    config, trajs, out = job
    config = replace(config, gnss=replace(config.gnss, clock_offset_s=TRUE_S))
    info = stage_georef._rtk(config, out, trajs, ATHENS)
    assert info["status"] == "compared" and info["clock_offset_source"] == "given"
    assert info["clock_offset_s"] == TRUE_S and info["horizontal"]["rmse_m"] < 0.005
    assert info["video_start_utc"] == "2023-11-14T22:13:20.700Z"  # t_log of video t = 0, on the log's clock
    geo = out.parent
    (geo / "georef.json").write_text(json.dumps({"georeferenced": True, "rtk": info}))
    line = next(x for x in summary_lines(geo.parent, RunSummary(actions={}, seconds=0.0)) if x.startswith("vs RTK"))
    assert "video t = 0 at 2023-11-14T22:13:20.700Z UTC (given)" in line


def test_clock_offset_s_and_position_bias_sigma_m_are_read_from_the_project(tmp_path):
    """The template documents both keys; set, they load (an offset of 0 included); a bias σ ≤ 0 is refused."""
    template = (Path(stage_georef.__file__).parents[1] / "project_template.toml").read_text()
    assert "# clock_offset_s =" in template and "# position_bias_sigma_m =" in template
    files = {"video/left.avi", "video/right.avi", "calib/left/a.png", "calib/right/a.png", "rtk/rtk.nmea"}
    for rel in files:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(b"x")
    base = ('[project]\nname = "t"\noutput = "out"\n[board]\nspec = "chessboard:9x6:80mm"\n'
            '[cameras.left]\nvideo = "video/left.avi"\ncalibration = "calib/left/*.png"\n'
            '[cameras.right]\nvideo = "video/right.avi"\ncalibration = "calib/right/*.png"\n'
            '[gnss]\nlog = "rtk/rtk.nmea"\n')
    for extra, offset, bias in (("", None, None), ("clock_offset_s = 0\n", 0.0, None),
                                ("clock_offset_s = 1402567200.35\nposition_bias_sigma_m = 0.05\n", 1402567200.35,
                                 0.05)):
        (tmp_path / "project.toml").write_text(base + extra)
        gnss = load_config(tmp_path / "project.toml").gnss
        assert gnss.clock_offset_s == offset and gnss.position_bias_sigma_m == bias
    (tmp_path / "project.toml").write_text(base + "position_bias_sigma_m = 0\n")
    with pytest.raises(Exception, match=r"position_bias_sigma_m = 0.*must be positive"):
        load_config(tmp_path / "project.toml")
