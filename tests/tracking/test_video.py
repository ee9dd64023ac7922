"""tracking.video: streaming reader, probe, damage and bad-input handling."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tracking.errors import InputError
from tracking.video import Frame, VideoReader, count_frames, iter_frames, probe_video

sys.path.insert(0, str(Path(__file__).parent))
from _matroska import write_matroska  # noqa: E402


def _write(path: Path, n: int, *, fourcc: str = "MJPG", fps: float = 25.0, color: bool = True,
           size: tuple[int, int] = (160, 120)) -> Path:
    w, h = size
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h), color)
    assert writer.isOpened()
    for i in range(n):
        img = np.full((h, w, 3), 20 + 4 * i, np.uint8)
        img[:, :, 2] = 200 - 3 * i
        cv2.putText(img, str(i), (10, 60), cv2.FONT_HERSHEY_SIMPLEX, 1, (255, 255, 255), 2)
        writer.write(img if color else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    writer.release()
    return path


def test_iter_frames_yields_indexed_bgr_frames(tmp_path):
    path = _write(tmp_path / "a.avi", 30, fps=20.0)
    frames = list(iter_frames(path))
    assert [f.index for f in frames] == list(range(30))
    assert np.allclose([f.t_s for f in frames], np.arange(30) / 20.0)
    assert all(f.image.shape == (120, 160, 3) and f.image.dtype == np.uint8 for f in frames)
    # brightness ramp survives the codec: the frames come in file order
    means = [float(f.image[:, :, 0].mean()) for f in frames]
    assert np.all(np.diff(means) > 0)
    assert frames[3].gray.shape == (120, 160)


def test_start_stop_step_keep_file_numbering(tmp_path):
    path = _write(tmp_path / "a.avi", 20)
    idx = [f.index for f in iter_frames(path, start=3, stop=15, step=4)]
    assert idx == [3, 7, 11]
    reader = VideoReader(path, stop=5)
    assert len(list(reader)) == 5 and not reader.truncated


def test_probe_and_count(tmp_path):
    path = _write(tmp_path / "a.avi", 12, fps=30.0, size=(200, 100))
    info = probe_video(path)
    assert (info.width_px, info.height_px, info.frame_count, info.fps) == (200, 100, 12, 30.0)
    assert info.is_color and info.fourcc == "MJPG"
    assert count_frames(path) == 12
    assert probe_video(path, fps=10.0).fps == 10.0


def test_truncated_video_keeps_frames_before_damage(tmp_path, caplog):
    path = _write(tmp_path / "full.avi", 50)
    data = path.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    reader = VideoReader(cut)
    with caplog.at_level(logging.WARNING, logger="tracking.video"):
        frames = list(reader)
    assert 20 <= len(frames) < 50
    assert reader.truncated and "truncated" in reader.damage
    assert any("cut.avi" in r.message for r in caplog.records)
    assert [f.index for f in frames] == list(range(len(frames)))


def test_complete_video_is_not_flagged(tmp_path):
    reader = VideoReader(_write(tmp_path / "a.avi", 10))
    assert len(list(reader)) == 10
    assert not reader.truncated and reader.damage is None


def test_grayscale_video_is_flagged_and_optionally_refused(tmp_path):
    path = _write(tmp_path / "g.avi", 5, color=False)
    info = probe_video(path)
    assert not info.is_color
    frame = next(iter_frames(path))
    assert frame.image.shape == (120, 160, 3)
    with pytest.raises(InputError, match="grayscale"):
        VideoReader(path, require_color=True)


@pytest.mark.parametrize("content", [b"", b"\x00garbage" * 500])
def test_empty_or_junk_file_raises_input_error_naming_it(tmp_path, content):
    path = tmp_path / "bad.avi"
    path.write_bytes(content)
    with pytest.raises(InputError, match="bad.avi"):
        list(iter_frames(path))


def test_missing_file_and_folder_raise(tmp_path):
    with pytest.raises(InputError, match="not found"):
        probe_video(tmp_path / "nope.avi")
    with pytest.raises(InputError, match="folder"):
        probe_video(tmp_path)


def test_mp4_cut_before_index_is_unreadable(tmp_path):
    path = _write(tmp_path / "a.mp4", 20, fourcc="mp4v")
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(InputError, match="cut.mp4"):
        probe_video(cut)


def test_bad_parameters(tmp_path):
    path = _write(tmp_path / "a.avi", 3)
    with pytest.raises(InputError):
        VideoReader(path, step=0)
    with pytest.raises(InputError):
        VideoReader(path, start=5, stop=2)
    with pytest.raises(InputError):
        VideoReader(path, fps=-1.0)


def test_frame_validates_its_image():
    with pytest.raises(InputError):
        Frame(0, 0.0, np.zeros((4, 4), np.uint8))
    with pytest.raises(InputError):
        Frame(0, 0.0, np.zeros((4, 4, 3), np.float32))


def test_real_thesis_clip_counts(shared_data):
    path = shared_data / "thesis_tracker_videos" / "robot.avi"
    info = probe_video(path)
    assert (info.width_px, info.height_px, info.frame_count) == (640, 480, 1401)
    reader = VideoReader(path, stop=50)
    assert len(list(reader)) == 50


def _ramp(n: int) -> list[np.ndarray]:
    return [np.full((48, 64, 3), 10 + 8 * i, np.uint8) for i in range(n)]


def test_the_containers_presentation_times_show_a_recorders_dropped_frames(tmp_path):
    """A 25 fps recording that lost frames 4, 8 and 9: the container's timestamps keep the gaps, frame / fps
    does not; ``container_times_s`` gives the container's, and nothing where they agree with frame / fps."""
    times_ms = [0, 40, 80, 120, 200, 240, 280, 400, 440, 480]
    reader = VideoReader(write_matroska(tmp_path / "drops.mkv", _ramp(10), times_ms, 25.0))
    frames = list(reader)
    assert [f.index for f in frames] == list(range(10))
    assert np.allclose(reader.container_times_s(), np.array(times_ms) / 1000.0)
    steady = VideoReader(write_matroska(tmp_path / "steady.mkv", _ramp(10), [40 * k for k in range(10)], 25.0))
    list(steady)
    assert steady.container_times_s() is None
    avi = VideoReader(_write(tmp_path / "a.avi", 10))
    list(avi)
    assert avi.container_times_s() is None
