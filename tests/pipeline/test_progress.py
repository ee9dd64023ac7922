"""Progress with ETA on a terminal, silence elsewhere; the track stage feeds its bar the frames done."""

from __future__ import annotations

import io
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np

from photogrammetry.config import TrackingSection
from photogrammetry.pipeline import stage_track
from photogrammetry.pipeline.runner import progress_bar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_shows_on_a_terminal_only(monkeypatch):
    ctx = SimpleNamespace(show_progress=True)
    monkeypatch.setattr("sys.stderr", _Tty())
    bar = progress_bar(ctx, "track", 100, "frames")
    bar.update(50)
    assert not bar.disable
    bar.close()
    monkeypatch.setattr("sys.stderr", io.StringIO())  # a log file or a test capturing the error line
    assert progress_bar(ctx, "track", 100, "frames").disable
    monkeypatch.setattr("sys.stderr", _Tty())
    assert progress_bar(SimpleNamespace(show_progress=False), "track", 100, "frames").disable


def _video(path: Path, n: int = 40) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (160, 120))
    rng = np.random.default_rng(0)
    background = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    for k in range(n):
        img = background.copy()
        cv2.rectangle(img, (10 + 2 * k, 40), (30 + 2 * k, 100), (255, 255, 255), -1)
        writer.write(img)
    writer.release()
    return path


def test_the_track_stage_counts_every_frame_of_both_videos(tmp_path: Path, monkeypatch):
    class Recorder:
        def __init__(self, total):
            self.total, self.n, self.closed = total, 0, False

        def update(self, k):
            self.n += k

        def close(self):
            self.closed = True

    bars: list[Recorder] = []
    monkeypatch.setattr(stage_track, "progress_bar", lambda ctx, stage, total, unit: bars.append(Recorder(total))
                        or bars[-1])
    cams = {name: SimpleNamespace(video=_video(tmp_path / f"{name}.avi")) for name in ("left", "right")}
    ctx = SimpleNamespace(config=SimpleNamespace(cameras=cams, tracking=TrackingSection()), idle=lambda: None,
                          map_jobs=None)
    out = tmp_path / "out"
    out.mkdir()
    stage_track.build(ctx, out)
    assert bars[0].total == 80 and bars[0].closed
    assert bars[0].n == 80


def test_observe_and_adjust_show_a_bar_against_their_last_duration(tmp_path, monkeypatch):
    import time

    from photogrammetry.pipeline.runner import Stage, run_stages
    from photogrammetry.pipeline.stages import STAGES

    assert {s.name for s in STAGES if s.timed_progress} == {"observe", "adjust"}
    monkeypatch.setattr("sys.stderr", _Tty())
    seen = []
    real = progress_bar

    def spy(ctx, stage, total, unit):
        bar = real(ctx, stage, total, unit)
        seen.append((stage, total, unit, bar))
        return bar

    monkeypatch.setattr("photogrammetry.pipeline.runner.progress_bar", spy)
    config = SimpleNamespace(project=SimpleNamespace(output=tmp_path / "out"))
    stages = [Stage("adjust", lambda ctx, out: time.sleep(2.2), timed_progress=True)]
    run_stages(config, stages)  # the first run has no previous duration: no bar
    assert seen == []
    run_stages(config, stages, force=True)
    (stage, total, unit, bar), = seen
    assert stage == "adjust" and unit == "s" and 2.2 <= total < 4 and bar.n >= 1.5
