"""Headless Chromium through Selenium for the page tests (Debian's chromium + chromium-driver; no download)."""

from __future__ import annotations

import shutil
import time

import pytest


def chrome():
    """A headless Chrome driver (1400×900), or the test is skipped naming what is missing."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium not installed (the dev extra has it)")
    from selenium.webdriver.chrome.service import Service

    driver = shutil.which("chromedriver")
    if driver is None or shutil.which("chromium") is None:
        pytest.skip("chromium and chromium-driver not installed (`make test` installs Debian's packages as root)")
    options = webdriver.ChromeOptions()
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(driver), options=options)


def open_page(browser, url: str, page_object: str, status_id: str) -> None:
    """Load ``url`` and wait until ``window.<page_object>.ready``; else fail with the page's ``#status_id`` text."""
    browser.get(url)
    for _ in range(200):
        if browser.execute_script(f"return Boolean(window.{page_object} && window.{page_object}.ready)"):
            return
        time.sleep(0.05)
    raise AssertionError("the page did not start: " + browser.find_element("id", status_id).text)
