"""A small two-camera rig for the plan's tests, written as a rig description (so the reader is exercised too).

Two 1024x768 cameras, f = 1300 px, 4 m up, 2 m apart along east at north = 0, both looking at a point 10 m north
and 1.6 m up (convergent); the ground is u = 0 (metres, east-north-up).
"""

from __future__ import annotations

from pathlib import Path

from photogrammetry.planning.rig import read_rig

RIG_TOML = """
[cameras.left]
size_px = [1024, 768]
f_px = 1300.0
position_m = [-1.0, 0.0, 4.0]
look_at_m = [0.0, 10.0, 1.6]

[cameras.right]
size_px = [1024, 768]
f_px = 1300.0
position_m = [1.0, 0.0, 4.0]
look_at_m = [0.0, 10.0, 1.6]
"""


def write_rig(folder: Path, text: str = RIG_TOML) -> Path:
    path = folder / "rig.toml"
    path.write_text(text, encoding="utf-8")
    return path


def rig_site(folder: Path):
    return read_rig(write_rig(folder))
