"""Workspace: stages publish atomically, are skipped when current, and interruption leaves no partial folder."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError
from photogrammetry.workspace import Workspace, fingerprint


def test_stage_publish_and_currentness(tmp_path: Path):
    ws = Workspace(tmp_path / "out")
    fp = fingerprint(settings={"a": 1})
    assert not ws.is_current("calibrate", fp)
    rec = ws.write_stage("calibrate", fp, lambda d: (d / "x.txt").write_text("1") and {"n": 1})
    assert rec.summary == {"n": 1}
    assert ws.is_current("calibrate", fp)
    assert not ws.is_current("calibrate", fingerprint(settings={"a": 2}))
    assert (ws.stage_dir("calibrate") / "x.txt").read_text() == "1"


def test_fingerprint_changes_with_file_content(tmp_path: Path):
    f = tmp_path / "in.txt"
    f.write_text("a")
    one = fingerprint([f], {"k": 1})
    f.write_text("b")
    assert fingerprint([f], {"k": 1}) != one
    assert fingerprint([f], {"k": 1}, upstream=["x"]) != fingerprint([f], {"k": 1})


def test_failed_build_keeps_previous_artifact_and_leaves_no_temporary(tmp_path: Path):
    ws = Workspace(tmp_path)
    ws.write_stage("track", "v1", lambda d: (d / "tracks.csv").write_text("old"))

    def broken(d: Path):
        (d / "tracks.csv").write_text("half")
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        ws.write_stage("track", "v2", broken)
    assert (ws.stage_dir("track") / "tracks.csv").read_text() == "old"
    assert ws.is_current("track", "v1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["track"]


def test_sigint_during_a_stage_leaves_no_partial_folder(tmp_path: Path):
    script = textwrap.dedent(
        f"""
        import time, sys
        from pathlib import Path
        from photogrammetry.workspace import Workspace
        ws = Workspace({str(tmp_path)!r})
        def slow(d):
            (d / "part.bin").write_bytes(b"0" * 1000)
            print("started", flush=True)
            time.sleep(60)
        ws.write_stage("adjust", "fp", slow)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=30)
    assert proc.returncode != 0
    assert not (tmp_path / "adjust").exists()
    assert [p.name for p in tmp_path.iterdir()] == []


def test_stale_temporary_is_cleaned_and_half_swapped_artifact_restored(tmp_path: Path):
    (tmp_path / ".tmp-track-abc").mkdir()
    old = tmp_path / ".tmp-old-calibrate-1234"
    old.mkdir()
    (old / "stage.json").write_text("{}")
    Workspace(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibrate"]


def test_unwritable_output_folder_is_an_input_error(tmp_path: Path):
    if os.geteuid() == 0:
        target = Path("/proc/stereotrack-cannot-exist")
    else:
        target = tmp_path / "ro"
        target.mkdir()
        target.chmod(0o500)
        target = target / "sub"
    with pytest.raises(InputError, match="output"):
        Workspace(target)


def test_atomic_write_replaces_whole_file(tmp_path: Path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "first")
    atomic_write_text(path, "second")
    assert path.read_text() == "second"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_outputs_honour_the_umask(tmp_path: Path):
    from photogrammetry.calibration.interop import write_opencv_yaml
    from tests.photogrammetry._synthetic_rig import make_rig
    from tracking.atomic import atomic_write_text as tracking_write
    from tracking.human.overlay import ContactSheet, OverlayWriter

    old = os.umask(0o022)
    try:
        a = atomic_write_text(tmp_path / "a.json", "{}")
        b = tracking_write(tmp_path / "b.csv", "x")
        write_opencv_yaml(tmp_path / "c.yml", make_rig(n_epochs=2).calibrations["left"])
        ws = Workspace(tmp_path / "out")
        ws.write_stage("report", "fp", lambda d: atomic_write_text(d / "r.html", "<html>") and None)
        with OverlayWriter(tmp_path / "o.avi", 10.0, 64, 48) as video:
            video.write(np.zeros((48, 64, 3), np.uint8), [])
        sheet = ContactSheet(1, n_tiles=1, tile_width_px=32)
        sheet.offer(0, np.zeros((48, 64, 3), np.uint8), [])
        sheet.write(tmp_path / "s.png")
        os.umask(0o077)
        d = atomic_write_text(tmp_path / "private.txt", "x")
    finally:
        os.umask(old)
    for path in (a, b, tmp_path / "c.yml", ws.stage_dir("report") / "r.html", tmp_path / "o.avi",
                 tmp_path / "s.png"):
        assert path.stat().st_mode & 0o777 == 0o644, path
    assert ws.stage_dir("report").stat().st_mode & 0o777 == 0o755
    assert d.stat().st_mode & 0o777 == 0o600
