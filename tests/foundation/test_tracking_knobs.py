"""Every tracker setting reachable from [tracking], one name each, with one-line errors."""

from __future__ import annotations

import dataclasses

import pytest

from photogrammetry.config import load_config
from photogrammetry.errors import InputError
from photogrammetry.pipeline.stage_track import tracker_settings
from tracking.human.tracker import HumanTrackerSettings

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


def _load(tmp_path, tracking: str, check: bool = True):
    for name in ("l.avi", "r.avi"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "cal").mkdir(exist_ok=True)
    (tmp_path / "cal" / "a.png").write_bytes(b"x")
    path = tmp_path / "project.toml"
    path.write_text(BASE + tracking, encoding="utf-8")
    cfg = load_config(path)
    if check:
        tracker_settings(cfg.tracking, cfg.source)
    return cfg


def test_nested_and_top_level_tracker_settings_reach_the_tracker(tmp_path):
    cfg = _load(tmp_path, """[tracking]
stop_hold_s = 12.0
split_merged = false
bootstrap_span_s = 20
[tracking.tracks]
confirm_min_age_s = 0.5
appearance_confirms = false
[tracking.background.dynamic]
""")
    s = tracker_settings(cfg.tracking)
    assert s.tracks.stop_hold_s == 12.0 and s.split_merged is False and s.bootstrap_span_s == 20.0
    assert s.tracks.confirm_min_age_s == 0.5 and s.tracks.appearance_confirms is False
    default = HumanTrackerSettings()
    assert s.background == dataclasses.replace(default.background, scale=cfg.tracking.background_scale)
    assert s.motion == default.motion


@pytest.mark.parametrize("tracking, words", [
    ("[tracking]\nconfirm_min_age_s = 1\n", "unknown key 'confirm_min_age_s' in [tracking]"),
    ("[tracking.tracks]\nconfirm_min_age = 1\n", "unknown key 'confirm_min_age' in [tracking.tracks]"),
    ("[tracking.tracks]\nstop_hold_s = 5\n", "set it as [tracking] stop_hold_s"),
    ("[tracking.background]\nscale = 2\n", "set it as [tracking] background_scale"),
    ("[tracking.tracks]\nmin_hits = 2.5\n", "[tracking.tracks] min_hits must be an integer"),
    ("[tracking]\ntracks = 3\n", "write it as the table [tracking.tracks]"),
    ("[tracking]\nknobs = 3\n", "unknown key 'knobs' in [tracking]"),
])
def test_bad_tracker_settings_are_refused_in_one_line(tmp_path, tracking, words):
    with pytest.raises(InputError) as err:
        _load(tmp_path, tracking)
    msg = str(err.value)
    assert words in msg and "\n" not in msg and "project.toml" in msg


def test_tracker_settings_survive_the_round_trip_through_toml(tmp_path):
    import tomllib

    from photogrammetry.config import config_from_dict, config_to_toml

    cfg = _load(tmp_path, "[tracking]\nsplit_merged = false\n[tracking.tracks]\nconfirm_min_age_s = 0.5\n")
    again = config_from_dict(tomllib.loads(config_to_toml(cfg)), cfg.source)
    assert again.tracking == cfg.tracking
