"""A digest of the code a stage runs, so that a changed program never reuses a stage built by another one.

Principle: a stage's output is a function of its inputs, its settings *and the code that computed it*; the
fingerprint must change when any of the three does. The code is identified by its content, not by a
version string: the source of every module of this project (``photogrammetry``, ``tracking``, ``georef``)
reachable from the stage's module through its ``import`` statements (read statically with ``ast``, imports
inside functions included), plus the installed versions of the third-party distributions those modules
import. Why not the package version + ``git describe``: the version does not change between development
commits, ``git describe`` says nothing about uncommitted edits (the common case while tuning) and does not
exist in an installed wheel; the source content is exact in all three cases and costs ~0.1 s to read.
Why the import closure and not every source file: a change to the report's HTML must not redo the
minutes-long tracking stage.
"""

from __future__ import annotations

import ast
import hashlib
import sys
from functools import cache, lru_cache
from importlib import metadata
from pathlib import Path

PROJECT_PACKAGES = ("photogrammetry", "tracking", "georef")
_ROOT = Path(__file__).resolve().parent.parent  # the folder holding the three packages


def _module_file(name: str) -> Path | None:
    base = _ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


@cache
def _imports(path: Path, module: str) -> tuple[frozenset[str], frozenset[str]]:
    """(project modules, third-party top-level names) imported anywhere in ``path``."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    ours: set[str] = set()
    theirs: set[str] = set()

    def add(name: str) -> None:
        top = name.split(".")[0]
        if top in PROJECT_PACKAGES:
            ours.add(name)
        elif top and top not in sys.stdlib_module_names:
            theirs.add(top)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module or ""
            add(name)
            if name.split(".")[0] in PROJECT_PACKAGES:
                for alias in node.names:  # ``from pkg import module`` names a submodule
                    ours.add(f"{name}.{alias.name}")
    return frozenset(ours), frozenset(theirs)


@cache
def import_closure(module: str) -> tuple[tuple[str, Path], ...]:
    """(module name, source file) of ``module`` and every project module it imports, directly or not,
    with their parent packages' ``__init__``; sorted by name. Names that are no module (a function imported
    with ``from x import f``) are skipped."""
    seen: dict[str, Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _module_file(name)
        if path is None:
            continue
        seen[name] = path
        parts = name.split(".")
        todo += [".".join(parts[:k]) for k in range(1, len(parts))]
        todo += sorted(_imports(path, name)[0])
    return tuple(sorted(seen.items()))


@cache
def code_digest(module: str) -> str:
    """SHA-256 (hex) of the source of ``module``'s import closure and its third-party distributions' versions.

    A module that cannot be found gives the digest of nothing (a stage defined outside the packages)."""
    digest = hashlib.sha256()
    third_party: set[str] = set()
    for name, path in import_closure(module):
        data = path.read_bytes()
        digest.update(f"{name}\0{len(data)}\0".encode())
        digest.update(data)
        third_party |= _imports(path, name)[1]
    for dist in sorted(_distributions(third_party)):
        digest.update(dist.encode())
    return digest.hexdigest()


def _distributions(top_level: set[str]) -> set[str]:
    """``name==version`` of the installed distributions providing the import names ``top_level``."""
    mapping = _packages_distributions()
    out = set()
    for top in top_level:
        for dist in mapping.get(top, ()):
            try:
                out.add(f"{dist}=={metadata.version(dist)}")
            except metadata.PackageNotFoundError:  # pragma: no cover - a broken environment
                out.add(f"{dist}==?")
    return out


@lru_cache(maxsize=1)
def _packages_distributions() -> dict[str, list[str]]:
    return metadata.packages_distributions()
