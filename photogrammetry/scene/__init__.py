"""The embedded demo scene renderer: a ``SceneSpec`` ray cast into a folder with exact ground truth.

Public API: ``render_spec``, ``cached_render_spec``, ``preset_spec``, ``render_scene``, ``cached_render``,
``scene_cameras``, ``load_truth``, ``PRESETS``, ``get_preset``, ``SceneFolder``, ``default_cache_dir``.
"""

from photogrammetry.scene.cache import cached_render, cached_render_spec, default_cache_dir
from photogrammetry.scene.presets import PRESETS, get_preset, preset_spec, render_scene, scene_cameras
from photogrammetry.scene.render import SceneFolder, render_spec
from photogrammetry.scene.truth import SceneTruth, load_truth

__all__ = ["PRESETS", "SceneFolder", "SceneTruth", "cached_render", "cached_render_spec", "default_cache_dir",
           "get_preset", "load_truth", "preset_spec", "render_scene", "render_spec", "scene_cameras"]
