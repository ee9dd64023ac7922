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
from georef.gnss.clock import Track, estimate_clock
from georef.gnss.nmea import read_nmea
from georef.rtk_compare import ClockUndetermined, ErrorStats, compare_logs, compare_trajectory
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


def estimate_clock_offset(t_a, enu_a, t_b, enu_b, sigma_a_m=0.01, sigma_b_m=0.01, **kw):
    """The clock estimate of one track ``a`` (σ per axis ``sigma_a_m``) against a log ``b``."""
    cov = np.tile(np.eye(3) * sigma_a_m**2, (len(t_a), 1, 1))
    return estimate_clock([Track(1, np.asarray(t_a), np.asarray(enu_a), cov)], np.asarray(t_b), np.asarray(enu_b),
                          np.full((len(t_b), 3), sigma_b_m), **kw)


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
    out = capsys.readouterr().out
    first = out.splitlines()[1]  # after the log's summary line
    assert first.startswith("video t = 0 at ") and " on the log's clock ± " in first  # a time, not POSIX seconds
    assert str(int(summary["clock_offset_s"])) not in first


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
    with pytest.raises(Exception, match="do not overlap within 5 s"):
        estimate_clock_offset(traj.t_s, traj.xyz_m, log.t_s, enu, prior_s=T0_UTC + 500.0, max_from_prior_s=5.0)
    csv_path = write_trajectory_csv(tmp_path / "trajectory.csv", [traj], ATHENS)
    rc = main(["rtk-compare", "--trajectory", str(csv_path), "--log", str(tmp_path / "rtk.nmea"), "--out",
               str(tmp_path / "o"), "--video-start-utc", "2023-11-14T22:13:20Z", "--max-clock-offset", "20"])
    assert rc == 0
    assert abs(json.loads((tmp_path / "o" / "rtk_comparison.json").read_text())["clock_offset_s"] - OFFSET_S) < 0.02


def _back_and_forth(t: np.ndarray, behind_m: float = 0.0, sway_m: float = 0.0) -> np.ndarray:
    """(N, 3) 9 m back and forth at 1.2 m/s (turning at once at the ends, period 15 s), the speed swinging
    with the gait by ``sway_m``·2π m/s at 1 Hz; ``behind_m`` behind the body along the direction of motion."""
    p = np.mod(t, 15.0)
    going = p < 7.5
    x = np.where(going, 1.2 * p, 9.0 - 1.2 * (p - 7.5)) + sway_m * np.sin(2 * np.pi * p)
    x = x - behind_m * np.where(going, 1.0, -1.0)
    return np.column_stack([x, np.full(t.size, 10.0), np.full(t.size, 1.0)])


def test_clock_offset_sigma_describes_the_scatter():
    """Over 12 noise draws of the synthetic walk, the errors divided by the reported σ have an RMS of about 1."""
    traj, truth = synthetic_trajectory(n=750)
    t_log = np.arange(-10.0, 50.0, 0.1)
    z = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        log_enu = walk_enu(t_log - 12.345) + rng.normal(0, 0.01, (t_log.size, 3))
        est = estimate_clock_offset(traj.t_s, truth + rng.normal(0, 0.03, truth.shape), t_log, log_enu)
        z.append((est.offset_s - 12.345) / est.sigma_s)
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 2.0


def test_forward_lever_arm_next_to_gaps_and_a_known_lever_arm():
    """The video data has gaps (the turns are not seen) and walks back and forth on one line. (1) The body
    speed swings with the gait (±0.3 m/s) and the antenna (on the head, moving steadily) is 4 cm ahead: the
    swing makes the clock estimable (σ < 50 ms, error within 3σ); the direction of motion is taken from each
    side of a gap, not across it. (2) At one constant speed an antenna on a backpack 0.15 m behind is 125 ms
    of clock: without the lever arm the estimate says it does not know (σ > 30 ms); given, the clock is
    right."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 0.1)  # 1.33 periods: a clock offset one period away overlaps < 50 %
    phase = np.mod(t, 15.0)
    seen = ((phase > 0.5) & (phase < 7.0)) | ((phase > 8.0) & (phase < 14.5))
    t_log = np.arange(0.0, 23.0, 0.2)
    log_noise = rng.normal(0, 0.01, (t_log.size, 3))
    swaying = _back_and_forth(t[seen], 0.0, 0.05) + rng.normal(0, 0.02, (seen.sum(), 3))
    ahead = estimate_clock_offset(t[seen], swaying, t_log, _back_and_forth(t_log - 3.21, -0.04) + log_noise)
    assert ahead.sigma_s < 0.05 and abs(ahead.offset_s - 3.21) < 3 * ahead.sigma_s
    steady = _back_and_forth(t[seen]) + rng.normal(0, 0.02, (seen.sum(), 3))
    log_enu = _back_and_forth(t_log - 3.21, 0.15) + log_noise
    blind = estimate_clock_offset(t[seen], steady, t_log, log_enu)
    known = estimate_clock_offset(t[seen], steady, t_log, log_enu, lever_prior_m=(-0.15, 0.0), lever_sigma_m=0.01)
    assert blind.sigma_s > 0.03  # says that it does not know
    assert abs(known.offset_s - 3.21) < 0.02 and abs(known.lever_forward_left_m[0] + 0.15) < 0.02
    assert known.sigma_s < blind.sigma_s / 2


CLIP_T = np.arange(0.0, 8.0, 0.2)  # 8 s at 5 fps, as the scene ensemble's clips
TRUE_S = 0.7  # t_log - t_video of the walker tests


def _walkers(tracks: dict[int, np.ndarray], sigma_m: float = 0.03, seed: int = 0) -> list[Track]:
    """Tracks of the clip with N(0, σ) noise and that σ as covariance."""
    rng = np.random.default_rng(seed)
    cov = np.tile(np.eye(3) * sigma_m**2, (CLIP_T.size, 1, 1))
    return [Track(k, CLIP_T, xyz + rng.normal(0, sigma_m, xyz.shape), cov) for k, xyz in tracks.items()]


def _log_of(path, seed: int = 1, rate_hz: float = 10.0, sigma_m: float = 0.01):
    """(t_log, enu, σ) of an antenna moving along ``path(t_video)`` 0.8 m above the tracked point, over video
    time -1 .. 10 s."""
    t_log = TRUE_S + np.arange(-1.0, 10.0, 1 / rate_hz)
    enu = path(t_log - TRUE_S) + [0.0, 0.0, 0.8] + np.random.default_rng(seed).normal(0, sigma_m, (t_log.size, 3))
    return t_log, enu, np.full((t_log.size, 3), sigma_m)


def _straight(t: np.ndarray, start=(0.0, 0.0), speed=1.3, heading_deg=30.0) -> np.ndarray:
    h = np.radians(heading_deg)
    return np.column_stack([start[0] + speed * t * np.sin(h), start[1] + speed * t * np.cos(h), np.ones(t.size)])


def test_the_antenna_track_and_its_offset_are_chosen_among_other_walkers():
    """Three walkers in an 8 s clip: the antenna's (wandering, turning), another part of the same kind of walk
    3 m away, and a straight walker at the same speed. The antenna's track is chosen and the offset is within
    3σ of the truth, σ < 30 ms."""
    tracks = _walkers({7: walk_enu(CLIP_T), 8: walk_enu(CLIP_T + 20.0) + [3.0, 0.0, 0.0], 9: _straight(CLIP_T)})
    est = estimate_clock(tracks, *_log_of(walk_enu))
    assert est.determined and est.track_id == 7
    assert est.sigma_s < 0.03 and abs(est.offset_s - TRUE_S) < 3 * est.sigma_s
    assert abs(est.bias_enu_m[2] - 0.8) < 0.02


def test_a_follower_on_the_same_path_makes_the_offset_undetermined_unless_the_bias_is_known():
    """A fourth walker follows the antenna's path 1 s later, 2.5 m to the side: with the horizontal offset
    between trajectory and log unknown, its track at the offset − 1 s fits exactly as well, and the answer is
    'undetermined', naming both offsets. Knowing the georeferencing to 0.1 m decides it."""
    follower = walk_enu(CLIP_T - 1.0) + [0.0, 2.5, 0.0]
    tracks = _walkers({7: walk_enu(CLIP_T), 8: walk_enu(CLIP_T + 20.0) + [3.0, 0.0, 0.0], 9: _straight(CLIP_T),
                       10: follower})
    log = _log_of(walk_enu)
    blind = estimate_clock(tracks, *log)
    assert blind.status == "undetermined" and "fit about equally well" in blind.reason
    assert np.isnan(blind.offset_s) and {7, 10} <= {c.track_id for c in blind.candidates}
    known = estimate_clock(tracks, *log, bias_sigma_m=0.1)
    assert known.determined and known.track_id == 7 and abs(known.offset_s - TRUE_S) < 3 * known.sigma_s


def test_a_straight_walk_at_constant_speed_does_not_give_the_offset_unless_the_offsets_are_known():
    """At constant velocity a clock offset and a constant horizontal offset are the same displacement: with
    that offset unknown the answer is 'undetermined'; with the georeferencing and the antenna's position known
    to 2 cm the offset is estimated, within 3σ, and σ is about that 2 cm over the speed (1.3 m/s)."""
    tracks = _walkers({1: _straight(CLIP_T)}, sigma_m=0.02)
    log = _log_of(_straight)
    blind = estimate_clock(tracks, *log)
    assert blind.status == "undetermined" and "does not change speed or direction" in blind.reason
    known = estimate_clock(tracks, *log, bias_sigma_m=0.02, lever_sigma_m=0.02)
    assert known.determined and abs(known.offset_s - TRUE_S) < 3 * known.sigma_s
    assert 0.01 < known.sigma_s < 0.05


@pytest.mark.parametrize("gap", [False, True])
def test_epochs_of_another_person_after_an_identity_switch_do_not_pull_the_offset(gap):
    """The antenna's track holds another walker's positions for its last 2.4 s (an identity switch of the
    tracker, with or without a gap before it): the offset stays within 3σ of the truth, and σ at most twice
    what the antenna's own epochs alone give (the other walker's epochs, down-weighted, still widen the set of
    offsets that fit)."""
    other = walk_enu(CLIP_T + 20.0) + [3.0, 0.0, 0.0]
    switched = np.where((CLIP_T >= 5.6)[:, None], other, walk_enu(CLIP_T))
    tracks = _walkers({7: switched, 8: _straight(CLIP_T)})
    if gap:
        keep = (CLIP_T < 4.4) | (CLIP_T >= 5.6)
        tracks = [Track(t.track_id, t.t_s[keep], t.xyz_m[keep], t.cov_m2[keep]) for t in tracks]
    log = _log_of(walk_enu)
    est = estimate_clock(tracks, *log)
    own = tracks[0].t_s < 5.6
    alone = estimate_clock([Track(7, tracks[0].t_s[own], tracks[0].xyz_m[own], tracks[0].cov_m2[own])], *log)
    assert est.determined and est.track_id == 7 and alone.determined
    assert abs(est.offset_s - TRUE_S) < 3 * est.sigma_s and est.sigma_s < 2 * alone.sigma_s


def test_a_one_hz_log_and_the_search_window():
    """A 1 Hz log (11 epochs over the clip) still gives the offset within 3σ; a window that excludes the true
    offset gives a one-line error naming the settings, a window whose edge holds the best offset says so."""
    tracks = _walkers({7: walk_enu(CLIP_T), 9: _straight(CLIP_T)})
    log = _log_of(walk_enu, rate_hz=1.0)
    est = estimate_clock(tracks, *log)
    assert est.determined and est.track_id == 7 and abs(est.offset_s - TRUE_S) < 3 * est.sigma_s < 0.15
    window = estimate_clock(tracks, *log, prior_s=0.0, max_from_prior_s=2.0)
    assert window.determined and abs(window.offset_s - est.offset_s) < 1e-3
    with pytest.raises(Exception, match=r"max_clock_offset_s"):
        estimate_clock(tracks, *log, prior_s=100.0, max_from_prior_s=2.0)


def test_compare_trajectory_refuses_an_undetermined_offset_in_one_line(tmp_path):
    """A straight constant-speed walk: compare_trajectory raises ClockUndetermined (an InputError) whose one
    line names the setting to give; with the offset given, the comparison is made."""
    t_log = np.round(OFFSET_S + np.arange(-1.0, 10.0, 0.1), 2)
    enu = _straight(t_log - OFFSET_S) + [0.0, 0.0, 0.8]
    log = read_nmea(write_lines(tmp_path / "rtk.nmea", nmea_lines(t_log, ATHENS.geodetic_from_enu(enu))))
    traj = Trajectory(1, CLIP_T, np.arange(CLIP_T.size), _straight(CLIP_T),
                      np.tile(np.eye(3) * 4e-4, (CLIP_T.size, 1, 1)), np.full(CLIP_T.size, 2))
    with pytest.raises(ClockUndetermined, match=r"clock offset undetermined: .*\[gnss\] clock_offset_s") as info:
        compare_trajectory(traj, log, ATHENS)
    assert "\n" not in str(info.value) and info.value.estimate.status == "undetermined"
    given = compare_trajectory(traj, log, ATHENS, clock_offset_s=OFFSET_S)
    assert given.clock_offset_source == "given" and given.horizontal.rmse_m < 0.01


def test_cli_clock_offset_zero_means_zero(tmp_path, capsys):
    """``--clock-offset 0`` is an offset of zero, not "not given": no estimation (which would fail on this
    straight walk), the comparison on the same clock; with ``--reference`` across time scales too."""
    t_log = np.round(T0_UTC + np.arange(-1.0, 10.0, 0.1), 2)
    enu = _straight(t_log - T0_UTC) + [0.0, 0.0, 0.8]
    log = write_lines(tmp_path / "rtk.nmea", nmea_lines(t_log, ATHENS.geodetic_from_enu(enu)))
    traj = Trajectory(1, T0_UTC + CLIP_T, np.arange(CLIP_T.size), _straight(CLIP_T),
                      np.tile(np.eye(3) * 4e-4, (CLIP_T.size, 1, 1)), np.full(CLIP_T.size, 2))
    csv_path = write_trajectory_csv(tmp_path / "trajectory.csv", [traj], ATHENS)
    write_json(tmp_path / "trajectory.meta.json", metadata(ATHENS))
    argv = ["rtk-compare", "--trajectory", str(csv_path), "--log", str(log), "--out", str(tmp_path / "o")]
    assert main(argv) == 2 and "clock offset undetermined" in capsys.readouterr().err
    assert main(argv + ["--clock-offset", "0"]) == 0
    summary = json.loads((tmp_path / "o" / "rtk_comparison.json").read_text())
    assert summary["clock_offset_s"] == 0.0 and summary["clock_offset_source"] == "given"
    assert summary["horizontal"]["rmse_m"] < 0.01


def test_a_known_horizontal_lever_arm_is_removed_from_the_differences(tmp_path):
    """The antenna 0.3 m ahead of the tracked point: given, the horizontal differences shrink to the noise."""
    traj, _ = synthetic_trajectory()
    log = read_nmea(_synthetic_log(tmp_path, forward_m=0.3))
    blind = compare_trajectory(traj, log, ATHENS, clock_offset_s=OFFSET_S)
    known = compare_trajectory(traj, log, ATHENS, clock_offset_s=OFFSET_S, lever_forward_left_m=(0.3, 0.0))
    assert blind.horizontal.median_m > 0.25 and known.horizontal.median_m < 0.03


def test_the_coarse_profile_equals_the_fit_at_every_node():
    """``coarse_profile`` (all offsets at once) against ``_Scorer.fit`` node by node: a walker with outlier epochs,
    offsets where the log reaches all, part or too little of the track (-inf), the lever-arm prior on."""
    from georef.gnss.clock import _Interpolator, _Scorer, coarse_profile, headings

    rng = np.random.default_rng(3)
    track = _walkers({1: walk_enu(CLIP_T)}, sigma_m=0.03, seed=2)[0]
    xyz = track.xyz_m.copy()
    xyz[[5, 17, 30]] += rng.normal(0, 2.0, (3, 3))  # another person's epochs
    track = Track(1, track.t_s, xyz, track.cov_m2)
    t_log, enu, sigma = _log_of(walk_enu)
    S = np.einsum("ni,ij->nij", sigma**2, np.eye(3))
    scorer = _Scorer(_Interpolator(t_log, enu, S, 0.5), np.array([0.0, 0.0, 0.0, 0.1, 0.0]),
                     np.diag([0.0, 0.0, 0.0, 100.0, 100.0]), -3.0)
    head = headings(track.t_s, track.xyz_m)
    taus = np.arange(-6.0, 10.0, 0.05)
    ll, lr = coarse_profile(scorer, track, head, taus, 4, 77, chunk=64)
    ref = np.array([[f["ll"], f["lr"]] for f in (scorer.fit(track, head, float(t), 4, 77) for t in taus)])
    finite = np.isfinite(ref[:, 0])
    assert 0 < finite.sum() < taus.size  # both kinds of node
    assert np.array_equal(np.isfinite(ll), finite)
    assert np.allclose(ll[finite], ref[finite, 0], rtol=1e-9, atol=1e-9)
    assert np.allclose(lr[finite], ref[finite, 1], rtol=1e-9, atol=1e-9)


def test_tracks_left_out_by_their_bound_change_no_decision(monkeypatch):
    """A 40 s log and its antenna's 30 s track among twelve 3 s walkers elsewhere (the many short tracks of a
    long video): the bound (``score_bound``) is above every offset's coarse ℓ of each track; the search that
    profiles tracks only while their bound can matter gives the same track, offset and σ as the exhaustive one
    (every bound infinite), and profiles fewer tracks. Also with a rival: a second walker on the antenna's path
    1 s later, where the answer is 'undetermined' either way."""
    import georef.gnss.clock as clock

    t = np.arange(0.0, 30.0, 0.2)
    rng = np.random.default_rng(5)
    cov = np.tile(np.eye(3) * 0.03**2, (t.size, 1, 1))
    antenna = Track(1, t, walk_enu(t) + rng.normal(0, 0.03, (t.size, 3)), cov)
    short = [Track(10 + k, t[:15] + 2.0 * k, walk_enu(t[:15] + 50.0 + 7 * k) + [15.0, 0.0, 0.0]
                   + rng.normal(0, 0.03, (15, 3)), cov[:15]) for k in range(12)]
    t_log = TRUE_S + np.arange(-5.0, 35.0, 0.1)
    log = (t_log, walk_enu(t_log - TRUE_S) + [0.0, 0.0, 0.8] + rng.normal(0, 0.01, (t_log.size, 3)),
           np.full((t_log.size, 3), 0.01))
    follower = Track(2, t, walk_enu(t - 1.0) + [0.0, 2.5, 0.0] + rng.normal(0, 0.03, (t.size, 3)), cov)

    scorer_seen = []
    real_profile = clock.coarse_profile

    def counting_profile(scorer, track, *args, **kw):
        ll, lr = real_profile(scorer, track, *args, **kw)
        scorer_seen.append((track.track_id, float(np.max(ll[np.isfinite(ll)], initial=-np.inf)),
                            clock.score_bound(scorer, track, args[-1])))
        return ll, lr

    monkeypatch.setattr(clock, "coarse_profile", counting_profile)
    statuses = []
    for tracks in ([antenna] + short, [antenna, follower] + short):
        scorer_seen.clear()
        bounded = estimate_clock(tracks, *log)
        n_bounded = len(scorer_seen)
        assert all(best <= bound for _, best, bound in scorer_seen)
        with monkeypatch.context() as m:
            m.setattr(clock, "score_bound", lambda *a: np.inf)
            scorer_seen.clear()
            exhaustive = estimate_clock(tracks, *log)
        assert len(scorer_seen) == len(tracks) > n_bounded
        assert (bounded.status, bounded.track_id) == (exhaustive.status, exhaustive.track_id)
        assert bounded.offset_s == exhaustive.offset_s or (np.isnan(bounded.offset_s) and np.isnan(exhaustive.offset_s))
        assert bounded.sigma_s == exhaustive.sigma_s or (np.isnan(bounded.sigma_s) and np.isnan(exhaustive.sigma_s))
        assert bounded.reason == exhaustive.reason and bounded.best_s == exhaustive.best_s
        statuses.append(bounded.status)
    assert statuses == ["estimated", "undetermined"] and bounded.track_id == -1
