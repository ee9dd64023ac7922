"""Stage fingerprints: from content and role, never from paths; and from the code that builds the stage."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from photogrammetry import code_digest as cd
from photogrammetry.config import load_config
from photogrammetry.pipeline.runner import stage_fingerprints
from photogrammetry.pipeline.stages import STAGES
from photogrammetry.workspace import fingerprint
from tests.foundation.test_config import FILES, REFERENCE


def _job(root: Path, text: str = REFERENCE) -> Path:
    for k, rel in enumerate(FILES):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(f"content {k}".encode())  # distinct contents: roles can be told apart
    (root / "project.toml").write_text(text)
    return root / "project.toml"


def test_moving_the_project_folder_keeps_every_stage_current(tmp_path: Path):
    first = stage_fingerprints(load_config(_job(tmp_path / "a")), STAGES)
    shutil.move(tmp_path / "a", tmp_path / "elsewhere" / "b")
    moved = stage_fingerprints(load_config(tmp_path / "elsewhere" / "b" / "project.toml"), STAGES)
    assert moved == first


def test_renaming_a_camera_redoes_the_stages_that_name_their_files_by_camera(tmp_path: Path):
    typo = REFERENCE.replace("[cameras.left]", "[cameras.lfet]")
    before = stage_fingerprints(load_config(_job(tmp_path / "a", typo)), STAGES)
    after = stage_fingerprints(load_config(_job(tmp_path / "b")), STAGES)
    assert all(before[s] != after[s] for s in ("calibrate", "track", "observe", "adjust", "georef", "report"))


def test_exchanging_the_two_videos_is_a_change(tmp_path: Path):
    path = _job(tmp_path)
    before = stage_fingerprints(load_config(path), STAGES)
    swapped = REFERENCE.replace('video = "video/left.avi"', 'video = "TMP"').replace(
        'video = "video/right.avi"', 'video = "video/left.avi"').replace('video = "TMP"', 'video = "video/right.avi"')
    path.write_text(swapped)
    assert stage_fingerprints(load_config(path), STAGES)["track"] != before["track"]


def test_a_path_in_the_settings_counts_by_its_name_only(tmp_path: Path):
    assert fingerprint(settings={"log": tmp_path / "a" / "x.nmea"}) == fingerprint(settings={"log": Path("x.nmea")})
    assert fingerprint(settings={"log": Path("x.nmea")}) != fingerprint(settings={"log": Path("y.nmea")})


def test_each_stage_fingerprints_its_own_code():
    closure = {name for name, _ in cd.import_closure("photogrammetry.pipeline.stage_track")}
    assert {"tracking.human.tracker", "photogrammetry.pipeline.stage_track", "tracking.video"} <= closure
    assert "photogrammetry.report_html" not in closure  # a report change keeps the tracks current
    report = {name for name, _ in cd.import_closure("photogrammetry.pipeline.stage_report")}
    assert "photogrammetry.report_html" in report
    stage = "photogrammetry.pipeline.stage_"
    assert cd.code_digest(stage + "track") != cd.code_digest(stage + "report")


@pytest.fixture
def fresh_caches():
    def clear() -> None:
        cd.import_closure.cache_clear()
        cd.code_digest.cache_clear()
        cd._imports.cache_clear()
    clear()
    yield clear
    clear()


def test_editing_a_module_the_stage_imports_changes_its_digest(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                fresh_caches):
    pkg = tmp_path / "tracking"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "leaf.py").write_text("def f():\n    import numpy\n    return 1\n")
    (pkg / "top.py").write_text("from .sub import leaf\n")
    (pkg / "other.py").write_text("x = 1\n")
    monkeypatch.setattr(cd, "_ROOT", tmp_path)

    def digest() -> str:
        fresh_caches()
        return cd.code_digest("tracking.top")

    first = digest()
    assert {n for n, _ in cd.import_closure("tracking.top")} == {"tracking", "tracking.sub", "tracking.sub.leaf",
                                                                  "tracking.top"}
    (pkg / "other.py").write_text("x = 2\n")  # not imported by tracking.top
    assert digest() == first
    (pkg / "sub" / "leaf.py").write_text("def f():\n    import numpy\n    return 2\n")  # imported: stale outputs
    assert digest() != first
