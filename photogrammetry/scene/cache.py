"""A cache of rendered scenes, keyed on everything that determines the bytes of a render.

The key is a hash of the spec (``spec.to_json()``), the renderer's source digest and ``SCENE_VERSION``: a
changed spec or a changed renderer never reuses a stale folder. A folder counts only when complete (it
has ``scene.json``, which ``render_spec`` writes last inside its temporary folder).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

from photogrammetry.scene.presets import preset_spec
from photogrammetry.scene.render import SCENE_VERSION, SceneFolder, render_spec, source_digest
from photogrammetry.scene.spec import SceneSpec


def default_cache_dir() -> Path:
    """``$STEREOTRACK_CACHE/scenes`` if set, else ``~/.cache/stereotrack/scenes``."""
    base = os.environ.get("STEREOTRACK_CACHE")
    return (Path(base) if base else Path.home() / ".cache" / "stereotrack") / "scenes"


def cache_key(spec: SceneSpec) -> str:
    """Folder name of ``spec`` in the cache: readable prefix (name, seed) + 16 hex of the hash."""
    blob = json.dumps(spec.to_json(), sort_keys=True, separators=(",", ":"))
    h = hashlib.sha256(f"{blob}|{source_digest()}|v{SCENE_VERSION}".encode()).hexdigest()[:16]
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.name)[:40]
    return f"{name}-seed{spec.seed}-{h}"


def cached_render_spec(spec: SceneSpec, cache_dir: Path | str | None = None,
                       progress: Callable[[str], None] | None = None) -> SceneFolder:
    """``render_spec`` into the cache folder of ``spec`` (``default_cache_dir()`` unless ``cache_dir``);
    reuses a complete earlier render."""
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    folder = root / cache_key(spec)
    if (folder / "scene.json").is_file():
        return SceneFolder.of(folder.resolve(), spec)
    return render_spec(spec, folder, progress)


def cached_render(preset: str, seed: int, seconds: float, supersample: int = 2, codec: str = "mjpg",
                  size: tuple[int, int] | None = None, cache_dir: Path | str | None = None,
                  progress: Callable[[str], None] | None = None) -> SceneFolder:
    """``cached_render_spec`` of a preset (see ``photogrammetry.scene.presets.preset_spec``)."""
    return cached_render_spec(preset_spec(preset, seed, seconds, supersample, codec, size), cache_dir, progress)
