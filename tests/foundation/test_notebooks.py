"""The notebooks in ``notebooks/``: valid nbformat 4, imports only the project, numpy, matplotlib and the
standard library, and their code cells run top to bottom (in a fresh namespace, in a temporary folder).

Running 03 (thesis static grid) is fast; 01 (calibration, scene render), 02 (pipeline on the demo scene)
and 04 (tracker tables) are slow. Notebooks reading ../shared/data skip without it.
"""

from __future__ import annotations

import ast
import json
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
NOTEBOOKS = REPO / "notebooks"
NAMES = ("01_calibration_table1", "02_demo_trajectory_table2_fig5", "03_static_grid_thesis", "04_tracker_tables")
ALLOWED = {"photogrammetry", "tracking", "georef", "numpy", "matplotlib"} | set(sys.stdlib_module_names)


def load(name: str) -> dict:
    return json.loads((NOTEBOOKS / f"{name}.ipynb").read_text(encoding="utf-8"))


def code_cells(name: str) -> list[str]:
    return ["".join(cell["source"]) for cell in load(name)["cells"] if cell["cell_type"] == "code"]


def imported_modules(source: str) -> set[str]:
    """Top-level names of every module imported anywhere in ``source`` (relative imports as '.')."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            found.add(node.module.split(".")[0] if node.module and node.level == 0 else ".")
    return found


def run_notebook(name: str, workdir: Path, monkeypatch, shared: Path | None = None) -> dict:
    """Execute the concatenated code cells in a fresh namespace with ``workdir`` as the current folder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(workdir)
    if shared is not None:
        monkeypatch.setenv("STEREOTRACK_SHARED_DATA", str(shared))
    namespace: dict = {"__name__": "__notebook__"}
    try:
        exec(compile("\n\n".join(code_cells(name)), f"{name}.ipynb", "exec"), namespace)
    finally:
        plt.close("all")
    return namespace


@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_nbformat_4_json(name):
    nb = load(name)
    assert nb["nbformat"] == 4 and isinstance(nb["nbformat_minor"], int)
    assert isinstance(nb["metadata"], dict) and nb["cells"]
    if nb["nbformat_minor"] >= 5:  # cell ids are required from nbformat 4.5 on: unique, [A-Za-z0-9_-]{1,64}
        ids = [cell.get("id") or "" for cell in nb["cells"]]
        assert len(set(ids)) == len(ids) and all(re.fullmatch(r"[A-Za-z0-9_-]{1,64}", i) for i in ids), ids
    for cell in nb["cells"]:
        assert cell["cell_type"] in ("markdown", "code"), cell
        assert isinstance(cell["source"], list) and all(isinstance(line, str) for line in cell["source"])
        assert isinstance(cell["metadata"], dict)
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None
    assert nb["cells"][0]["cell_type"] == "markdown" and "".join(nb["cells"][0]["source"]).startswith("# ")


@pytest.mark.parametrize("name", NAMES)
def test_notebook_imports_only_the_project_numpy_matplotlib_and_stdlib(name):
    for source in code_cells(name):
        assert imported_modules(source) <= ALLOWED, (name, imported_modules(source) - ALLOWED)


def test_readme_lists_every_notebook():
    text = (NOTEBOOKS / "README.md").read_text(encoding="utf-8")
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == sorted(NAMES)
    assert all(f"{name}.ipynb" in text for name in NAMES)


def test_import_check_catches_foreign_modules():
    assert imported_modules("import pandas\nfrom scipy import linalg\nfrom . import x") == {"pandas", "scipy", "."}
    assert not imported_modules("import os.path\nfrom photogrammetry.scene import load_truth") - ALLOWED


@pytest.mark.shared_data
def test_static_grid_notebook_runs(shared_data, tmp_path, monkeypatch):
    ns = run_notebook("03_static_grid_thesis", tmp_path, monkeypatch, shared_data)
    assert ns["worst"] < 0.1  # mm: the thesis program's own 3D output
    assert len(ns["runs"]) == 10 and len(ns["single"]) == 23 == len(ns["PUBLISHED"])


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.timeout(1800)
def test_calibration_notebook_runs(shared_data, tmp_path, monkeypatch):
    ns = run_notebook("01_calibration_table1", tmp_path, monkeypatch, shared_data)
    assert abs(ns["stereo"].baseline_m - 0.0834) < 0.001
    assert all(abs(e.c_mm - t.c_mm) < 0.003 * t.c_mm for e, t in zip(ns["estimated"], ns["true"]))


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_demo_trajectory_notebook_runs(tmp_path, monkeypatch):
    ns = run_notebook("02_demo_trajectory_table2_fig5", tmp_path, monkeypatch)
    for track, preset in ns["TRACKS"].items():
        assert (tmp_path / f"demo_{preset}" / "georef" / "plan_view.png").is_file()
        assert ns["accuracy"][track]["seen_by_2"]["n"] >= 10


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.timeout(1800)
def test_tracker_notebook_runs(shared_data, tmp_path, monkeypatch):
    run_notebook("04_tracker_tables", tmp_path, monkeypatch, shared_data)
    for folder in ("eval_robot", "eval_robot2", "eval_occlusion"):
        assert (tmp_path / folder / "accuracy.csv").is_file()
