"""The observe stage estimates the right camera's clock only without a timestamps file, unless switched off; the
switch reaches the stage's settings (so a changed switch re-runs the stage)."""

from __future__ import annotations

from photogrammetry.config import load_config
from photogrammetry.pipeline import stage_observe

BASE = """[project]
name = "p"
output = "out"
[board]
spec = "chessboard:9x6:80mm"
[cameras.left]
video = "l.avi"
calibration = "cal/*.png"
[cameras.right]
video = "r.avi"
calibration = "cal/*.png"
"""


def _settings(tmp_path, stereo: str) -> dict:
    for name in ("l.avi", "r.avi", "t.csv"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "cal").mkdir(exist_ok=True)
    (tmp_path / "cal" / "a.png").write_bytes(b"x")
    path = tmp_path / "project.toml"
    path.write_text(BASE + stereo, encoding="utf-8")
    return stage_observe.settings(load_config(path))


def test_the_clock_estimate_is_on_only_without_timestamps_and_can_be_switched_off(tmp_path):
    assert _settings(tmp_path, "")["estimate_time_offset"] is True
    assert _settings(tmp_path, '[stereo]\ntimestamps = "t.csv"\n')["estimate_time_offset"] is False
    assert _settings(tmp_path, "[stereo]\nestimate_time_offset = false\n")["estimate_time_offset"] is False
