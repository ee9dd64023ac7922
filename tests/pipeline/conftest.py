"""Fixtures of the pipeline tests that run the whole job on a small scene."""

from __future__ import annotations

from pathlib import Path

import pytest

from photogrammetry.cli import main
from tests.pipeline._bad_input_scene import base_project, dump_toml, render_scene


@pytest.fixture(scope="session")
def scene() -> Path:
    return render_scene()


@pytest.fixture(scope="session")
def good(scene: Path, tmp_path_factory) -> Path:
    """An output folder of a successful run of the scene."""
    folder = tmp_path_factory.mktemp("good")
    project = folder / "project.toml"
    project.write_text(dump_toml(base_project(scene)))
    assert main(["run", str(project), "--out", str(folder / "out")]) == 0
    return folder / "out"
