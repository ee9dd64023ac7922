"""The notebooks in ``notebooks/``: valid nbformat 4, imports only the project, numpy, matplotlib and the
standard library, stored with the outputs of one top-to-bottom run (tables, figures), and executed with
nbclient in a ``python3`` kernel in a temporary folder (``notebooks/execute.py``; the ``notebooks`` extra).

Executing 03 (thesis static grid) and the MEVA notebook takes seconds; 01 (calibration, scene render), 02
(pipeline on the demo scene) and 04 (tracker tables) are slow. Without nbclient/ipykernel the executions skip;
notebooks reading ../shared/data skip without it.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
NOTEBOOKS = REPO / "notebooks"
NAMES = ("01_calibration_table1", "02_demo_trajectory_table2_fig5", "03_static_grid_thesis", "04_tracker_tables",
         "meva_triangulate")
ALLOWED = {"photogrammetry", "tracking", "georef", "numpy", "matplotlib"} | set(sys.stdlib_module_names)


def load(name: str) -> dict:
    return json.loads((NOTEBOOKS / f"{name}.ipynb").read_text(encoding="utf-8"))


def python_source(source: str) -> str:
    """A code cell's source as plain Python: IPython line magics (``%matplotlib inline``) commented out."""
    return "\n".join("#" + line if line.lstrip().startswith("%") else line for line in source.split("\n"))


def code_cells(name: str) -> list[str]:
    return [python_source("".join(cell["source"])) for cell in load(name)["cells"] if cell["cell_type"] == "code"]


def imported_modules(source: str) -> set[str]:
    """Top-level names of every module imported anywhere in ``source`` (relative imports as '.')."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            found.add(node.module.split(".")[0] if node.module and node.level == 0 else ".")
    return found


def run_notebook(name: str, workdir: Path, checks: str = ""):
    """Execute notebook ``name`` with nbclient (``notebooks/execute.py``) in ``workdir``, then ``checks``: a
    code cell appended to this in-memory copy only, whose failing assert fails the test. Returns the notebook."""
    for module in ("nbclient", "nbformat", "ipykernel"):
        pytest.importorskip(module, reason=f"{module} is not installed: pip install -e '.[notebooks]'")
    import nbformat

    spec = importlib.util.spec_from_file_location("notebooks_execute", NOTEBOOKS / "execute.py")
    executor = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(executor)
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    if checks:
        nb.cells.append(nbformat.v4.new_code_cell(checks))
    return executor.execute(nb, workdir, timeout=1800)


def output_text(cell: dict) -> str:
    """The text a stored code cell shows: its streams and the text/plain of its results."""
    parts = []
    for out in cell["outputs"]:
        if out["output_type"] == "stream":
            parts.append("".join(out["text"]))
        elif out["output_type"] in ("execute_result", "display_data"):
            parts.append("".join(out["data"].get("text/plain", "")))
    return "".join(parts)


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
            assert isinstance(cell["outputs"], list)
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


# What each stored notebook must show: a line of its table(s); its figures (02: Fig. 5, 04: inaccuracy plots).
SHOWS = {
    "01_calibration_table1": ("paper, Table 1:", "true cameras of the scene:", "stereo: RMS"),
    "02_demo_trajectory_table2_fig5": ("Track Frame", "horizontal RMSE"),
    "03_static_grid_thesis": ("largest difference to the thesis output", "mean |error|: DLT", "thesis: mean"),
    "04_tracker_tables": ("| Tracker | Speed [FPS] |", "exit status 0"),
    "meva_triangulate": ("all       193     1.08     0.28", "exit status 0", "GCP RMSE", "mean shift"),
}
FIGURES = {"02_demo_trajectory_table2_fig5": 1, "04_tracker_tables": 1}


def shows_output(source: str) -> bool:
    """Whether a code cell writes something when run: a print, a figure shown, or a bare last expression."""
    tree = ast.parse(source)
    calls = {node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, "attr", "")
             for node in ast.walk(tree) if isinstance(node, ast.Call)}
    last = tree.body[-1] if tree.body else None
    bare = isinstance(last, ast.Expr) and not isinstance(last.value, ast.Call)
    return bool({"print", "show"} & calls) or bare


@pytest.mark.parametrize("name", NAMES)
def test_stored_notebook_has_the_outputs_of_one_run(name):
    cells = [cell for cell in load(name)["cells"] if cell["cell_type"] == "code"]
    # executed once, top to bottom, in one kernel
    assert [cell["execution_count"] for cell in cells] == list(range(1, len(cells) + 1)), name
    for cell in cells:
        kinds = {out["output_type"] for out in cell["outputs"]}
        assert "error" not in kinds, (name, cell["source"][:2])
        if shows_output(python_source("".join(cell["source"]))):
            assert cell["outputs"], (name, "no output stored for", cell["source"][:2])
    text = "".join(output_text(cell) for cell in cells)
    assert all(line in text for line in SHOWS[name]), (name, [line for line in SHOWS[name] if line not in text])
    assert not re.search(r"exit status [1-9]", text), name
    pngs = [out for cell in cells for out in cell["outputs"] if "image/png" in out.get("data", {})]
    assert len(pngs) == FIGURES.get(name, 0), name
    assert (NOTEBOOKS / f"{name}.ipynb").stat().st_size < 2_000_000


def test_output_detection():
    assert shows_output("x = 1\nprint(x)") and shows_output("plt.show()") and shows_output("x = 1\nx")
    assert not shows_output("import os\nx = f(1)") and not shows_output("def f():\n    return 1")
    assert python_source("%matplotlib inline\nx = 1") == "#%matplotlib inline\nx = 1"


SHARED_DATA_NOTEBOOKS = {
    "03_static_grid_thesis": ("assert worst < 0.1  # mm: the thesis program's own 3D output\n"
                              "assert len(runs) == 10 and len(single) == 23 == len(PUBLISHED)", ()),
    "meva_triangulate": ("assert rc == 0 and cmp['n_common'] == 82 and net['flagged_observations'] == 0\n"
                         "assert cmp['image_apart']['rms_px'] < cmp['published']['all']['rms_px']",
                         ("meva_xyz.csv", "meva_xyz.csv.json")),
}


@pytest.mark.shared_data
@pytest.mark.parametrize("name", sorted(SHARED_DATA_NOTEBOOKS))
def test_shared_data_notebook_runs(name, shared_data, tmp_path, monkeypatch):
    """A notebook on the real data runs and its results hold (checks appended as a last cell); files it writes."""
    monkeypatch.setenv("STEREOTRACK_SHARED_DATA", str(shared_data))
    checks, files = SHARED_DATA_NOTEBOOKS[name]
    run_notebook(name, tmp_path, checks=checks)
    assert all((tmp_path / f).is_file() for f in files)


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.timeout(1800)
def test_calibration_notebook_runs(shared_data, tmp_path, monkeypatch):
    monkeypatch.setenv("STEREOTRACK_SHARED_DATA", str(shared_data))
    run_notebook("01_calibration_table1", tmp_path, checks=(
        "assert abs(stereo.baseline_m - 0.0834) < 0.001\n"
        "assert all(abs(e.c_mm - t.c_mm) < 0.003 * t.c_mm for e, t in zip(estimated, true))"))


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_demo_trajectory_notebook_runs(tmp_path):
    nb = run_notebook("02_demo_trajectory_table2_fig5", tmp_path, checks=(
        "assert all(accuracy[track]['seen_by_2']['n'] >= 10 for track in TRACKS)"))
    for preset in ("paper-track1", "paper-track2"):
        assert (tmp_path / f"demo_{preset}" / "georef" / "plan_view.png").is_file()
    assert any("image/png" in out.get("data", {}) for cell in nb.cells for out in cell.get("outputs", []))


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.timeout(1800)
def test_tracker_notebook_runs(shared_data, tmp_path, monkeypatch):
    monkeypatch.setenv("STEREOTRACK_SHARED_DATA", str(shared_data))
    run_notebook("04_tracker_tables", tmp_path, checks="assert rc == 0")
    for folder in ("eval_robot", "eval_robot2", "eval_occlusion"):
        assert (tmp_path / folder / "accuracy.csv").is_file()
