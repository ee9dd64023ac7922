"""Ctrl-C during tracking and during adjustment: no partial artifact, and the rerun resumes where it stopped
(finished stages reused, not redone) with outputs identical to an uninterrupted run.

The run is a real ``stereotrack run`` process in its own session; SIGINT goes to its whole process group,
as a terminal's Ctrl-C does (tracking workers included). The moment is found without hooks: the output
folder is polled for the stage's temporary folder (``.tmp-track-*`` / ``.tmp-adjust-*``), which exists
exactly while that stage is being built.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from photogrammetry.cli import main
from photogrammetry.pipeline import STAGE_NAMES
from photogrammetry.scene import cached_render

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    """A user's copy of the small demo scene (views without a detectable board skipped at 640x480)."""
    cached = Path(cached_render("paper-track2", 1, 5.0, supersample=1, size=(640, 480)).root)
    root = tmp_path_factory.mktemp("interrupt") / "scene"
    shutil.copytree(cached, root)
    path = root / "project.toml"
    assert "skip_missing = true" in path.read_text()  # the scene's project skips undetected boards itself
    return path


@pytest.fixture(scope="module")
def reference(project: Path) -> Path:
    """An uninterrupted run."""
    out = project.parent / "reference"
    assert main(["run", str(project), "--out", str(out)]) == 0
    return out


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def records(out: Path) -> dict[str, str]:
    """Each finished stage's ``stage.json`` bytes (fingerprint and finish time), by stage."""
    return {s: (out / s / "stage.json").read_text() for s in STAGE_NAMES if (out / s / "stage.json").is_file()}


def interrupt_during(stage: str, project: Path, out: Path, delay_s: float) -> subprocess.CompletedProcess:
    """Start ``stereotrack run``, send SIGINT to its process group ``delay_s`` after ``stage`` starts building."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "photogrammetry", "run", str(project), "--out", str(out)],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 240
    try:
        while not list(out.glob(f".tmp-{stage}-*")):
            assert proc.poll() is None, f"the run ended before stage {stage} started: {proc.communicate()}"
            assert time.monotonic() < deadline, f"stage {stage} never started"
            time.sleep(0.002)
        time.sleep(delay_s)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


def assert_interrupted_cleanly(proc: subprocess.CompletedProcess, out: Path, finished: tuple[str, ...]) -> None:
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.splitlines()[-1].startswith("stereotrack: interrupted"), proc.stderr
    assert not [p.name for p in out.iterdir() if p.name.startswith(".tmp-")], "a temporary folder was left"
    present = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert present == sorted(finished), present
    for stage in finished:  # every folder present is a complete, published stage
        assert (out / stage / "stage.json").is_file()


def test_interrupted_tracking_and_adjustment_resume_to_identical_outputs(project: Path, reference: Path, capsys):
    out = project.parent / "interrupted"
    out.mkdir()
    shutil.copytree(reference / "calibrate", out / "calibrate")  # calibrated earlier (same project, same inputs)
    calibrated = records(out)

    proc = interrupt_during("track", project, out, delay_s=0.3)
    assert_interrupted_cleanly(proc, out, ("calibrate",))
    assert records(out) == calibrated, "calibrate was redone"

    proc = interrupt_during("adjust", project, out, delay_s=0.0)
    assert_interrupted_cleanly(proc, out, ("calibrate", "track", "observe"))
    done = records(out)
    assert done["calibrate"] == calibrated["calibrate"]

    capsys.readouterr()
    assert main(["run", str(project), "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    assert all(f"{s} skipped" in summary for s in ("calibrate", "track", "observe")), summary
    assert all(f"{s} ran" in summary for s in ("adjust", "georef", "report")), summary
    assert {s: records(out)[s] for s in done} == done, "a finished stage was redone"
    for rel in ("georef/trajectory.csv", "adjust/trajectory_local.csv", "observe/observations.csv",
                "track/tracks_left.csv", "track/tracks_right.csv"):
        assert digest(out / rel) == digest(reference / rel), rel
