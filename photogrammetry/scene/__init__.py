"""The embedded demo scene: the paper's courtyard experiment, ray cast with exact ground truth.

Public API: ``render_scene``, ``cached_render``, ``scene_cameras``, ``load_truth``, ``PRESETS``.
"""

from photogrammetry.scene.presets import PRESETS, get_preset
from photogrammetry.scene.truth import SceneTruth, load_truth
from photogrammetry.scene.writer import SceneFolder, cached_render, default_cache_dir, render_scene, scene_cameras

__all__ = ["PRESETS", "SceneFolder", "SceneTruth", "cached_render", "default_cache_dir", "get_preset", "load_truth",
           "render_scene", "scene_cameras"]
