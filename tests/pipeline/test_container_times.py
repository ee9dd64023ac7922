"""Frame times from the container: a recorder's dropped frames reach the observe stage without a timestamps file.

The track stage records each decoded frame's presentation time where the container's differ from frame / fps
(``video_<camera>.json`` ``container_times_s``); ``frame_times`` uses them when the project gives no
``[stereo] timestamps`` (the file, when given, still wins)."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from photogrammetry.config import TrackingSection
from photogrammetry.pipeline.stage_track import _track_one
from photogrammetry.pipeline.timestamps import frame_times

sys.path.insert(0, str(Path(__file__).parents[1] / "tracking"))
from _matroska import write_matroska  # noqa: E402

TIMES_MS = [0, 40, 80, 120, 200, 240, 280, 400, 440, 480, 520, 560]  # frames 4, 8 and 9 dropped at 25 fps


def _config(video: Path, timestamps: Path | None = None):
    return SimpleNamespace(stereo=SimpleNamespace(timestamps=timestamps),
                           cameras={"left": SimpleNamespace(video=video)})


def test_the_track_stage_records_the_gaps_and_the_observe_stage_times_frames_by_them(tmp_path):
    frames = [np.full((96, 128, 3), 40 + 6 * k, np.uint8) for k in range(len(TIMES_MS))]
    video = write_matroska(tmp_path / "left.mkv", frames, TIMES_MS, 25.0)
    info = _track_one("left", str(video), TrackingSection(), str(tmp_path))
    assert info["frames"] == len(TIMES_MS) and info["fps"] == 25.0
    assert np.allclose(info["container_times_s"], np.array(TIMES_MS) / 1000.0)
    times = frame_times(_config(video), "left", info["frames"], info["fps"], info["container_times_s"])
    assert np.allclose(times, np.array(TIMES_MS) / 1000.0)  # not frame / fps: 0.16 s at frame 4, not 0.2
    assert np.allclose(frame_times(_config(video), "left", 12, 25.0, None), np.arange(12) / 25.0)
    csv = tmp_path / "timestamps.csv"
    csv.write_text("frame,t_left\n" + "".join(f"{k},{k / 25.0 + 1.0}\n" for k in range(12)))
    given = frame_times(_config(video, csv), "left", 12, 25.0, info["container_times_s"])
    assert np.allclose(given, np.arange(12) / 25.0 + 1.0)  # the project's file wins
