"""Named demo scenes as ``SceneSpec`` builders: the paper's courtyard experiment and four variations.

Geometry is fixed per preset (the paper's rig: base 2 m, height 4.5 m, convergence 20°, pitch 25°, heading
32°; the courtyard in front of it); the seed drives textures and noise. Site frame as
``photogrammetry.scene.spec`` (metres).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.scene.cameras import T_cam_site, T_world_site, camera_model, paper_rig
from photogrammetry.scene.encoding import DEFAULT_QUALITY
from photogrammetry.scene.render import SceneFolder, render_spec
from photogrammetry.scene.rig import NOMINAL_SIZE_PX, RigGeometry
from photogrammetry.scene.spec import (
    CODECS,
    CloudShadowSpec,
    DistractorSpec,
    LightSpec,
    Look,
    PersonSpec,
    SceneSpec,
    VideoSpec,
)
from photogrammetry.scene.world import courtyard_spec

_SECOND = Look(height_m=1.66, shirt=(0.10, 0.25, 0.50), trousers=(0.30, 0.28, 0.22), skin=(0.50, 0.33, 0.24),
               hair=(0.20, 0.12, 0.05))


def _track(y_m: float, **extra) -> PersonSpec:
    """A person shuttling 9 m along site x at range ``y_m``."""
    return PersonSpec(waypoints_m=((-4.5, y_m), (4.5, y_m)), **extra)


@dataclass(frozen=True)
class Preset:
    """A demo scene: ``people``, optional ``distractors`` and ``light`` in the paper's courtyard, seen by
    the paper's rig ``rig`` at ``fps``. ``spec`` turns it into the SceneSpec that is rendered."""

    name: str
    description: str
    people: tuple[PersonSpec, ...]
    distractors: tuple[DistractorSpec, ...] = ()
    light: LightSpec = LightSpec()
    rig: RigGeometry = RigGeometry()
    fps: float = 10.0
    right_offset_s: float = 0.002

    def spec(self, seed: int, seconds: float, supersample: int = 2, codec: str = "mjpg",
             size: tuple[int, int] | None = None) -> SceneSpec:
        """The preset as a SceneSpec (``size`` (W, H), default 1024 x 768; any aspect). Raises InputError
        on bad options."""
        if not (0 < float(seconds) <= 600):
            raise InputError(f"seconds must be in (0, 600], got {seconds!r}")
        if codec not in CODECS:
            raise InputError(f"codec {codec!r}: choose one of {', '.join(CODECS)}")
        if int(supersample) != supersample or not 1 <= supersample <= 8:
            raise InputError(f"supersample must be an integer in 1..8, got {supersample!r}")
        cameras = paper_rig(self.rig, size or NOMINAL_SIZE_PX, self.right_offset_s)
        return SceneSpec(name=self.name, description=self.description, seed=int(seed), cameras=cameras,
                         people=self.people, world=courtyard_spec(), heading_deg=self.rig.heading_deg,
                         distractors=self.distractors, light=self.light,
                         video=VideoSpec(fps=self.fps, seconds=float(seconds), codec=codec,
                                         quality=DEFAULT_QUALITY[codec]),
                         supersample=int(supersample))


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("paper-track1", "the paper's track 1: a person walking 9 m back and forth at 10 m range",
               (_track(10.0, antenna=True),)),
        Preset("paper-track2", "the paper's track 2: a person walking 9 m back and forth at 6 m range",
               (_track(6.0, antenna=True),)),
        Preset("two-people", "two people crossing at 9 m and 11.5 m range (mutual occlusion)",
               (_track(9.0, antenna=True),
                PersonSpec(((4.5, 11.5), (-4.5, 11.5)), speed_mps=1.05, look=_SECOND, phase0=1.3))),
        Preset("stop-and-go", "track 1 with a 5 s stop in the middle of the first pass",
               (_track(10.0, antenna=True, stops=((4.5, 5.0),)),)),
        Preset("distractors", "track 1 with a swaying bush, a flag, illumination drift and a passing shadow",
               (_track(10.0, antenna=True),),
               distractors=(DistractorSpec("bush", xy_m=(-1.2, 11.6)), DistractorSpec("flag", xy_m=(5.2, 12.5))),
               light=replace(LightSpec(), drift=0.08, clouds=(CloudShadowSpec(),))),
    )
}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; raises InputError listing the known names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown scene preset {name!r}; choose one of {', '.join(PRESETS)}") from None


def preset_spec(name: str, seed: int, seconds: float, supersample: int = 2, codec: str = "mjpg",
                size: tuple[int, int] | None = None) -> SceneSpec:
    """The SceneSpec of preset ``name`` (see ``Preset.spec``)."""
    return get_preset(name).spec(seed, seconds, supersample, codec, size)


def render_scene(preset: str, seed: int, seconds: float, out_dir: Path | str, supersample: int = 2,
                 codec: str = "mjpg", size: tuple[int, int] | None = None,
                 progress: Callable[[str], None] | None = None) -> SceneFolder:
    """Render preset ``preset`` into ``out_dir`` (see ``preset_spec`` and ``render_spec``)."""
    return render_spec(preset_spec(preset, seed, seconds, supersample, codec, size), out_dir, progress)


def scene_cameras(preset: str, size: tuple[int, int] | None = None
                  ) -> tuple[CameraModel, CameraModel, np.ndarray, np.ndarray]:
    """True (left, right, T_cam_world_left, T_cam_world_right) of a preset's rig (world = local ENU)."""
    spec = preset_spec(preset, 0, 1.0, size=size)
    T_site_world = np.linalg.inv(T_world_site(spec))
    left, right = spec.cameras
    return (camera_model(left), camera_model(right), T_cam_site(left) @ T_site_world,
            T_cam_site(right) @ T_site_world)
