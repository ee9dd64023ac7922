"""The live mode's stream readers: files in real time, a loopback MJPEG camera with an outage, errors, stop()."""

from __future__ import annotations

import json
import logging
import re
import socket
import sys
import time
from pathlib import Path

import cv2
import pytest

from photogrammetry.errors import InputError
from photogrammetry.live.streams import StreamEnd, StreamFrame, StreamSet

sys.path.insert(0, str(Path(__file__).parent))
from _mjpeg_server import MjpegServer, decode_index, draw_index  # noqa: E402

pytestmark = pytest.mark.timeout(60)


def write_video(path: Path, frames: int = 30, fps: float = 10.0, size: tuple[int, int] = (160, 120)) -> Path:
    """An MJPG .avi whose frame k shows k as the block pattern."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    assert writer.isOpened()
    for k in range(frames):
        writer.write(draw_index(k, *size))
    writer.release()
    return path


def collect(streams: StreamSet, timeout_s: float = 10.0) -> list[StreamFrame | StreamEnd]:
    return list(streams.items(timeout_s=timeout_s))


def frames_of(items, camera: str) -> list[StreamFrame]:
    return [it for it in items if isinstance(it, StreamFrame) and it.camera == camera]


def test_a_file_plays_in_real_time_every_frame_once_in_order(tmp_path):
    video = write_video(tmp_path / "a.avi")
    started = time.monotonic()
    streams = StreamSet({"a": video}).start()
    items = collect(streams)
    frames = frames_of(items, "a")
    assert [f.index for f in frames] == list(range(30))
    assert [decode_index(f.image) for f in frames] == list(range(30))
    assert all(f.t_s == pytest.approx(f.index / 10.0) for f in frames)
    assert all(f.image.shape == (120, 160, 3) and f.image.dtype == "uint8" for f in frames)
    arrived = [f.arrived_s for f in frames]
    assert arrived[0] - started < 1.0
    assert 2.85 <= arrived[-1] - arrived[0] <= 3.6  # 29 frame times at 10 fps = 2.9 s, not faster, not much slower
    assert all(a - arrived[0] >= f.index / 10.0 - 0.02 for a, f in zip(arrived, frames))  # no frame before its time
    assert items[-1] == StreamEnd("a", "end of file", 30, False)
    summary = json.loads(json.dumps(streams.summary()))["a"]
    assert summary["frames"] == 30 and summary["fps"] == 10.0 and summary["size"] == [160, 120]
    assert summary["ended"] == "end of file" and summary["error"] is False

    fast = StreamSet({"a": video}, realtime=False).start()
    items = collect(fast)
    frames = frames_of(items, "a")
    assert [f.index for f in frames] == list(range(30)) and isinstance(items[-1], StreamEnd)
    assert frames[-1].arrived_s - frames[0].arrived_s < 1.5  # as fast as decoded: far under 2.9 s
    assert frames[-1].t_s == pytest.approx(2.9)  # stream time is still index / fps


def test_two_files_at_once_interleave_and_both_end(tmp_path):
    sources = {"left": write_video(tmp_path / "l.avi", frames=10, fps=10.0),
               "right": write_video(tmp_path / "r.avi", frames=25, fps=25.0, size=(320, 240))}
    streams = StreamSet(sources).start()
    items = collect(streams)
    for name, count in (("left", 10), ("right", 25)):
        assert [decode_index(f.image) for f in frames_of(items, name)] == list(range(count))
    ends = [it for it in items if isinstance(it, StreamEnd)]
    assert sorted((e.camera, e.reason, e.frames, e.error) for e in ends) == [
        ("left", "end of file", 10, False), ("right", "end of file", 25, False)]
    first_half = [it.camera for it in items[:15]]
    assert "left" in first_half and "right" in first_half  # played side by side, not one after the other
    arrived = [it.arrived_s for it in items if isinstance(it, StreamFrame)]
    assert all(b >= a - 0.05 for a, b in zip(arrived, arrived[1:]))  # one queue, in arrival order


def test_mjpeg_stream_reconnects_after_an_outage_and_counts_the_lost_frames(caplog):
    caplog.set_level(logging.INFO, logger="stereotrack.live")
    with MjpegServer(fps=10.0, drop_after=9, outage_s=1.0) as camera:
        streams = StreamSet({"cam": camera.url}, reconnect_wait_s=0.1, give_up_s=5.0).start()
        frames = []
        try:
            for item in streams.items(timeout_s=8.0):
                assert isinstance(item, StreamFrame), item
                frames.append(item)
                if decode_index(item.image) >= 30:
                    break
        finally:
            streams.stop()
        truth = [decode_index(f.image) for f in frames]
        skipped = camera.skipped
        assert camera.refused >= 1  # the reader really knocked during the outage
    assert truth[:10] == list(range(10)) and truth[-1] >= 30
    assert all(b > a for a, b in zip(truth, truth[1:])), truth  # no duplicates, in order
    assert set(truth) == set(range(truth[-1] + 1)) - set(skipped)  # every frame the server sent arrived
    assert 5 <= len(skipped) <= 15, skipped  # an outage of 1 s at 10 fps
    [gap] = streams.gaps
    assert gap.camera == "cam" and gap.after_index == 9
    assert abs(gap.lost_frames - len(skipped)) <= 1, (gap, skipped)
    assert gap.start_s == frames[9].t_s and gap.end_s == frames[10].t_s > gap.start_s
    assert [f.index for f in frames[:10]] == list(range(10))
    assert all(abs(f.index - k) <= 1 for f, k in zip(frames, truth)), [(f.index, k) for f, k in zip(frames, truth)]
    assert frames[10].index == 9 + gap.lost_frames + 1
    assert all(b.index == a.index + 1 for a, b in zip(frames[10:], frames[11:]))
    assert all(b.t_s > a.t_s for a, b in zip(frames, frames[1:]))
    summary = streams.summary()["cam"]
    assert summary["gaps"] == 1 and summary["lost_frames"] == gap.lost_frames and summary["size"] == [160, 120]
    assert summary["fps"] == pytest.approx(10.0, rel=0.2), summary  # measured: the mpjpeg demuxer says 25
    assert summary["ended"] == "stopped"
    messages = [r.getMessage() for r in caplog.records if r.name == "stereotrack.live"]
    assert any("cam" in m and "dropped" in m for m in messages), messages
    assert any("cam" in m and f"{gap.lost_frames} frames lost" in m for m in messages), messages


def test_a_camera_back_at_another_frame_size_ends_with_an_error():
    """A camera restarts when its resolution changes (within one connection OpenCV's FFmpeg backend would scale the
    new frames to the first frame's size, unnoticeable), so the change shows after a reconnect."""
    with MjpegServer(fps=20.0, drop_after=4, outage_s=0.3, resize_at=5) as camera:
        streams = StreamSet({"cam": camera.url}, reconnect_wait_s=0.1, give_up_s=5.0).start()
        items = collect(streams)
    assert [f.index for f in frames_of(items, "cam")] == list(range(5))
    end = items[-1]
    assert isinstance(end, StreamEnd) and end.error and end.frames == 5
    assert "320x240" in end.reason and "160x120" in end.reason


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_url_nobody_serves_ends_with_an_error_naming_it_within_give_up_s():
    url = f"http://viewer:secret@127.0.0.1:{free_port()}/stream.mjpg"
    began = time.monotonic()
    streams = StreamSet({"gone": url}, reconnect_wait_s=0.1, give_up_s=1.0).start()
    assert time.monotonic() - began < 0.5  # start() does not wait for URLs
    [end] = collect(streams, timeout_s=5.0)
    took = time.monotonic() - began
    assert isinstance(end, StreamEnd) and end.camera == "gone" and end.error and end.frames == 0
    assert url.replace(":secret", ":***") in end.reason and "secret" not in end.reason and "\n" not in end.reason
    assert 1.0 <= took < 4.0
    assert streams.summary()["gone"]["error"] is True


def test_a_missing_or_unreadable_file_is_an_input_error_naming_it(tmp_path):
    missing = tmp_path / "nope.avi"
    with pytest.raises(InputError, match=re.escape(str(missing))):
        StreamSet({"a": missing}).start()
    junk = tmp_path / "junk.avi"
    junk.write_text("not a video")
    with pytest.raises(InputError, match=re.escape(str(junk)) + ".*fix"):
        StreamSet({"a": write_video(tmp_path / "ok.avi", frames=3), "b": junk}).start()


def test_stop_ends_every_reader_promptly(tmp_path):
    with MjpegServer(fps=10.0) as camera:
        streams = StreamSet({"file": write_video(tmp_path / "a.avi", frames=100), "url": camera.url}).start()
        seen = set()
        for item in streams.items(timeout_s=5.0):
            seen.add(item.camera)
            if seen == {"file", "url"}:
                break
        began = time.monotonic()
        streams.stop()
        assert time.monotonic() - began < 1.5
        rest = collect(streams, timeout_s=1.0)  # what was queued before stop(), then both ends
        assert time.monotonic() - began < 2.0
        ends = [it for it in rest if isinstance(it, StreamEnd)]
        assert sorted((e.camera, e.reason, e.error) for e in ends) == [("file", "stopped", False),
                                                                      ("url", "stopped", False)]
        for end in ends:
            assert not any(it.camera == end.camera for it in rest[rest.index(end) + 1:])  # nothing after its end
        assert not any(t.is_alive() for t in streams._threads)


def test_a_stop_request_set_from_elsewhere_ends_every_camera_while_items_waits(tmp_path):
    """``items(stop_when=...)`` stops the set within ``STOP_POLL_S`` of the request, with no frame arriving (the
    files here are slower than that) and without the consumer calling ``stop()``: how Ctrl-C reaches it."""
    import threading

    from photogrammetry.live.streams import STOP_POLL_S

    streams = StreamSet({"a": write_video(tmp_path / "a.avi", frames=20, fps=1.0)}).start()
    request = threading.Event()
    items = []
    for item in streams.items(timeout_s=10.0, stop_when=request):
        items.append(item)
        if len(items) == 1:
            began = time.monotonic()
            threading.Timer(0.1, request.set).start()
    assert time.monotonic() - began < 0.1 + STOP_POLL_S + 0.5  # not the 1 s of the next frame, let alone 19 s
    assert [type(it) for it in items] == [StreamFrame, StreamEnd] and items[-1].reason == "stopped"


def test_the_first_ctrl_c_is_a_request_the_second_interrupts():
    """``live.app.CtrlC``: SIGINT within it sets ``requested`` and raises nothing (so it never lands inside a
    lock or a half-done update); a second one raises ``KeyboardInterrupt``; on exit the earlier handler is back."""
    import os
    import signal

    from photogrammetry.live.app import CtrlC

    before = signal.getsignal(signal.SIGINT)
    with CtrlC() as ctrl_c:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert ctrl_c.requested.is_set()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
    assert signal.getsignal(signal.SIGINT) is before
