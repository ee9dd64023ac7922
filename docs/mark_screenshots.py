"""Screenshots of the marking page for docs/marking.md: ``python docs/mark_screenshots.py PROJECT RUN OUT_DIR``.

PROJECT: a project file whose marks file holds marks; RUN: its finished run folder. Writes ``mark_predict.png``
(the first camera with six of its marks, the other points predicted), ``mark_zoom.png`` (a refined mark close
up) and ``mark_review.png`` (the run's residual vectors, the trajectory and the plan view). Needs chromium and
chromium-driver (Debian's packages) and selenium (the dev extra).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

from photogrammetry.config import load_config
from photogrammetry.marking.server import MarkingServer
from photogrammetry.marking.session import MarkingSession


def main(project: str, run: str, out: str) -> None:
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    server = MarkingServer(MarkingSession(load_config(project), Path(run))).start()
    options = webdriver.ChromeOptions()
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1500,860"):
        options.add_argument(flag)
    browser = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        browser.get(server.url)
        while not browser.execute_script("return Boolean(window.markPage && window.markPage.ready)"):
            time.sleep(0.05)
        first = browser.execute_script("return window.markPage.page.state.cameras[0].name")
        browser.execute_async_script("""
            const done = arguments[arguments.length - 1];
            const m = window.markPage, p = m.page, cam = arguments[0];
            const mine = p.marks.filter((x) => x.camera === cam).slice(0, 6).map((x) => x.id);
            p.marks = p.marks.filter((x) => x.camera !== cam || mine.includes(x.id));
            p.selected = p.state.points.findIndex((q) => !mine.includes(q.id));
            m.predict(cam).then(() => { m.refresh(); done(); });""", first)
        browser.save_screenshot(str(out_dir / "mark_predict.png"))
        browser.execute_script("""
            const m = window.markPage, p = m.page, mk = p.marks.find((x) => x.camera === p.camera);
            const q = m.toCanvas(mk.u, mk.v);
            m.zoomAt(q.x, q.y, 12);
            document.getElementById('status').textContent = mk.id + ' refined to (' + mk.u.toFixed(2) + ', '
                + mk.v.toFixed(2) + ') px';""")
        browser.save_screenshot(str(out_dir / "mark_zoom.png"))
        browser.execute_async_script("""
            const done = arguments[arguments.length - 1];
            const m = window.markPage;
            document.getElementById('review').checked = true;
            m.toggleReview(true).then(() => { m.refresh(); done(); });""")
        time.sleep(0.5)
        browser.save_screenshot(str(out_dir / "mark_review.png"))
    finally:
        browser.quit()
        server.stop()


if __name__ == "__main__":
    main(*sys.argv[1:4])
