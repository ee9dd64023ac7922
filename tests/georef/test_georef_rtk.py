"""RTK comparison: the MATRTKLIB drive against its GNSS/INS reference (independent recomputation), and the
clock offset / vertical lever arm recovered from synthetic NMEA of a synthetic walk; the CLI end to end."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyproj
import pytest

from georef.exports import metadata, write_json, write_trajectory_csv
from georef.gnss import read_log, select_quality
from georef.gnss.nmea import read_nmea
from georef.rtk_compare import ErrorStats, compare_logs, compare_trajectory, estimate_clock_offset
from photogrammetry.cli import main
from photogrammetry.points import Trajectory

sys.path.insert(0, str(Path(__file__).parent))
from _georef_helpers import ATHENS, nmea_lines, synthetic_trajectory, walk_enu, write_lines  # noqa: E402

T0_UTC = 1_700_000_000.0
OFFSET_S = T0_UTC + 12.345  # t_log = t_video + OFFSET_S
LEVER_UP_M = 0.8


def test_matrtklib_fixed_median_horizontal_error(shared_data):
    folder = shared_data / "gnss_matrtklib_kinematic"
    rover, ref = read_log(folder / "rover_1Hz_rtk.pos"), read_log(folder / "reference_1Hz.pos")
    cmp = compare_logs(rover, ref)
    fixed_h, _ = cmp.by_quality["rtk-fixed"]
    assert fixed_h.n == 142 and abs(fixed_h.median_m - 0.055) < 0.001 and abs(fixed_h.p95_m - 0.178) < 0.002
    # independent: geodesic distances on the ellipsoid (pyproj.Geod), same epochs
    fixed = select_quality(rover, ("rtk-fixed",))
    common, i, j = np.intersect1d(fixed.t_s, ref.t_s, return_indices=True)
    _, _, dist = pyproj.Geod(ellps="WGS84").inv(fixed.lonlath[i, 0], fixed.lonlath[i, 1], ref.lonlath[j, 0],
                                                ref.lonlath[j, 1])
    assert common.size == 142 and abs(np.median(dist) - fixed_h.median_m) < 2e-4
    assert abs(np.percentile(dist, 95) - fixed_h.p95_m) < 2e-3
    five_hz = compare_logs(select_quality(read_log(folder / "rover_rtk.pos"), ("rtk-fixed",)), ref)
    assert five_hz.horizontal.n == 371 and abs(five_hz.horizontal.median_m - 0.068) < 0.001


def _synthetic_log(tmp_path, noise_m=0.01, bias_m=(0.0, 0.0), forward_m=0.0):
    rng = np.random.default_rng(7)
    t_log = np.round(T0_UTC + np.arange(-10.0, 80.0, 0.1), 2)
    t = t_log - OFFSET_S
    v = (walk_enu(t + 1e-3) - walk_enu(t - 1e-3))[:, :2]
    ahead = np.column_stack([forward_m * v / np.linalg.norm(v, axis=1, keepdims=True), np.zeros(t.size)])
    enu = walk_enu(t) + ahead + [bias_m[0], bias_m[1], LEVER_UP_M] + rng.normal(0, noise_m, (t_log.size, 3))
    return write_lines(tmp_path / "rtk.nmea", nmea_lines(t_log, ATHENS.geodetic_from_enu(enu)))


def test_clock_offset_and_lever_arm_recovered(tmp_path):
    traj, _ = synthetic_trajectory()
    log = read_nmea(_synthetic_log(tmp_path))
    cmp = compare_trajectory(traj, log, ATHENS)
    assert abs(cmp.clock_offset_s - OFFSET_S) < 0.02 and abs(cmp.clock_offset_coarse_s - OFFSET_S) < 0.05
    assert abs(cmp.lever_arm_up_m - LEVER_UP_M) < 0.01
    assert cmp.horizontal.n == len(traj) and cmp.horizontal.rmse_m < 0.03 and cmp.horizontal.median_m < 0.03
    # a constant georeferencing bias does not move the offset
    biased = read_nmea(_synthetic_log(tmp_path, bias_m=(0.05, -0.03)))
    assert abs(estimate_clock_offset(traj.t_s, traj.xyz_m, biased.t_s,
                                     ATHENS.enu_from_geodetic(biased.lonlath)).offset_s - OFFSET_S) < 0.02


def test_forward_antenna_offset_does_not_bias_the_clock(tmp_path):
    traj, _ = synthetic_trajectory()
    log = read_nmea(_synthetic_log(tmp_path, forward_m=0.08))
    est = estimate_clock_offset(traj.t_s, traj.xyz_m, log.t_s, ATHENS.enu_from_geodetic(log.lonlath))
    assert abs(est.offset_s - OFFSET_S) < 0.02
    assert abs(est.lever_forward_left_m[0] - 0.08) < 0.03 and abs(est.lever_forward_left_m[1]) < 0.02
    assert abs(est.bias_enu_m[2] - LEVER_UP_M) < 0.01


def test_error_stats_match_numpy():
    v = np.array([0.3, -0.1, 0.2, -0.4, 0.05])
    s = ErrorStats.of(v, signed=True)
    assert s.n == 5 and np.isclose(s.rmse_m, np.sqrt(np.mean(v**2))) and np.isclose(s.mean_m, v.mean())
    assert np.isclose(s.median_m, 0.2) and np.isclose(s.max_m, 0.4) and np.isclose(s.p95_m, np.percentile(abs(v), 95))


def test_cli_rtk_compare_end_to_end(tmp_path, capsys):
    traj, _ = synthetic_trajectory(n=1000)
    csv_path = write_trajectory_csv(tmp_path / "trajectory.csv", [traj], ATHENS)
    write_json(tmp_path / "trajectory.meta.json", metadata(ATHENS))
    log = _synthetic_log(tmp_path)
    rc = main(["rtk-compare", "--trajectory", str(csv_path), "--log", str(log), "--out", str(tmp_path / "rtk")])
    assert rc == 0
    summary = json.loads((tmp_path / "rtk" / "rtk_comparison.json").read_text())
    assert abs(summary["clock_offset_s"] - OFFSET_S) < 0.02 and abs(summary["lever_arm_up_m"] - LEVER_UP_M) < 0.01
    assert (tmp_path / "rtk" / "rtk_errors.png").stat().st_size > 10_000
    assert "clock offset" in capsys.readouterr().out


def test_cli_log_vs_reference(shared_data, tmp_path, capsys):
    folder = shared_data / "gnss_matrtklib_kinematic"
    rc = main(["rtk-compare", "--log", str(folder / "rover_1Hz_rtk.pos"), "--reference",
               str(folder / "reference_1Hz.pos"), "--quality", "rtk-fixed", "--out", str(tmp_path)])
    assert rc == 0
    summary = json.loads((tmp_path / "rtk_comparison.json").read_text())
    assert summary["horizontal"]["n"] == 142 and abs(summary["horizontal"]["median_m"] - 0.055) < 0.001


@pytest.mark.parametrize("content", [b"", b"\x00\x01\x02binary\xff\xfe" * 50])
def test_cli_empty_or_binary_log_exit_2(tmp_path, capsys, content):
    traj, _ = synthetic_trajectory(n=50)
    csv_path = write_trajectory_csv(tmp_path / "trajectory.csv", [traj], ATHENS)
    bad = tmp_path / "rtk.nmea"
    bad.write_bytes(content)
    rc = main(["rtk-compare", "--trajectory", str(csv_path), "--log", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "rtk.nmea, line 1:" in err and len(err.splitlines()) == 1


def test_cli_gcp_check_bad_inputs_exit_2(tmp_path, capsys):
    p = tmp_path / "gcp.csv"
    p.write_text("id,lat,lon,h,sigma\nA,37.97,23.78,180,0.01\nB,37.971,23.781,nan,0.01\n")
    assert main(["gcp-check", str(p), "--crs", "EPSG:4979"]) == 2
    assert "gcp.csv, line 3" in capsys.readouterr().err
    assert main(["gcp-check", str(p), "--crs", "EPSG:999999"]) == 2
    assert "unknown CRS" in capsys.readouterr().err
    p.write_text("id,lat,lon,h,sigma\nA,4203000.1,476000.2,180,0.01\n")
    assert main(["gcp-check", str(p), "--crs", "EPSG:4326"]) == 2
    err = capsys.readouterr().err
    assert "gcp.csv, line 2" in err and "projected" in err and len(err.strip().splitlines()) == 1


def test_trajectory_outside_local_frame_refused():
    traj, _ = synthetic_trajectory(n=20)
    stereo = Trajectory(1, traj.t_s, traj.frame, traj.xyz_m, traj.cov_m2, traj.n_views, frame_label="stereo-left")
    with pytest.raises(Exception, match="georeference it first"):
        compare_trajectory(stereo, read_log, ATHENS)  # type: ignore[arg-type]


def test_compare_logs_refuses_mixed_time_scales(tmp_path):
    t = T0_UTC + np.arange(5.0)
    llh = ATHENS.geodetic_from_enu(walk_enu(t - T0_UTC))
    nmea = read_nmea(write_lines(tmp_path / "a.nmea", nmea_lines(t, llh)))
    pos = tmp_path / "b.pos"
    pos.write_text("%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns\n" + "".join(
        f"{int((v - 315964800) // 604800)} {(v - 315964800) % 604800:.3f} {b:.9f} {a:.9f} {h:.4f} 1 10\n"
        for v, (a, b, h) in zip(t + 18.0, llh)))
    ref = read_log(pos)
    with pytest.raises(Exception, match="GPST - UTC"):
        compare_logs(nmea, ref)
    cmp = compare_logs(nmea, ref, clock_offset_s=18.0)
    assert cmp.horizontal.n == 5 and cmp.horizontal.max_m < 1e-3


def test_clock_offset_search_window(tmp_path):
    traj, _ = synthetic_trajectory(n=600)
    log = read_nmea(_synthetic_log(tmp_path))
    enu = ATHENS.enu_from_geodetic(log.lonlath)
    fine = estimate_clock_offset(traj.t_s, traj.xyz_m, log.t_s, enu, prior_s=T0_UTC, max_from_prior_s=30.0)
    assert abs(fine.offset_s - OFFSET_S) < 0.02
    with pytest.raises(Exception, match="does not correlate"):
        estimate_clock_offset(traj.t_s, traj.xyz_m, log.t_s, enu, prior_s=T0_UTC + 500.0, max_from_prior_s=5.0)
    csv_path = write_trajectory_csv(tmp_path / "trajectory.csv", [traj], ATHENS)
    rc = main(["rtk-compare", "--trajectory", str(csv_path), "--log", str(tmp_path / "rtk.nmea"), "--out",
               str(tmp_path / "o"), "--video-start-utc", "2023-11-14T22:13:20Z", "--max-clock-offset", "20"])
    assert rc == 0
    assert abs(json.loads((tmp_path / "o" / "rtk_comparison.json").read_text())["clock_offset_s"] - OFFSET_S) < 0.02


def test_weighted_clock_offset_down_weights_poor_epochs():
    """A third of the epochs 15 cm noisy (like one-camera epochs), flagged by their covariance: the weighted
    refinement stays within 3 ms on every seed, where the unweighted one scatters several times more; its
    formal σ describes the weighted scatter within a factor of 2."""
    t = np.arange(1500) / 25.0
    t_log = np.arange(-10.0, 80.0, 0.1)
    weighted, unweighted, z = [], [], []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        sigma = np.where(rng.random(t.size) < 0.3, 0.15, 0.01)
        cov = np.zeros((t.size, 3, 3))
        cov[:, 0, 0] = cov[:, 1, 1] = sigma**2
        cov[:, 2, 2] = (2 * sigma) ** 2
        xyz = walk_enu(t) + rng.normal(0, 1, (t.size, 3)) * np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
        log_enu = walk_enu(t_log - 12.345) + rng.normal(0, 0.01, (t_log.size, 3))
        unweighted.append(estimate_clock_offset(t, xyz, t_log, log_enu).offset_s - 12.345)
        est = estimate_clock_offset(t, xyz, t_log, log_enu, cov_a_m2=cov, sigma_b_m=np.full((t_log.size, 3), 0.01))
        weighted.append(est.offset_s - 12.345)
        z.append(weighted[-1] / est.sigma_s)
    weighted, unweighted = np.abs(weighted), np.abs(unweighted)
    assert weighted.max() < 0.003
    assert np.sqrt(np.mean(unweighted**2)) > 3 * np.sqrt(np.mean(weighted**2))
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 2.0
