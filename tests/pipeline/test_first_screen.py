"""What the summary and the report's first screen say: counts read from the stage files, the σ0 test and the
covariance scaling it implies, the units of small errors, the clock as times rather than POSIX seconds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.commands.rtk import error_row
from photogrammetry.pipeline.runner import RunSummary
from photogrammetry.pipeline.stage_adjust import variance_factor_test
from photogrammetry.pipeline.stage_report import attention_items
from photogrammetry.pipeline.summary import clock_text, epoch_counts, length_text, summary_lines
from photogrammetry.points import Trajectory
from photogrammetry.table_io import read_trajectories, write_trajectories


def _adjust_folder(out: Path, qc: dict, n_two: int = 5, n_one: int = 2) -> None:
    (out / "adjust").mkdir(parents=True)
    n = n_two + n_one
    traj = Trajectory(1, np.arange(n) * 0.1, np.arange(n), np.zeros((n, 3)), np.tile(np.eye(3) * 1e-4, (n, 1, 1)),
                      np.array([2] * n_two + [1] * n_one))
    write_trajectories(out / "adjust" / "trajectory_local.csv", [traj])
    (out / "adjust" / "qc.json").write_text(json.dumps(qc))


def test_left_out_counts_every_list_of_the_stage_files_not_the_last_solve_counter(tmp_path: Path):
    qc = {"trajectory": {"epochs": 7, "epochs_left_out": 0, "epochs_single_view": 0, "sigma0": 1.0},
          "epochs_left_out": [], "single_view_left_out": [f"trk1@{k}" for k in range(71)],
          "single_view_useless": [{"id": "trk1@99"}], "frame_label": "local-enu"}
    _adjust_folder(tmp_path, qc)
    counts = epoch_counts(tmp_path)
    assert counts["solved"] == 7 and counts["single_view"] == 2 and counts["left_out"] == 72
    line = [s for s in summary_lines(tmp_path, RunSummary()) if s.startswith("epochs solved")][0]
    assert "72 left out: 71 far from a two-camera epoch, 1 sigma above" in line
    assert any("72 epochs were left out" in a for a in attention_items(tmp_path))


def test_sigma0_outside_its_interval_scales_the_covariances_and_says_so():
    too_large = variance_factor_test({"sigma0": 4.13, "redundancy": 200}, 0.001, True)
    assert too_large["status"] == "too large" and too_large["applied"] and too_large["factor"] == 4.13
    lo, hi = too_large["interval"]
    assert 0.8 < lo < 1.0 < hi < 1.2
    kept = variance_factor_test({"sigma0": 4.13, "redundancy": 200}, 0.001, False)
    assert kept["status"] == "too large" and not kept["applied"] and kept["factor"] == 1.0
    assert variance_factor_test({"sigma0": 1.02, "redundancy": 200}, 0.001, True)["status"] == "passed"
    small = variance_factor_test({"sigma0": 0.5, "redundancy": 200}, 0.001, True)
    assert small["status"] == "too small" and not small["applied"]  # never shrinks the stated σ
    assert variance_factor_test({"sigma0": None, "redundancy": 0}, 0.001, True)["status"] == "untested"


def test_the_sigma0_failure_is_on_the_first_screen(tmp_path: Path):
    variance = variance_factor_test({"sigma0": 4.13, "redundancy": 200}, 0.001, True)
    _adjust_folder(tmp_path, {"variance_factor": variance, "frame_label": "local-enu"})
    first = attention_items(tmp_path)[0]
    assert "sigma0 = 4.13" in first and "scaled by sigma0^2" in first
    assert any(s.startswith("ATTENTION: trajectory sigma0 = 4.13") for s in summary_lines(tmp_path, RunSummary()))


def test_by_default_a_failed_sigma0_scales_the_covariances_and_opting_out_keeps_them(tmp_path: Path):
    from photogrammetry.config import AdjustmentSection

    default = variance_factor_test({"sigma0": 4.13, "redundancy": 200}, 0.001, AdjustmentSection().scale_by_sigma0)
    assert default["applied"] and default["factor"] == pytest.approx(4.13)
    variance = variance_factor_test({"sigma0": 4.13, "redundancy": 200}, 0.001,
                                    AdjustmentSection(scale_by_sigma0=False).scale_by_sigma0)
    assert not variance["applied"]
    _adjust_folder(tmp_path, {"variance_factor": variance, "frame_label": "local-enu"})
    first = attention_items(tmp_path)[0]
    assert "sigma0 = 4.13" in first and "as solved" in first and "scale_by_sigma0 = true" in first


def test_the_adjust_stage_writes_scaled_covariances(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """End of the adjust stage with a solve whose σ0 fails: the written covariances are σ0² × the solved ones."""
    from photogrammetry.pipeline import stage_adjust
    from tests.pipeline._stage_fakes import fake_adjust_context

    ctx, solved = fake_adjust_context(tmp_path, monkeypatch, sigma0=3.0, redundancy=100, scale=True)
    stage_adjust.build(ctx, tmp_path / "out")
    written = read_trajectories(tmp_path / "out" / "trajectory_local.csv")[0]
    np.testing.assert_allclose(written.cov_m2, 9.0 * solved.cov_m2, rtol=1e-9)
    ctx, solved = fake_adjust_context(tmp_path, monkeypatch, sigma0=3.0, redundancy=100, scale=False)
    stage_adjust.build(ctx, tmp_path / "out2")
    written = read_trajectories(tmp_path / "out2" / "trajectory_local.csv")[0]
    np.testing.assert_allclose(written.cov_m2, solved.cov_m2, rtol=1e-9)


def test_small_errors_are_shown_in_mm():
    class S:
        def __init__(self, x):
            self.rmse_m = self.median_m = self.p95_m = self.max_m = x

    assert "4.2 mm" in length_text(0.0042) and length_text(0.25) == "25.0 cm" and length_text(2.5) == "2.500 m"
    row = error_row(S(0.0042), S(0.0061))
    assert "RMSE 4.2 median 4.2 p95 4.2 max 4.2 mm" in row and row.endswith("6.1 mm")
    assert error_row(S(0.042), S(0.0061)).endswith(" m")


def test_the_clock_is_shown_as_times_with_sigma_never_as_posix_seconds():
    rtk = {"clock_offset_s": 1402567200.123, "clock_offset_sigma_s": 0.021, "track_id": 3,
           "video_start_utc": "2014-06-12T10:00:00.123Z", "video_clock_start_utc": "2014-06-12T10:00:00.000Z",
           "video_clock_error_s": 0.123, "video_clock_error_scale": "UTC - UTC"}
    text = clock_text(rtk)
    assert "video t = 0 at 2014-06-12T10:00:00.123Z UTC (± 0.021 s" in text
    assert "0.123 s behind the log" in text and "1402567200" not in text


def test_an_rtk_disagreement_beyond_ten_sigma_is_on_the_first_screen(tmp_path: Path):
    (tmp_path / "georef").mkdir()
    header = "track_id,frame,t_s,e_m,n_m,u_m,sigma_e_m,sigma_n_m,sigma_u_m\n"
    (tmp_path / "georef" / "trajectory.csv").write_text(header + "1,0,0.0,0,0,0,0.03,0.04,0.1\n" * 3)
    geo = {"georeferenced": True, "rtk": {"status": "compared", "horizontal": {"rmse_m": 2.6e5, "n": 40}}}
    (tmp_path / "georef" / "georef.json").write_text(json.dumps(geo))
    items = attention_items(tmp_path)
    assert any("disagree by 2.6e+05 m RMS" in a and "5200000x" in a for a in items)
    geo["rtk"]["horizontal"]["rmse_m"] = 0.3  # 6 sigma: shown in its table, not on the first screen
    (tmp_path / "georef" / "georef.json").write_text(json.dumps(geo))
    assert not any("disagree" in a for a in attention_items(tmp_path))


def test_the_identity_cuts_are_counted_on_the_summary_from_the_association_file(tmp_path: Path):
    _adjust_folder(tmp_path, {"frame_label": "local-enu"})
    lines = summary_lines(tmp_path, RunSummary())
    assert not any(s.startswith("tracks cut") for s in lines)  # nothing cut: nothing said
    (tmp_path / "observe").mkdir()
    (tmp_path / "observe" / "association.json").write_text(json.dumps({
        "jumps": {"cuts": [{"camera": "left", "track": 2, "t_s": 3.7, "new_track": 7}] * 3,
                  "glitch_rows": {"left": 4, "right": 1}},
        "switch_cuts": [{"camera": "right", "track": 1, "t_s": 6.2, "new_track": 9}]}))
    line = [s for s in summary_lines(tmp_path, RunSummary()) if s.startswith("tracks cut")][0]
    assert "3 at a jump" in line and "1 more in matched pairs" in line and "5 glitch row(s)" in line


def test_the_estimated_camera_clock_is_on_the_summary_and_a_refused_one_asks_for_timestamps(tmp_path: Path):
    _adjust_folder(tmp_path, {"frame_label": "local-enu"})
    (tmp_path / "observe").mkdir()
    path = tmp_path / "observe" / "association.json"
    path.write_text(json.dumps({"clock": None}))
    assert not any("camera clock" in s for s in summary_lines(tmp_path, RunSummary()))  # timestamps given
    clock = {"offset_s": 0.0352, "sigma_s": 0.0061, "epochs": 114, "residual_sigma_px": 0.5, "determined": True,
             "constant": True}
    path.write_text(json.dumps({"clock": clock}))
    line = [s for s in summary_lines(tmp_path, RunSummary()) if "camera clock" in s][0]
    assert "+35.2 ± 6.1 ms" in line and "114 paired epochs" in line
    path.write_text(json.dumps({"clock": clock | {"determined": False, "constant": False}}))
    line = [s for s in summary_lines(tmp_path, RunSummary()) if "camera clock" in s][0]
    assert line.startswith("ATTENTION") and "not constant" in line and "[stereo] timestamps" in line
