"""The ensemble benchmark end to end on two reduced test members: render, `stereotrack run`, score, baseline.

A smoke run: the members are the test split's first two, reduced (480 px wide, 8 s, supersample 1; the same
rig, people, world and light), so it checks that every part of the measurement works — not the accuracy,
which the full bench reports (docs/accuracy.md).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from photogrammetry.scene.ensemble import member_spec
from photogrammetry.scene.textures import photo_path

REPO = Path(__file__).resolve().parents[2]
MEMBERS = 2


def test_bench_ensemble_scores_two_reduced_test_members(tmp_path: Path) -> None:
    specs = [member_spec("test", i) for i in range(MEMBERS)]
    missing = [s.world.photo for s in specs if s.world.photo and not photo_path(s.world.photo).is_file()]
    if missing:
        pytest.skip(f"members texture with real photos not found here: {missing[0]} (clone beside ../shared)")
    out = tmp_path / "bench"
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks.bench_ensemble", "--split", "test", "--count", str(MEMBERS),
         "--reduced", "480,8", "--cache", str(tmp_path / "cache"), "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads((out / "ensemble.json").read_text())
    names = [m["name"] for m in report["members"]]
    assert names == [f"test-{i:03d}-reduced" for i in range(MEMBERS)]
    for m in report["members"]:
        assert not m["status"].startswith("render failed"), m["status"]
        s = m["summary"]
        # the truth-side counts are the scene's, whatever the chain did
        assert s["coverage"]["due"] > 0
        assert s["tracker"]["all"]["due"] > 0 and "mota" in s["tracker"]["all"]["mot"]
        # the OpenCV chain calibrated both cameras and resected them on the control points
        for cam in s["opencv_baseline"]["cameras"].values():
            assert 0 < cam["calib_rms_px"] < 1.0 and 0 < cam["pnp_rms_px"] < 2.0 and cam["n_control"] >= 4
        assert m["render_s"] > 0 and m["run_s"] > 0
    assert any(math.isfinite(m["summary"]["overall"].get("rmse_h_m", math.nan)) for m in report["members"])
    table = (out / "ensemble.md").read_text()
    assert "**pooled**" in table and all(n in table for n in names)
    assert (out / "ensemble.png").stat().st_size > 10_000


def test_adjustment_overrides_go_to_a_project_copy_beside_the_members(tmp_path: Path) -> None:
    sys.path.insert(0, str(REPO))
    from benchmarks.bench_ensemble import project_with

    (tmp_path / "project.toml").write_text('[project]\nname = "m"\n', encoding="utf-8")
    assert project_with(tmp_path, []) == tmp_path / "project.toml"
    copy = project_with(tmp_path, ['mode = "joint"'])
    assert copy.parent == tmp_path and copy != tmp_path / "project.toml"
    assert tomllib.loads(copy.read_text(encoding="utf-8"))["adjustment"] == {"mode": "joint"}
    (tmp_path / "project.toml").write_text('[adjustment]\nmode = "two-stage"\n', encoding="utf-8")
    with pytest.raises(SystemExit, match="already"):
        project_with(tmp_path, ['mode = "joint"'])
