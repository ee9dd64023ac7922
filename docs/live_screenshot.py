"""The live page's screenshot in docs/live.md: a project's streams played in real time, the page opened mid-run.

Run: ``python docs/live_screenshot.py PROJECT.toml RUN_DIR OUT.jpg [--after 12]`` (headless Chromium and
chromium-driver, as the page tests use). The run plays from the start; the page is captured ``--after`` seconds after it comes up.
"""

from __future__ import annotations

import argparse
import socket
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.config import load_config
from photogrammetry.live.app import LiveOptions, run_live


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("project", type=Path)
    parser.add_argument("run", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--after", type=float, default=12.0)
    args = parser.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900"):
        options.add_argument(flag)
    browser = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    live = LiveOptions(port=port, token="screenshot", record=False, batch=False, emit=False)
    with tempfile.TemporaryDirectory() as tmp:
        run = threading.Thread(target=run_live, args=(load_config(args.project), Path(tmp), live, args.run))
        run.start()
        url = f"http://127.0.0.1:{port}/?token=screenshot"
        for _ in range(600):  # the page comes up once the site is loaded and the trackers started
            try:
                urllib.request.urlopen(url, timeout=1).close()
                break
            except OSError:
                time.sleep(0.1)
        started = time.monotonic()  # the streams start with the page
        browser.get(url)
        time.sleep(max(0.0, args.after - (time.monotonic() - started)))
        png = browser.get_screenshot_as_png()
        browser.quit()
        run.join()
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    cv2.imwrite(str(args.out), image, [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
