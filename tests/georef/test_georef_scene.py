"""Demo scene: the RTK clock offset and the antenna's vertical lever arm recovered from the rendered scene's
``rtk/rtk.nmea`` against its truth (the tracked point = the head top, 1 cm noise added)."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from georef.gnss.nmea import read_nmea
from georef.local_frame import LocalFrame
from georef.rtk_compare import compare_trajectory
from photogrammetry.points import Trajectory

writer = pytest.importorskip("photogrammetry.scene.writer")
truth_mod = pytest.importorskip("photogrammetry.scene.truth")


@pytest.fixture(scope="module")
def scene():
    folder = writer.cached_render("paper-track1", 1, 12.0, supersample=1, size=(320, 240))
    return truth_mod.load_truth(folder.root), folder.root


def test_scene_rtk_clock_offset_within_20_ms(scene):
    truth, root = scene
    frames, xyz = truth.points("left", "head_top")
    t = frames / truth.fps  # left camera epochs (the right camera's are offset)
    rng = np.random.default_rng(5)
    n = t.size
    traj = Trajectory(1, t, frames, xyz + rng.normal(0, 0.01, (n, 3)), np.tile(np.eye(3) * 1e-4, (n, 1, 1)),
                      np.full(n, 2))
    frame = LocalFrame(truth.origin.lat_deg, truth.origin.lon_deg, truth.origin.h_ell_m)
    log = read_nmea(root / "rtk" / "rtk.nmea")
    cmp = compare_trajectory(traj, log, frame)
    start = dt.datetime.fromisoformat(truth.video_start_utc.replace("Z", "+00:00")).timestamp()
    assert abs(cmp.clock_offset_s - (start + truth.gnss_offset_s)) < 0.02
    assert abs(cmp.lever_arm_up_m - 0.03) < 0.01  # antenna phase centre 3 cm above the head top
    assert cmp.horizontal.median_m < 0.03
