"""Shared fixtures: where the real data lives (a skip when it is absent), headless Chromium, a toy project."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path to ../shared/data; skips the test with a clear reason when it is not beside the clone."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real test data not found at {SHARED_DATA} (clone stereotrack beside ../shared to run)")
    return SHARED_DATA


CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--enable-logging=stderr", "--v=0",
)


@pytest.fixture(scope="session")
def chromium(tmp_path_factory):
    """``load(path) -> (dom, console_lines)``: open a local page in headless Chromium.

    ``console_lines`` are the page's console messages (errors, uncaught exceptions). Skips when Chromium
    is absent (``make test`` installs Debian's package where it can).
    """
    import shutil
    import subprocess

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("headless Chromium not installed (apt-get install chromium; `make test` does it as root)")

    def load(path: Path) -> tuple[str, list[str]]:
        profile = tmp_path_factory.mktemp("chromium-profile")
        result = subprocess.run(
            [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom", Path(path).resolve().as_uri()],
            capture_output=True, text=True, timeout=120,
        )
        console = [line for line in result.stderr.splitlines() if ":CONSOLE" in line]
        return result.stdout, console

    return load


@pytest.fixture
def toy_config(tmp_path: Path):
    """A minimal valid ProjectConfig in ``tmp_path`` (a placeholder video and calibration path) for runner tests."""
    from photogrammetry.config import BoardSection, CameraSection, ProjectConfig, ProjectSection

    video = tmp_path / "v.avi"
    video.write_bytes(b"x")
    cam = CameraSection(video=video, calibration=str(tmp_path / "c.json"))
    board = BoardSection("chessboard:9x6:25mm")
    return ProjectConfig(tmp_path / "p.toml", ProjectSection("t", tmp_path / "out"), board, {"left": cam, "right": cam})
