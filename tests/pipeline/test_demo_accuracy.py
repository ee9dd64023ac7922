"""The demo's accuracy targets, end to end on full-size renders (1024x768, 2x2 supersampling, 20 s): what
`make demo` prints, held as a regression test. Limits are the issues' acceptance numbers: horizontal RMSE of
all epochs against the true body centroid ≤ 60 mm at 10 m (track 1) and ≤ 40 mm at 6 m (track 2), honest
horizontal covariances (NEES/dof within a factor 3 of 1) and the GNSS clock offset recovered within 20 ms.
Slow: each scene is rendered once (≈ 1 min) into stereotrack's cache."""

from __future__ import annotations

import pytest

from photogrammetry.pipeline.demo import run_demo

pytestmark = pytest.mark.slow

LIMITS_M = {"paper-track1": 0.060, "paper-track2": 0.040}


@pytest.mark.parametrize("preset", sorted(LIMITS_M))
def test_demo_meets_the_accuracy_targets(preset, tmp_path):
    result = run_demo(preset, 0, 20.0, tmp_path / "out")
    acc = result.accuracy
    overall = acc["overall"]
    assert overall["n"] >= 100
    assert overall["rmse_horizontal_m"] <= LIMITS_M[preset]
    assert 1 / 3 <= overall["nees_per_dof_horizontal"] <= 3
    assert abs(acc["rtk_clock_offset"]["error_s"]) < 0.020
