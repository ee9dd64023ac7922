"""Damaged inputs the job runs with, and bad input in a real process (stderr, exit status, a full disk).

Same scene and successful run as ``test_bad_input`` (fixtures ``scene`` and ``good`` in conftest.py).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from photogrammetry.cli import main
from tests.pipeline import _bad_input_scene as kit

# --- decided behaviour: damaged or unequal videos are used up to where they hold ----------------------------


def _run_ok(scene: Path, good: Path, folder: Path, change: Callable[[kit.Job], None]) -> Path:
    out = folder / "out"
    shutil.copytree(good, out)
    job = kit.Job(scene, folder, kit.base_project(scene), out, [])
    change(job)
    (folder / "project.toml").write_text(kit.dump_toml(job.project))
    assert main(["run", str(folder / "project.toml"), "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_truncated_video_keeps_the_frames_before_the_damage_and_reports_it(scene, good, tmp_path, caplog):
    """A recording cut short (camera crash, full card; here at 80 %) is used up to the damage: the job runs
    (exit 0), the track stage records where decoding stopped, a warning names the file, no later frame is used."""
    data = (scene / "video" / "left.avi").read_bytes()
    out = _run_ok(scene, good, tmp_path, kit.camera_change("left", "video",
                                                 lambda job: str(job.put("left.avi", data[: len(data) * 4 // 5]))))
    info = json.loads((out / "track" / "video_left.json").read_text())
    assert info["truncated"] and 0 < info["frames"] < 50 and "stopped at frame" in info["damage"]
    frames = [int(line.split(",")[0]) for line in (out / "track" / "tracks_left.csv").read_text().splitlines()
              if line and line[0].isdigit()]
    assert frames and max(frames) < info["frames"]
    assert any("left.avi" in r.getMessage() and "damaged" in r.getMessage() for r in caplog.records
               if r.levelname == "WARNING")
    assert (out / "georef" / "trajectory.csv").is_file()


@pytest.mark.slow
def test_videos_of_different_lengths_are_paired_by_time(scene, good, tmp_path, caplog):
    """One camera stopped early: its frames still pair with the other's by time; a warning says so."""
    out = _run_ok(scene, good, tmp_path, kit.camera_change("right", "video",
                                                 lambda job: kit.video_copy(job, "right", slice(0, 30), 10.0)))
    frames = {cam: json.loads((out / "track" / f"video_{cam}.json").read_text())["frames"] for cam in ("left", "right")}
    assert frames == {"left": 50, "right": 30}
    assert any("different frame counts" in r.getMessage() for r in caplog.records if r.levelname == "WARNING")
    assert (out / "georef" / "trajectory.csv").is_file()


# --- as a user runs it: a real process ----------------------------------------------------------------------

_CLI = """
import resource, signal, sys
limit = int(sys.argv[1])
if limit:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # over the limit a write fails with EFBIG, like a full disk
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
from photogrammetry.cli import main
sys.exit(main(sys.argv[2:]))
"""


def _cli(argv: list[str], fsize_limit: int = 0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run([sys.executable, "-c", _CLI, str(fsize_limit), *argv], cwd=kit.REPO, env=env,
                          capture_output=True, text=True, timeout=300)


def _error_line(proc: subprocess.CompletedProcess) -> str:
    """The one error line of a failed run (log lines before it are INFO/WARNING records)."""
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "Logging error" not in proc.stderr, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("stereotrack: error: ")]
    assert len(errors) == 1 and proc.stderr.splitlines()[-1] == errors[0], proc.stderr
    return errors[0]


def test_corrupt_video_in_a_real_process(scene, good, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(good, out)
    job = kit.Job(scene, tmp_path, kit.base_project(scene), out, [])
    job.project["cameras"]["right"]["video"] = str(job.put("right.avi", kit.RNG_BYTES))
    (tmp_path / "project.toml").write_text(kit.dump_toml(job.project))
    before = kit.snapshot(out)
    line = _error_line(_cli(["run", str(tmp_path / "project.toml"), "--out", str(out)]))
    assert "right.avi" in line and "re-encode" in line
    assert kit.snapshot(out) == before and not list(out.glob(".tmp-*"))


def test_disk_full_while_writing_a_stage(scene, good, tmp_path):
    """The report (about 0.5 MB) hits a 200 kB file-size limit: one line, the stage is not published,
    every finished stage is kept, and the rerun without the limit completes it."""
    out = tmp_path / "out"
    shutil.copytree(good, out)
    shutil.rmtree(out / "report")
    (out / "stereotrack.log").write_text("")
    (tmp_path / "project.toml").write_text(kit.dump_toml(kit.base_project(scene)))
    before = kit.snapshot(out)
    argv = ["run", str(tmp_path / "project.toml"), "--out", str(out)]
    line = _error_line(_cli(argv, fsize_limit=200_000))
    assert str(out) in line and "'report'" in line and "free disk space" in line
    assert kit.snapshot(out) == before and not (out / "report").exists() and not list(out.glob(".tmp-*"))
    assert main(argv) == 0 and (out / "report" / "report.html").is_file()
