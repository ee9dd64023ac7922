"""The marking page: target refinement, prediction, saving, the server's guards, and the page in headless Chromium.

One short render of the demo scene's geometry (paper-track1, full size) and its calibrate stage serve every test;
the truth is the renderer's target centres (``truth/targets.csv``).
"""

from __future__ import annotations

import csv
import json
import os
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from georef.control_io import read_marks_csv
from photogrammetry.commands.eval_trackers import _expand_bbox_files
from photogrammetry.config import load_config
from photogrammetry.errors import InputError
from photogrammetry.marking.refine import refine_click
from photogrammetry.marking.server import MarkingServer
from photogrammetry.marking.session import BoxSession, MarkingSession
from photogrammetry.pipeline.runner import run_stages
from photogrammetry.pipeline.stages import STAGES
from photogrammetry.scene import render_scene
from tests._browser import chrome, open_page

CLICK_OFFSET_PX = (1.2, -0.8)  # where a user's click lands off the centre at the zoom one marks at


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("mark") / "paper-track1"
    render_scene("paper-track1", 0, 0.5, root, supersample=2)
    text = (root / "project.toml").read_text().replace('marks = "gcp/gcp_pixels.csv"', 'marks = "gcp/marks.csv"')
    (root / "project.toml").write_text(text)
    config = load_config(root / "project.toml", require_marks=False)
    run_stages(config, [s for s in STAGES if s.name == "calibrate"], show_progress=False)
    return root


@pytest.fixture(scope="module")
def session(scene: Path) -> MarkingSession:
    return MarkingSession(load_config(scene / "project.toml", require_marks=False))


def truth(scene: Path, camera: str) -> dict[str, np.ndarray]:
    with (scene / "truth/targets.csv").open() as handle:
        return {r["id"]: np.array([float(r["u"]), float(r["v"])]) for r in csv.DictReader(handle)
                if r["camera"] == camera and r["visible"] == "1"}


def clicked(session: MarkingSession, camera: str, uv: np.ndarray) -> dict:
    return session.refine(camera, float(uv[0] + CLICK_OFFSET_PX[0]), float(uv[1] + CLICK_OFFSET_PX[1]))


def test_a_click_near_a_target_becomes_its_centre(session: MarkingSession, scene: Path):
    for camera in ("left", "right"):
        errors = []
        for uv in truth(scene, camera).values():
            r = clicked(session, camera, uv)
            assert r["target"], r["reason"]
            errors.append(np.hypot(r["u"] - uv[0], r["v"] - uv[1]))
        errors = np.array(errors)
        assert np.median(errors) < 0.15 and np.mean(errors < 0.3) >= 0.9, np.round(errors, 2)


def test_a_click_away_from_a_target_is_kept_as_clicked(session: MarkingSession):
    gray = session.view("left").gray
    flat = np.full((60, 60), 128, np.uint8)
    r = refine_click(flat, 30.0, 30.0)
    assert not r.target and (r.u_px, r.v_px) == (30.0, 30.0) and "kept as clicked" in r.reason
    edge = np.zeros((60, 60), np.uint8)
    edge[:, 30:] = 255  # a straight edge: no saddle
    assert not refine_click(edge, 30.2, 30.0).target
    assert not refine_click(gray, 2.0, 2.0).target  # the border


def test_six_marks_predict_the_other_points_within_2_px(session: MarkingSession, scene: Path):
    for camera in ("left", "right"):
        true = truth(scene, camera)
        ids = sorted(true)
        marks = [dict(clicked(session, camera, true[i]), id=i, sigma_px=0.2) for i in ids[:6]]
        pred = session.predict(camera, marks)
        assert pred["model"].startswith("calibrated") and not pred["flagged"]
        errors = [np.hypot(*(np.array(pred["predicted"][i]) - true[i])) for i in ids[6:]]
        assert len(errors) >= 5 and max(errors) < 2.0, np.round(errors, 2)


def test_swapped_ids_are_flagged_and_named(session: MarkingSession, scene: Path):
    true = truth(scene, "left")
    ids = sorted(true)[:7]
    marks = [{"id": i, "u": float(true[i][0]), "v": float(true[i][1]), "sigma_px": 0.2} for i in ids]
    marks[0]["id"], marks[3]["id"] = ids[3], ids[0]
    pred = session.predict("left", marks)
    assert {ids[0], ids[3]} <= set(pred["flagged"])
    assert set(pred["swap"]) == {ids[0], ids[3]}
    assert session.predict("left", marks[:3]) == {"needed": 4, "have": 3}


def test_save_writes_the_marks_file_atomically_and_refuses_bad_marks(session: MarkingSession, scene: Path):
    marks_file = scene / "gcp/marks.csv"
    assert not marks_file.exists()  # nothing is written until Save
    true = truth(scene, "right")
    marks = [{"id": i, "camera": "right", "u": float(uv[0]), "v": float(uv[1]), "sigma_px": 0.2}
             for i, uv in sorted(true.items())[:4]]
    for bad, why in (({**marks[0], "u": 5000.0}, "outside"), ({**marks[0], "id": "T99"}, "no such control point"),
                     ({**marks[0], "camera": "third"}, "no camera")):
        with pytest.raises(InputError, match=why):
            session.save(marks + [bad])
        assert not marks_file.exists()
    with pytest.raises(InputError, match="outside the project folder"):
        session.save(marks, "../elsewhere.csv")
    written = session.save(marks)
    assert written == marks_file.resolve()
    back = read_marks_csv(marks_file)
    assert [(m.id, m.camera) for m in back] == [(m["id"], "right") for m in marks]
    assert np.allclose([m.uv_px for m in back], [[m["u"], m["v"]] for m in marks], atol=5e-4)
    marks_file.unlink()


def _get(url: str, headers: dict | None = None) -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=10) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def _post(url: str, body: dict, token: str) -> tuple[int, dict]:
    data = json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"X-Token": token, "Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=10) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def test_the_server_refuses_requests_without_its_token(session: MarkingSession):
    server = MarkingServer(session).start()
    try:
        base = f"http://127.0.0.1:{server.port}"
        assert server.httpd.server_address[0] == "127.0.0.1"
        assert _get(f"{base}/")[0] == 403
        assert _get(f"{base}/api/state?token=wrong")[0] == 403
        assert _get(f"{base}/api/frame?camera=left", {"X-Token": "x" + server.token})[0] == 403
        status, body = _get(f"{base}/api/state", {"X-Token": server.token})
        assert status == 200 and json.loads(body)["cameras"][0]["name"] == "left"
        status, body = _get(server.url)
        assert status == 200 and server.token.encode() in body  # the page's own requests carry it
        status, png = _get(f"{base}/api/frame?camera=left&token={server.token}")
        assert status == 200 and png[:8] == b"\x89PNG\r\n\x1a\n"
        assert _get(f"{base}/api/frame?camera=nope&token={server.token}")[0] == 400
        status, err = _post(f"{base}/api/refine", {"camera": "left", "u": -20, "v": 10}, server.token)
        assert status == 400 and "outside" in err["error"]
        assert _post(f"{base}/api/refine", {"camera": "left"}, server.token)[0] == 400
        assert _get(f"{base}/etc/passwd?token={server.token}")[0] == 404
    finally:
        server.stop()


def test_box_mode_writes_eval_trackers_boxes(scene: Path, tmp_path: Path):
    out = tmp_path / "boxes.txt"
    box = BoxSession(scene / "video/left.avi", 0, out)
    assert box.state()["mode"] == "box"
    with pytest.raises(InputError, match="not inside"):
        box.save_boxes([[1000, 700, 50, 100]])
    assert not out.exists()
    box.save_boxes([[100, 200, 30, 80], [400, 300, 25, 70]])
    assert _expand_bbox_files([f"@{out}", "1,2,3,4"]) == ["100,200,30,80", "400,300,25,70", "1,2,3,4"]


def _open(browser, url: str) -> None:
    open_page(browser, url, "markPage", "status")


def _click_image(browser, u: float, v: float) -> str:
    from selenium.webdriver.common.action_chains import ActionChains

    canvas = browser.find_element("id", "canvas")
    q = browser.execute_script("return window.markPage.imageToCanvas(arguments[0], arguments[1])", u, v)
    before = browser.find_element("id", "status").text
    ActionChains(browser).move_to_element_with_offset(
        canvas, q["x"] - canvas.size["width"] / 2, q["y"] - canvas.size["height"] / 2).click().perform()
    for _ in range(100):
        text = browser.find_element("id", "status").text
        if text != before:
            return text
        time.sleep(0.05)
    return browser.find_element("id", "status").text


def _select(browser, camera: str, point: str) -> None:
    browser.execute_script("document.querySelectorAll('#tabs button').forEach(b => { if (b.textContent === "
                           "arguments[0]) b.click(); })", camera)
    time.sleep(0.2)
    browser.find_element("css selector", f"#points tr[data-id='{point}']").click()


def test_the_page_in_headless_chromium_marks_refines_saves_and_reloads(scene: Path):
    browser = chrome()
    session = MarkingSession(load_config(scene / "project.toml", require_marks=False))
    server = MarkingServer(session).start()
    shots = os.environ.get("STEREOTRACK_SCREENSHOTS")
    try:
        _open(browser, server.url)
        chosen = {}
        for camera in ("left", "right"):
            true = truth(scene, camera)
            point = min(true, key=lambda i: -true[i][1])  # the lowest in the image: the nearest target
            _select(browser, camera, point)
            status = _click_image(browser, true[point][0] + CLICK_OFFSET_PX[0], true[point][1] + CLICK_OFFSET_PX[1])
            assert f"{point} marked in {camera}" in status and "target centre, moved" in status, status
            chosen[camera] = (point, true[point])
        status = _click_image(browser, -40.0, 300.0)
        assert "outside the image" in status
        assert browser.find_element("id", "status").get_attribute("class") == "error"
        assert len(browser.execute_script("return window.markPage.page.marks")) == 2
        if shots:
            browser.save_screenshot(str(Path(shots) / "mark_page.png"))
        browser.find_element("id", "save").click()
        for _ in range(100):
            if "saved" in browser.find_element("id", "status").text:
                break
            time.sleep(0.05)
        marks = {(m.id, m.camera): m.uv_px for m in read_marks_csv(scene / "gcp/marks.csv")}
        assert set(marks) == {(p, c) for c, (p, _) in chosen.items()}
        for camera, (point, uv) in chosen.items():
            assert np.hypot(*(marks[(point, camera)] - uv)) < 0.3
        _open(browser, server.url)  # a reload shows the saved state
        assert "2 marks loaded" in browser.find_element("id", "status").text
        row = browser.find_element("css selector", f"#points tr[data-id='{chosen['left'][0]}']")
        assert "marked" in row.text and "1/2" in row.text
    finally:
        browser.quit()
        server.stop()
        (scene / "gcp/marks.csv").unlink(missing_ok=True)


def test_box_mode_in_headless_chromium_draws_and_saves_a_box(scene: Path, tmp_path: Path):
    from selenium.webdriver.common.action_chains import ActionChains

    browser = chrome()
    out = tmp_path / "left.bbox.txt"
    server = MarkingServer(BoxSession(scene / "video/left.avi", 0, out)).start()
    try:
        _open(browser, server.url)
        canvas = browser.find_element("id", "canvas")
        a = browser.execute_script("return window.markPage.imageToCanvas(300, 200)")
        b = browser.execute_script("return window.markPage.imageToCanvas(360, 340)")
        w, h = canvas.size["width"] / 2, canvas.size["height"] / 2
        ActionChains(browser).move_to_element_with_offset(canvas, a["x"] - w, a["y"] - h).click_and_hold() \
            .move_by_offset(int(b["x"] - a["x"]), int(b["y"] - a["y"])).release().perform()
        boxes = browser.execute_script("return window.markPage.page.boxes")
        assert len(boxes) == 1
        x, y, bw, bh = boxes[0]
        assert abs(x - 300) <= 2 and abs(y - 200) <= 2 and abs(bw - 60) <= 3 and abs(bh - 140) <= 3
        assert "--bbox" in browser.find_element("id", "bbox").text
        assert not out.exists()
        browser.find_element("id", "save").click()
        for _ in range(100):
            if out.exists():
                break
            time.sleep(0.05)
        assert _expand_bbox_files([f"@{out}"]) == [",".join(str(v) for v in boxes[0])]
    finally:
        browser.quit()
        server.stop()


def test_a_missing_marks_file_points_to_the_marking_page(scene: Path):
    assert not (scene / "gcp/marks.csv").exists()
    with pytest.raises(InputError, match="stereotrack mark"):
        load_config(scene / "project.toml")
    assert load_config(scene / "project.toml", require_marks=False).control.marks.name == "marks.csv"


def test_the_mark_command_refuses_what_it_cannot_show(tmp_path: Path, capsys):
    from photogrammetry.cli import main

    assert main(["mark"]) == 2
    assert "give the project file" in capsys.readouterr().err
    assert main(["mark", "--box", str(tmp_path / "nope.avi")]) == 2
    assert "video not found" in capsys.readouterr().err
