"""The live page: the server's token, its event stream (order, ids, replay on reconnect, a slow client that must
not hold the producer back) read with raw sockets, and the page itself in headless Chromium (updates drawn,
overlay images, a reconnect without gaps or duplicates)."""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.live.page import LivePage
from tests._browser import chrome, open_page

SCENE = {
    "title": "test site", "crs": "EPSG:25832", "window_s": 8.0, "units": "m",
    "cameras": [{"name": "left", "e_m": 0.0, "n_m": 0.0, "u_m": 4.0, "heading_deg": 45.0},
                {"name": "right", "e_m": 24.0, "n_m": 0.0, "u_m": 4.0, "heading_deg": -45.0}],
    "control": [{"id": "T01", "role": "control", "e_m": 4.0, "n_m": 12.0},
                {"id": "T02", "role": "control", "e_m": 20.0, "n_m": 12.0},
                {"id": "T03", "role": "check", "e_m": 12.0, "n_m": 18.0}],
    "overlays": ["left", "right"],
}


def update(k: int, pad: int = 0) -> dict:
    """Epoch ``k`` at 25 Hz: P1 walks a circle, P2 a straight line."""
    t = k / 25.0
    a = 0.6 * t
    people = [("P1", 12.0 + 5.0 * math.cos(a), 9.0 + 5.0 * math.sin(a)), ("P2", 3.0 + 0.7 * t, 4.0 + 0.2 * t)]
    positions = [{"id": i, "t_s": t, "e_m": e, "n_m": n, "u_m": 0.9, "cov_en_m2": [[4e-4, 1e-4], [1e-4, 9e-4]],
                  "sigma_h_m": 0.036, "lat": None, "lon": None, "cameras": ["left", "right"]} for i, e, n in people]
    status = {"frames": k, "lost": 0}
    if pad:
        status["pad"] = "x" * pad
    return {"t_s": t, "utc": None, "latency_ms": 40.0, "positions": positions, "overlays": [], "status": status}


def _get(url: str, headers: dict | None = None) -> tuple[int, bytes, str]:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=10) as response:
            return response.status, response.read(), response.headers.get("Content-Type", "")
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read(), ""


class Stream:
    """A raw event-stream reader: ``GET /api/events`` on a plain socket, events parsed as the spec says."""

    def __init__(self, page: LivePage, query: str = "", headers: dict | None = None, rcvbuf: int | None = None):
        self.sock = socket.socket()
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(10)
        self.sock.connect(("127.0.0.1", page.port))
        lines = [f"GET /api/events?token={page.token}{query} HTTP/1.1", "Host: 127.0.0.1"]
        lines += [f"{k}: {v}" for k, v in (headers or {}).items()]
        self.sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        self.file = self.sock.makefile("rb")

    def head(self) -> tuple[int, dict]:
        status = int(self.file.readline().split()[1])
        headers = {}
        while (line := self.file.readline().strip()):
            k, _, v = line.decode().partition(":")
            headers[k.strip().lower()] = v.strip()
        return status, headers

    def event(self) -> dict:
        """The next event or comment: {"id", "event", "data", "retry", "comment"} as present; {} at end of stream."""
        out: dict = {}
        while True:
            line = self.file.readline()
            if not line:
                return out
            line = line.rstrip(b"\n").decode()
            if not line:
                if out:
                    return out
                continue
            field, _, value = line.partition(":")
            out[field or "comment"] = value[1:] if value.startswith(" ") else value

    def updates(self, n: int) -> list[dict]:
        got = []
        while len(got) < n:
            ev = self.event()
            assert ev, f"the stream ended after {len(got)} of {n} updates"
            if "data" in ev and "event" not in ev:
                data = json.loads(ev["data"])
                assert int(ev["id"]) == data["seq"]
                got.append(data)
        return got

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def _wait(condition, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


@pytest.fixture
def page():
    server = LivePage(SCENE, history=100, keepalive_s=0.3).start()
    yield server
    server.stop()


def test_every_route_needs_the_token(page: LivePage):
    base = f"http://127.0.0.1:{page.port}"
    assert page.httpd.server_address[0] == "127.0.0.1"
    for path in ("/", "/live.js", "/api/scene", "/api/events", "/api/overlay?camera=left"):
        assert _get(base + path)[0] == 403, path
        assert _get(base + path + ("&" if "?" in path else "?") + "token=wrong")[0] == 403, path
        assert _get(base + path, {"X-Token": page.token + "x"})[0] == 403, path
    status, body, kind = _get(page.url)
    assert status == 200 and kind.startswith("text/html") and page.token.encode() in body
    for asset in ("live.js", "live.css"):
        assert _get(f"{base}/{asset}?token={page.token}")[0] == 200
    status, body, kind = _get(f"{base}/api/scene", {"X-Token": page.token})
    assert status == 200 and kind == "application/json" and json.loads(body) == SCENE
    assert _get(f"{base}/api/overlay?camera=left&token={page.token}")[0] == 404  # before the first
    jpeg = cv2.imencode(".jpg", np.full((24, 32, 3), 90, np.uint8))[1].tobytes()
    page.set_overlay("left", jpeg)
    status, body, kind = _get(f"{base}/api/overlay?camera=left&token={page.token}")
    assert status == 200 and kind == "image/jpeg" and body == jpeg
    assert _get(f"{base}/api/overlay?camera=right&token={page.token}")[0] == 404
    assert _get(f"{base}/etc/passwd?token={page.token}")[0] == 404


def test_the_stream_carries_the_updates_in_order_and_replays_after_a_reconnect(page: LivePage):
    first = Stream(page)
    status, headers = first.head()
    assert status == 200 and headers["content-type"].startswith("text/event-stream")
    assert first.event() == {"retry": "1000"}
    hello = first.event()
    assert hello["event"] == "hello" and json.loads(hello["data"])["stream"] == page.stream_id
    assert _wait(lambda: page.clients == 1)
    sent = [update(k) for k in range(10)]
    assert [page.publish(u) for u in sent] == list(range(1, 11))
    got = first.updates(10)
    assert [u["seq"] for u in got] == list(range(1, 11))
    assert got[3]["positions"][0]["e_m"] == sent[3]["positions"][0]["e_m"] and got[9]["status"]["frames"] == 9
    assert first.event() == {"comment": "keep-alive"}  # an idle stream's keep-alive (every 0.3 s here)
    first.close()
    assert _wait(lambda: page.clients == 0)  # a client gone while idle is noticed
    for k in range(10, 25):
        page.publish(update(k))  # 11..25, while nobody listens
    again = Stream(page, headers={"Last-Event-ID": "10"})
    assert again.head()[0] == 200
    assert [u["seq"] for u in again.updates(15)] == list(range(11, 26))  # exactly the missed ones
    page.publish(update(25))
    assert again.updates(1)[0]["seq"] == 26
    again.close()
    by_query = Stream(page, query="&last=20")  # EventSource's first connection cannot send the header
    by_query.head()
    assert [u["seq"] for u in by_query.updates(6)] == list(range(21, 27))
    by_query.close()
    header_wins = Stream(page, query="&last=0", headers={"Last-Event-ID": "24"})
    header_wins.head()
    assert [u["seq"] for u in header_wins.updates(2)] == [25, 26]
    header_wins.close()
    fresh = Stream(page)  # no seq named: from the next update on
    fresh.head()
    assert _wait(lambda: page.clients == 1)
    page.publish(update(26))
    assert fresh.updates(1)[0]["seq"] == 27
    fresh.close()
    for k in range(27, 230):
        page.publish(update(k))  # past the ring (100): only the last 100 can be replayed
    late = Stream(page, query="&last=1")
    late.head()
    assert [u["seq"] for u in late.updates(100)] == list(range(131, 231))
    late.close()


def _read_all(page: LivePage, n: int, got: list[int], reconnects: list[int]) -> None:
    """Read updates 1..n as EventSource would: on the end of the stream, reconnect with Last-Event-ID."""
    stream = Stream(page, query="&last=0")
    while True:
        stream.head()
        while (ev := stream.event()):
            if "data" in ev and "event" not in ev:
                got.append(int(ev["id"]))
                if got[-1] == n:
                    return stream.close()
        stream.close()
        reconnects.append(got[-1] if got else 0)
        stream = Stream(page, headers={"Last-Event-ID": str(got[-1] if got else 0)})


def test_a_client_that_does_not_read_never_blocks_publish():
    page = LivePage(SCENE, history=6000).start()  # a client 3000 updates behind is dropped
    try:
        stalled = Stream(page, rcvbuf=4096)  # connected, never reads: its socket fills (4 MB at most), then its queue
        got: list[int] = []
        reconnects: list[int] = []
        thread = threading.Thread(target=_read_all, args=(page, 5000, got, reconnects), daemon=True)
        thread.start()
        assert _wait(lambda: page.clients == 2)
        start = time.perf_counter()
        for k in range(5000):
            page.publish(update(k, pad=4000))  # 20 MB in all: more than the stalled socket holds
        elapsed = time.perf_counter() - start
        assert elapsed < 3.0, f"publishing 5000 updates took {elapsed:.2f} s"
        thread.join(20)
        assert got == list(range(1, 5001)), reconnects  # a reading client gets every one, in order
        assert page.dropped == 1 + len(reconnects)  # the stalled one was dropped (and the reader, if it lagged)
        assert _wait(lambda: page.clients == 0)
        stalled.close()
    finally:
        page.stop()


def test_publish_copes_with_numpy_values_and_nans(page: LivePage):
    stream = Stream(page)
    stream.head()
    assert _wait(lambda: page.clients == 1)
    u = update(0)
    u["positions"][0]["e_m"] = np.float32(1.5)
    u["positions"][0]["cov_en_m2"] = np.eye(2) * 1e-4
    u["positions"][1]["sigma_h_m"] = float("nan")
    page.publish(u)
    got = stream.updates(1)[0]
    assert got["positions"][0]["e_m"] == 1.5 and got["positions"][0]["cov_en_m2"] == [[1e-4, 0.0], [0.0, 1e-4]]
    assert got["positions"][1]["sigma_h_m"] is None
    stream.close()


# ---- the page in headless Chromium ---------------------------------------------------------------------------------
def _open(browser, url: str) -> None:
    open_page(browser, url, "livePage", "conn")


def _js(browser, expression: str):
    return browser.execute_script(f"return {expression}")


def _until(browser, expression: str, timeout: float = 10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if value := _js(browser, expression):
            return value
        time.sleep(0.05)
    return _js(browser, expression)


# Pixels of the canvas within a few levels of a colour: all of them, and in a 7x7 box about a point.
_COUNT = """
const [hex, x, y] = arguments;
const c = document.getElementById("canvas"), g = c.getContext("2d");
const want = [1, 3, 5].map((k) => parseInt(hex.slice(k, k + 2), 16));
const near = (d, i) => Math.abs(d[i] - want[0]) + Math.abs(d[i + 1] - want[1]) + Math.abs(d[i + 2] - want[2]) < 24;
const all = g.getImageData(0, 0, c.width, c.height).data;
let total = 0;
for (let i = 0; i < all.length; i += 4) if (near(all, i)) total += 1;
const box = g.getImageData(Math.round(x) - 3, Math.round(y) - 3, 7, 7).data;
let here = 0;
for (let i = 0; i < box.length; i += 4) if (near(box, i)) here += 1;
return [total, here];
"""


def test_the_page_in_headless_chromium_draws_the_updates_overlays_and_reconnects():
    browser = chrome()
    page = LivePage(SCENE).start()
    shots = os.environ.get("STEREOTRACK_SCREENSHOTS")
    try:
        _open(browser, page.url)
        assert _js(browser, "livePage.state") == "live" and page.clients == 1
        start = time.perf_counter()
        for k in range(300):  # 12 s of a 25 Hz run
            page.publish(update(k))
            time.sleep(max(0.0, start + (k + 1) / 25.0 - time.perf_counter()))
        assert _until(browser, "livePage.received >= 300 && livePage.drawn >= 300")
        live = _js(browser, "{received: livePage.received, drawn: livePage.drawn, redraws: livePage.redraws, "
                            "pending: livePage.pending, seqs: livePage.seqs, ids: livePage.ids(), "
                            "duplicates: livePage.duplicates, missed: livePage.missed}")
        assert live["received"] >= 0.95 * 300 and live["received"] == 300
        assert live["drawn"] == live["received"] and live["pending"] == 0
        assert 0 < live["redraws"] <= live["drawn"] + 2  # coalesced to animation frames; + the first, empty view
        assert live["seqs"] == list(range(1, 301)) and live["duplicates"] == live["missed"] == 0
        assert live["ids"] == ["P1", "P2"]
        rows = browser.find_elements("css selector", "#tracks tbody tr")
        assert [r.get_attribute("data-id") for r in rows] == ["P1", "P2"] and "3.6" in rows[0].text
        assert "300 updates" in browser.find_element("id", "status").text
        last = update(299)["positions"]
        for p in last:
            colour = _js(browser, f"livePage.colour('{p['id']}')")
            xy = browser.execute_script("return livePage.pixel(arguments[0], arguments[1])", p["e_m"], p["n_m"])
            total, here = browser.execute_script(_COUNT, colour, xy["x"], xy["y"])
            assert here >= 9, (p["id"], colour, here)  # the latest point, a filled disc of the track's colour
            assert total >= 300, (p["id"], colour, total)  # and its trail:
            for k in (110, 200, 280):  # the points of 7.6 s (the window is 8 s), 4 s and 0.8 s ago
                q = next(q for q in update(k)["positions"] if q["id"] == p["id"])
                xy = browser.execute_script("return livePage.pixel(arguments[0], arguments[1])", q["e_m"], q["n_m"])
                assert browser.execute_script(_COUNT, colour, xy["x"], xy["y"])[1] >= 2, (p["id"], k)
        assert "ellipses" in browser.find_element("id", "ellipse-scale").text

        jpeg = cv2.imencode(".jpg", cv2.applyColorMap(np.tile(np.arange(0, 256, 2, np.uint8), (72, 1)),
                                                      cv2.COLORMAP_VIRIDIS))[1].tobytes()
        page.set_overlay("left", jpeg)
        page.publish(dict(update(300), overlays=["left"]))
        assert _until(browser, "document.getElementById('overlay-left').naturalWidth") == 128
        assert _js(browser, "document.getElementById('overlay-right').naturalWidth") == 0
        if shots:
            browser.save_screenshot(str(Path(shots) / "live_page.png"))

        errors = _js(browser, "livePage.errors")
        assert page.drop_clients() == 1  # the stream breaks; EventSource comes back with Last-Event-ID
        assert _until(browser, f"livePage.errors > {errors}", 5)
        for k in range(301, 331):  # published while the page reconnects and after: replayed, then live
            page.publish(update(k))
            time.sleep(0.04)
        assert _until(browser, "livePage.lastSeq === 331 && livePage.state === 'live'", 10)
        assert page.clients == 1
        seqs = _js(browser, "livePage.seqs")
        assert seqs == list(range(1, 332))  # strictly increasing, none missing, none twice
        assert _js(browser, "livePage.duplicates + livePage.missed") == 0
        assert _until(browser, "livePage.drawn === 331")
    finally:
        browser.quit()
        page.stop()
