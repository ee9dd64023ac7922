"""The one-way import rule, checked by walking every module's imports with ast."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# the marking page and the batch runner are applications over the pipeline, as the commands are
WIRING = ("photogrammetry/pipeline", "photogrammetry/commands", "photogrammetry/cli.py", "photogrammetry/stages",
          "photogrammetry/marking", "photogrammetry/batch", "photogrammetry/live")
SCENE = "photogrammetry/scene"  # the test-data generator: may use georef for geodesy, never tracking
OPTIONAL_GPU = {"torch", "kornia"}
GPU_ADAPTER = "tracking/gpu/"  # the one package that may import them, inside functions only


def imports_of(path: Path) -> list[tuple[str, bool]]:
    """(top-level module, imported at module level?) for every import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    top_level = {id(node) for node in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name.split(".")[0], id(node) in top_level) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module.split(".")[0], id(node) in top_level))
    return found


def modules(package: str) -> list[Path]:
    return sorted((REPO / package).rglob("*.py"))


def rel(path: Path) -> str:
    return path.relative_to(REPO).as_posix()


def test_tracking_imports_neither_photogrammetry_nor_georef():
    bad = [(rel(p), m) for p in modules("tracking") for m, _ in imports_of(p) if m in ("photogrammetry", "georef")]
    assert bad == []


def test_georef_never_imports_tracking():
    bad = [(rel(p), m) for p in modules("georef") for m, _ in imports_of(p) if m == "tracking"]
    assert bad == []


def test_photogrammetry_core_imports_neither_tracking_nor_georef():
    bad = [
        (rel(p), m)
        for p in modules("photogrammetry")
        if not rel(p).startswith(WIRING)
        for m, _ in imports_of(p)
        if m == "tracking" or (m == "georef" and not rel(p).startswith(SCENE + "/"))
    ]
    assert bad == []


def test_the_scene_renderer_uses_georef_and_nothing_imports_it_into_the_core():
    """The scene may import georef (it is a test-data generator); the core may not import the scene."""
    assert any(m == "georef" for p in modules(SCENE) for m, _ in imports_of(p))
    core = [p for p in modules("photogrammetry") if not rel(p).startswith(WIRING + (SCENE + "/",))]
    bad = [(rel(p), m) for p in core for m in _dotted_imports(p) if m.startswith("photogrammetry.scene")]
    assert bad == []


def _dotted_imports(path: Path) -> list[str]:
    """Full dotted names of every absolute import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
    return out


def test_torch_and_kornia_only_lazily_in_one_adapter():
    offenders = []
    for package in ("photogrammetry", "tracking", "georef"):
        for p in modules(package):
            for m, at_top in imports_of(p):
                if m in OPTIONAL_GPU and (not rel(p).startswith(GPU_ADAPTER) or at_top):
                    offenders.append((rel(p), m, "module level" if at_top else "lazy"))
    assert offenders == []


def test_the_checker_sees_a_violation(tmp_path: Path):
    probe = tmp_path / "probe.py"
    probe.write_text("import os\nfrom georef.crs import x\n\ndef f():\n    import torch\n")
    assert imports_of(probe) == [("os", True), ("georef", True), ("torch", False)]
