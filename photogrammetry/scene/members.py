"""Render ensemble members into a folder, one sub-folder per member, reusing members already rendered.

``DIR/<member name>/`` is a scene folder as ``render_spec`` writes it; a member is reused when its
``scene.json`` records the same spec and renderer digest (so ``--count 12`` after ``--count 4`` renders the
eight new ones only), else it is rendered again.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from photogrammetry.errors import InputError
from photogrammetry.scene.cameras import synchronised
from photogrammetry.scene.ensemble import member_spec, reduced
from photogrammetry.scene.render import SceneFolder, render_spec, source_digest
from photogrammetry.scene.spec import SceneSpec


@dataclass(frozen=True)
class RenderedMember:
    """One member: its spec, folder, whether it was rendered now, and the wall time that took (s)."""

    spec: SceneSpec
    folder: SceneFolder
    rendered: bool
    seconds: float


def member_specs(split: str, count: int, first: int = 0, kind: str = "standard",
                 reduce_to: tuple[int, float] | None = None, n_cameras: int = 2, sync: bool = False
                 ) -> list[SceneSpec]:
    """Specs of members ``first`` … ``first + count - 1`` with ``n_cameras`` cameras; ``sync`` gives each
    member's synchronised twin (``photogrammetry.scene.cameras.synchronised``), ``reduce_to`` (max width
    px, max seconds) its reduced twin (``photogrammetry.scene.ensemble.reduced``, supersample 1)."""
    if int(count) != count or count < 1:
        raise InputError(f"--count must be a positive integer, got {count!r}")
    if int(first) != first or first < 0:
        raise InputError(f"--first must be a non-negative integer, got {first!r}")
    specs = [member_spec(split, i, kind, n_cameras) for i in range(int(first), int(first) + int(count))]
    if sync:
        specs = [synchronised(s) for s in specs]
    if reduce_to is not None:
        specs = [reduced(s, int(reduce_to[0]), float(reduce_to[1])) for s in specs]
    return specs


def is_current(folder: Path, spec: SceneSpec) -> bool:
    """Whether ``folder`` holds a complete render of ``spec`` by this renderer."""
    try:
        manifest = json.loads((folder / "scene.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return manifest.get("spec") == spec.to_json() and manifest.get("source") == source_digest()


def render_members(specs: list[SceneSpec], out_dir: Path | str,
                   progress: Callable[[str], None] | None = None) -> Iterator[RenderedMember]:
    """Render (or reuse) each spec into ``out_dir/<spec.name>``, yielding each member when it is ready."""
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        folder = out / spec.name
        if is_current(folder, spec):
            yield RenderedMember(spec, SceneFolder.of(folder, spec), False, 0.0)
            continue
        started = time.perf_counter()
        say = (lambda msg, name=spec.name: progress(f"{name}: {msg}")) if progress else None
        scene = render_spec(spec, folder, say)
        yield RenderedMember(spec, scene, True, time.perf_counter() - started)
