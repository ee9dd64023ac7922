"""Demo scene: the RTK clock offset and the antenna's vertical lever arm recovered from the rendered scene's
``rtk/rtk.nmea`` against its truth (the tracked point = the head top, 1 cm noise added)."""

from __future__ import annotations

import csv
import datetime as dt

import numpy as np
import pytest

from georef.control_io import read_control_csv
from georef.crs import make_transform
from georef.exports import write_trajectory_csv
from georef.gnss.nmea import read_nmea
from georef.local_frame import local_control_points
from georef.rtk_compare import compare_trajectory
from georef.sanity import check_control_points
from photogrammetry.points import Trajectory
from photogrammetry.scene import cached_render, load_truth


@pytest.fixture(scope="module")
def scene():
    folder = cached_render("paper-track1", 1, 12.0, supersample=1, size=(320, 240))
    return load_truth(folder.root), folder.root


def _antenna_lead_s(truth, point: str) -> float:
    """How far ahead in time the antenna moves of ``point`` (s): the shift of ``point``'s path that best
    matches the antenna's horizontally (up to a constant offset). The head leans forward in proportion to the
    gait, i.e. to the speed, so that a forward offset of the antenna ∝ speed is a time lead, which no
    comparison can tell from the clock."""
    frames, ant = truth.points("left", "antenna")
    _, xyz = truth.points("left", point)
    t = frames / truth.fps
    shifts = np.arange(-0.1, 0.1, 0.001)
    rms = []
    for s in shifts:
        d = (ant - np.column_stack([np.interp(t + s, t, xyz[:, k]) for k in range(3)]))[:, :2]
        rms.append(np.sqrt(np.mean((d - d.mean(axis=0)) ** 2)))
    return float(shifts[int(np.argmin(rms))])


@pytest.mark.parametrize("point", ["head_top", "centroid"])
def test_scene_rtk_clock_offset_within_20_ms(scene, point):
    """The head top lies 3 cm under the antenna; the body centroid ~0.77 m under it, a few cm behind and,
    as the head leans with the gait, about 30 ms behind in time (measured from the truth): the offset
    estimated against the centroid is the clock minus that lead, within 20 ms."""
    truth, root = scene
    frames, xyz = truth.points("left", point)
    t = frames / truth.fps  # left camera epochs (the right camera's are offset)
    rng = np.random.default_rng(5)
    n = t.size
    traj = Trajectory(1, t, frames, xyz + rng.normal(0, 0.01, (n, 3)), np.tile(np.eye(3) * 1e-4, (n, 1, 1)),
                      np.full(n, 2))
    frame = truth.origin
    log = read_nmea(root / "rtk" / "rtk.nmea")
    cmp = compare_trajectory(traj, log, frame)
    start = dt.datetime.fromisoformat(truth.video_start_utc.replace("Z", "+00:00")).timestamp()
    lead = _antenna_lead_s(truth, point)
    assert abs(lead) < 0.005 if point == "head_top" else 0.02 < lead < 0.05
    assert abs(cmp.clock_offset_s - (start + truth.gnss_offset_s - lead)) < 0.02
    assert abs(cmp.clock_offset_s - (start + truth.gnss_offset_s - lead)) < 3 * cmp.clock_offset_sigma_s
    if point == "head_top":
        assert abs(cmp.lever_arm_up_m - 0.03) < 0.01  # antenna phase centre 3 cm above the head top
        assert cmp.horizontal.median_m < 0.03


def test_scene_control_files_agree_and_export_round_trip(scene, tmp_path):
    truth, root = scene
    frame = truth.origin
    sets = {crs: local_control_points(read_control_csv(root / "gcp" / f"gcp_{name}.csv", crs), frame)
            for name, crs in (("wgs84", "EPSG:4979"), ("egsa87", "EPSG:2100"), ("enu", "local-enu"))}
    enu = {k: np.array([p.coords for p in v]) for k, v in sets.items()}
    assert np.abs(enu["EPSG:4979"] - enu["local-enu"]).max() < 2e-3
    assert np.abs(enu["EPSG:2100"] - enu["local-enu"]).max() < 2e-3
    assert check_control_points(sets["local-enu"]) == []
    frames, xyz = truth.points("left", "head_top")
    n = frames.size
    traj = Trajectory(1, frames / truth.fps, frames, xyz, np.tile(np.eye(3) * 1e-4, (n, 1, 1)), np.full(n, 2))
    path = write_trajectory_csv(tmp_path / "trajectory.csv", [traj], frame, output_crs="EPSG:2100")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    llh = np.array([[float(r["lon_deg"]), float(r["lat_deg"]), float(r["h_ell_m"])] for r in rows])
    grid = np.array([[float(r["easting_m"]), float(r["northing_m"]), float(r["crs_height_m"])] for r in rows])
    back = make_transform("EPSG:4979", "EPSG:2100").inverse(grid)
    assert np.abs(frame.enu_from_geodetic(back) - frame.enu_from_geodetic(llh)).max() < 2e-3
