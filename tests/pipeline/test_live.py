"""``stereotrack live`` end to end on the small rendered scene: streams in, JSON lines out, the run's artifacts from
the live estimates, and the batch re-run of the recorded frames agreeing with them."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import cv2
import pytest

from photogrammetry.cli import main


@pytest.fixture(scope="module")
def project(good: Path) -> Path:
    """The project file of the finished run ``good`` (its folder holds both)."""
    return good.parent / "project.toml"


@pytest.fixture(scope="module")
def live(project: Path, good: Path, tmp_path_factory) -> tuple[Path, list[str]]:
    out = tmp_path_factory.mktemp("live") / "out"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["live", str(project), "--run", str(good), "--out", str(out), "--fast", "--no-page"])
    assert code == 0
    return out, buffer.getvalue().splitlines()


def test_every_epoch_is_a_json_line_with_georeferenced_positions(live, scene: Path):
    out, lines = live
    messages = [json.loads(line) for line in lines if line.startswith("{")]
    frames = int(cv2.VideoCapture(str(scene / "video" / "left.avi")).get(cv2.CAP_PROP_FRAME_COUNT))
    assert len(messages) == frames  # one per frame of the reference camera: none dropped
    positions = [p for m in messages for p in m["positions"]]
    assert len(positions) > 0.3 * frames
    for p in positions:
        assert p["lat"] is not None and p["lon"] is not None and p["sigma_h_m"] > 0
        assert len(p["cov_en_m2"]) == 2 and p["cameras"]
    assert {m.get("crs") for m in messages} == {"EPSG:2100"}  # the project's [output] crs (Greek Grid)
    import pyproj

    to_grid = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:2100", always_xy=True)
    p = positions[len(positions) // 2]
    x, y, _ = to_grid.transform(p["lon"], p["lat"], p["h_ell_m"])  # 3D: the datum shift is geocentric
    assert abs(x - p["crs_xyz"][0]) < 1e-3 and abs(y - p["crs_xyz"][1]) < 1e-3
    summary = json.loads((out / "live.json").read_text())
    assert all(cam["frames"] == frames and cam["lost_frames"] == 0 for cam in summary["streams"].values())
    assert summary["latency_ms"]["n"] == frames


def test_the_live_run_writes_the_artifacts_of_a_run(live):
    out, _ = live
    for name in ("trajectory.csv", "trajectory.geojson", "trajectory.kml", "trajectory.gpx", "trajectory_local.csv"):
        assert (out / "georef" / name).stat().st_size > 0, name
    assert (out / "report" / "report.html").stat().st_size > 0
    assert (out / "positions.jsonl").read_text().count("\n") == json.loads((out / "live.json").read_text())["epochs"]
    for camera in ("left", "right"):
        assert cv2.VideoCapture(str(out / "recorded" / f"{camera}.avi")).read()[0]


def test_the_final_live_trajectory_is_within_the_batch_sigma(live):
    out, lines = live
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["matched"] >= 0.8 * comparison["live_epochs"] > 0
    # causal: no epoch before the association has seen a pair agree, none before the tracker confirmed the person
    assert comparison["live_epochs"] >= 0.5 * comparison["batch_epochs"]
    assert comparison["within_batch_sigma"] >= 0.9, comparison
    assert any("within the batch's 1 sigma" in line for line in lines)


def test_live_needs_a_finished_run_and_says_which_command(project: Path, tmp_path: Path, capsys):
    assert main(["live", str(project), "--run", str(tmp_path / "nothing"), "--fast", "--no-page"]) == 2
    err = capsys.readouterr().err
    assert "stereotrack run" in err and "live mode needs a finished run" in err


@pytest.mark.parametrize("source, expected", [("left", "NAME=URL_OR_FILE"), ("front=x.avi", "not in")])
def test_a_bad_source_is_refused_in_one_line(project: Path, good: Path, tmp_path: Path, capsys, source, expected):
    code = main(["live", str(project), "--run", str(good), "--out", str(tmp_path / "o"), "--source", source,
                 "--fast", "--no-page"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0]


def test_a_missing_stream_file_names_it(project: Path, good: Path, tmp_path: Path, capsys):
    code = main(["live", str(project), "--run", str(good), "--out", str(tmp_path / "o"), "--source",
                 f"left={tmp_path / 'absent.avi'}", "--fast", "--no-page"])
    assert code == 2
    assert "absent.avi" in capsys.readouterr().err



def test_live_from_two_mjpeg_cameras_rides_out_an_outage(project: Path, good: Path, scene: Path, tmp_path: Path):
    """Both cameras as MJPEG-over-HTTP streams on loopback (the scene's videos, looping), the right one dropping
    its connection for 0.8 s: it reconnects, the frames lost are counted, positions go on after it."""
    from tests.photogrammetry._mjpeg_server import MjpegServer
    from tracking.video import iter_frames

    frames = {c: [f.image for f in iter_frames(scene / "video" / f"{c}.avi")] for c in ("left", "right")}
    out = tmp_path / "out"
    with MjpegServer(10.0, frames=frames["left"]) as left, \
            MjpegServer(10.0, frames=frames["right"], drop_after=15, outage_s=0.8) as right:
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            code = main(["live", str(project), "--run", str(good), "--out", str(out), "--no-page", "--no-batch",
                         "--source", f"left={left.url}", "--source", f"right={right.url}", "--duration", "5"])
        lost = len(right.skipped)
    assert code == 0
    summary = json.loads((out / "live.json").read_text())
    streams = summary["streams"]
    assert streams["right"]["gaps"] == 1 and abs(streams["right"]["lost_frames"] - lost) <= 1 and lost >= 5
    assert streams["left"]["gaps"] == 0 and streams["left"]["lost_frames"] == 0
    messages = [json.loads(line) for line in buffer.getvalue().splitlines() if line.startswith("{")]
    assert len(messages) == streams["left"]["frames"]  # every reference frame became an epoch: nothing else lost
    after = [p for m in messages if m["t_s"] > 2.5 for p in m["positions"] if len(p["cameras"]) == 2]
    assert after  # both cameras again after the right one came back
    times = (out / "recorded" / "timestamps.csv").read_text().splitlines()
    assert times[0] == "frame,t_left,t_right" and len(times) - 1 == max(s["frames"] for s in streams.values())


def test_the_live_page_of_a_real_run_receives_and_draws_its_updates(project: Path, good: Path, tmp_path: Path):
    """A live run played in real time with the page served; headless Chromium opens it mid-run: it must receive
    (replayed from the start, then live) and draw at least 95 % of the epochs the run published."""
    import socket
    import threading
    import time
    import urllib.request

    from photogrammetry.config import load_config
    from photogrammetry.live.app import LiveOptions, run_live
    from tests._browser import chrome

    browser = chrome()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    options = LiveOptions(port=port, token="test-token", record=False, batch=False, emit=False)
    summary: dict = {}
    run = threading.Thread(target=lambda: summary.update(run_live(load_config(project), tmp_path / "out", options,
                                                                   good)))
    run.start()
    url = f"http://127.0.0.1:{port}/?token=test-token"
    try:
        for _ in range(200):  # the page comes up once the site is loaded and the trackers primed
            try:
                urllib.request.urlopen(url, timeout=1).close()
                break
            except OSError:
                time.sleep(0.05)
        browser.get(url)
        seen = []
        while run.is_alive():
            seen.append(browser.execute_script("return window.livePage ? window.livePage.received : 0"))
            time.sleep(0.2)
        run.join()
        state = browser.execute_script("return {received: window.livePage.received, drawn: window.livePage.drawn, "
                                       "ids: window.livePage.ids()}")
    finally:
        browser.quit()
    epochs = summary["epochs"]
    assert epochs >= 40 and state["received"] >= 0.95 * epochs, (state, epochs)
    assert state["drawn"] >= 0.95 * epochs and state["ids"]
    assert max(seen) < epochs  # it was open while the run went on, not only at the end


def test_ctrl_c_stops_the_run_and_writes_what_was_estimated(project: Path, good: Path, tmp_path: Path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "photogrammetry", "live", str(project),
                             "--run", str(good), "--out", str(out), "--no-page", "--no-batch"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    start = time.monotonic()
    while len(lines) < 30 and time.monotonic() - start < 120:  # 3 s of epochs at 10 fps, in real time
        lines.append(proc.stdout.readline())
    proc.send_signal(signal.SIGINT)
    try:
        rest, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # faulthandler writes every thread's stack to stderr
        rest, err = proc.communicate()
        pytest.fail(f"no exit 120 s after Ctrl-C; the stacks:\n{err[-8000:]}")
    assert proc.returncode == 0, err
    summary = json.loads((out / "live.json").read_text())
    assert summary["interrupted"] and 30 <= summary["epochs"] < 50, summary["epochs"]
    assert (out / "positions.jsonl").read_text().count("\n") == summary["epochs"]
    assert (out / "georef" / "trajectory.csv").is_file()
    assert "stopped (Ctrl-C)" in err
