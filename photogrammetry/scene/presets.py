"""Named demo scenes as ``SceneSpec`` builders: the paper's courtyard experiment and its variations.

Geometry is fixed per preset (the paper's rig: base 2 m, height 4.5 m, convergence 20°, pitch 25°, heading
32°; the courtyard in front of it; some presets keep only the left camera or add cameras beside the rig);
the seed drives textures and noise. Site frame as ``photogrammetry.scene.spec`` (metres).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.scene.cameras import (
    T_cam_site,
    T_world_site,
    aimed_paper_camera,
    camera_model,
    paper_rig,
    synchronised,
)
from photogrammetry.scene.encoding import DEFAULT_QUALITY
from photogrammetry.scene.render import SceneFolder, render_spec
from photogrammetry.scene.rig import NOMINAL_SIZE_PX, PAPER_LEFT, PaperIntrinsics, RigGeometry
from photogrammetry.scene.spec import (
    CODECS,
    XYZ,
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


_RIG_AIM_M = (0.0, RigGeometry().height_m / math.tan(math.radians(RigGeometry().pitch_deg)), 0.0)
"""Where the paper rig's optical axes meet the ground (site, m; the middle of the courtyard they watch):
a camera added beside the rig aims there, so that it watches the same walking area, convergent with both."""


@dataclass(frozen=True)
class ExtraCamera:
    """A camera installed beside the paper's rig: one of the paper's camera models (``intrinsics``, at the
    rig's image size) with its centre at ``centre_site_m``, its optical axis through ``aim_site_m`` (site,
    m), and its own clock (``clock_offset_s`` s, ``clock_drift_ppm``; see ``CameraSpec``)."""

    name: str
    centre_site_m: XYZ
    aim_site_m: XYZ
    intrinsics: PaperIntrinsics = PAPER_LEFT
    clock_offset_s: float = 0.0
    clock_drift_ppm: float = 0.0


@dataclass(frozen=True)
class Preset:
    """A demo scene: ``people``, optional ``distractors`` and ``light`` in the paper's courtyard, seen by
    the cameras ``rig_cameras`` of the paper's rig ``rig`` (left and/or right) and the ``extra_cameras`` at
    ``fps``; ``timestamps``: whether the recorder stamps the frames (``VideoSpec.timestamps``). ``spec``
    turns it into the SceneSpec that is rendered."""

    name: str
    description: str
    people: tuple[PersonSpec, ...]
    distractors: tuple[DistractorSpec, ...] = ()
    light: LightSpec = LightSpec()
    rig: RigGeometry = RigGeometry()
    fps: float = 10.0
    right_offset_s: float = 0.002
    rig_cameras: tuple[str, ...] = ("left", "right")
    extra_cameras: tuple[ExtraCamera, ...] = ()
    timestamps: bool = True

    def spec(self, seed: int, seconds: float, supersample: int = 2, codec: str = "mjpg",
             size: tuple[int, int] | None = None, timestamps: bool | None = None) -> SceneSpec:
        """The preset as a SceneSpec (``size`` (W, H), default 1024 x 768; any aspect; ``timestamps``: the
        preset's own choice unless given). Raises InputError on bad options."""
        if not (0 < float(seconds) <= 600):
            raise InputError(f"seconds must be in (0, 600], got {seconds!r}")
        if codec not in CODECS:
            raise InputError(f"codec {codec!r}: choose one of {', '.join(CODECS)}")
        if int(supersample) != supersample or not 1 <= supersample <= 8:
            raise InputError(f"supersample must be an integer in 1..8, got {supersample!r}")
        size_px = size or NOMINAL_SIZE_PX
        cameras = tuple(c for c in paper_rig(self.rig, size_px, self.right_offset_s) if c.name in self.rig_cameras)
        cameras += tuple(aimed_paper_camera(e.name, e.intrinsics, size_px, e.centre_site_m, e.aim_site_m,
                                            clock_offset_s=e.clock_offset_s, clock_drift_ppm=e.clock_drift_ppm)
                         for e in self.extra_cameras)
        return SceneSpec(name=self.name, description=self.description, seed=int(seed), cameras=cameras,
                         people=self.people, world=courtyard_spec(), heading_deg=self.rig.heading_deg,
                         distractors=self.distractors, light=self.light,
                         video=VideoSpec(fps=self.fps, seconds=float(seconds), codec=codec,
                                         quality=DEFAULT_QUALITY[codec],
                                         timestamps=self.timestamps if timestamps is None else bool(timestamps)),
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
        Preset("three-cameras", "track 1 seen by the paper's rig and a third camera 3.5 m right of it, all on "
               "free-running clocks (right +37 ms, third -61 ms and 20 ppm fast); the recorder stamps no frames",
               (_track(10.0, antenna=True),), right_offset_s=0.037, timestamps=False,
               extra_cameras=(ExtraCamera("third", (4.5, 0.0, RigGeometry().height_m), _RIG_AIM_M,
                                          clock_offset_s=-0.061, clock_drift_ppm=20.0),)),
        Preset("one-camera", "track 1 seen by the paper's left camera alone (no stereo pairs, no timestamps)",
               (_track(10.0, antenna=True),), rig_cameras=("left",), timestamps=False),
    )
}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; raises InputError listing the known names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown scene preset {name!r}; choose one of {', '.join(PRESETS)}") from None


def preset_spec(name: str, seed: int, seconds: float, supersample: int = 2, codec: str = "mjpg",
                size: tuple[int, int] | None = None, timestamps: bool | None = None, sync: bool = False) -> SceneSpec:
    """The SceneSpec of preset ``name`` (see ``Preset.spec``); ``sync``: its synchronised twin
    (``cameras.synchronised``: every clock offset and drift 0, frames stamped)."""
    spec = get_preset(name).spec(seed, seconds, supersample, codec, size, timestamps)
    return synchronised(spec) if sync else spec


def render_scene(preset: str, seed: int, seconds: float, out_dir: Path | str, supersample: int = 2,
                 codec: str = "mjpg", size: tuple[int, int] | None = None,
                 progress: Callable[[str], None] | None = None, timestamps: bool | None = None,
                 sync: bool = False) -> SceneFolder:
    """Render preset ``preset`` into ``out_dir`` (see ``preset_spec`` and ``render_spec``)."""
    return render_spec(preset_spec(preset, seed, seconds, supersample, codec, size, timestamps, sync), out_dir,
                       progress)


def scene_cameras(preset: str, size: tuple[int, int] | None = None
                  ) -> tuple[CameraModel, CameraModel, np.ndarray, np.ndarray]:
    """True (left, right, T_cam_world_left, T_cam_world_right) of a preset's rig (world = local ENU)."""
    spec = preset_spec(preset, 0, 1.0, size=size)
    T_site_world = np.linalg.inv(T_world_site(spec))
    left, right = spec.camera("left"), spec.camera("right")
    return (camera_model(left), camera_model(right), T_cam_site(left) @ T_site_world,
            T_cam_site(right) @ T_site_world)
