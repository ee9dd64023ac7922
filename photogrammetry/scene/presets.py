"""Named demo scenes (frozen presets). Geometry is fixed per preset; the seed drives textures and noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.body import Appearance, Bush, Flag, Walker, shuttle
from photogrammetry.scene.rig import RigGeometry


@dataclass(frozen=True)
class WalkerSpec:
    """A person shuttling between ``start_xy`` and ``end_xy`` (site, m), optionally standing still once."""

    start_xy: tuple[float, float]
    end_xy: tuple[float, float]
    speed_mps: float = 1.2
    turn_s: float = 1.0
    stop_at: float | None = None
    stop_s: float = 0.0
    look: Appearance = Appearance()
    phase0: float = 0.0

    def build(self, track_id: int, seconds: float) -> Walker:
        legs = shuttle(self.start_xy, self.end_xy, self.speed_mps, self.turn_s, seconds + 1.0, self.stop_at,
                       self.stop_s)
        return Walker(track_id, legs, self.look, self.phase0)


@dataclass(frozen=True)
class CloudShadow:
    """A soft shadow (radius ``radius_m``) drifting over the courtyard along site x at ``speed_mps``,
    removing ``strength`` of the direct sunlight at its centre."""

    y_m: float = 13.0
    x0_m: float = -10.0
    speed_mps: float = 1.6
    radius_m: float = 3.5
    strength: float = 0.75

    def darkness(self, xy: np.ndarray, t: float) -> np.ndarray:
        """(...,) fraction of direct light removed at ground points ``xy`` (..., 2) at time t."""
        cx = self.x0_m + self.speed_mps * t
        r2 = ((xy[..., 0] - cx) ** 2 + (xy[..., 1] - self.y_m) ** 2) / self.radius_m**2
        return self.strength * np.exp(-(r2**2))


@dataclass(frozen=True)
class Preset:
    """A demo scene.

    Attributes:
        name, description: identification. rig: camera placement. walkers: the people.
        bush_xy / flag_xy: optional swaying bush and flag (site xy, m). drift: amplitude of the global
        illumination drift (0 = none). cloud: optional passing cloud shadow. fps: frame rate.
        right_offset_s: right camera's frame epochs minus the left's (s). gnss_offset_s: GNSS clock minus
        video clock (s). noise_dn: sensor noise σ in 8-bit digital numbers.
    """

    name: str
    description: str
    walkers: tuple[WalkerSpec, ...]
    rig: RigGeometry = RigGeometry()
    bush_xy: tuple[float, float] | None = None
    flag_xy: tuple[float, float] | None = None
    drift: float = 0.0
    cloud: CloudShadow | None = None
    fps: float = 10.0
    right_offset_s: float = 0.002
    gnss_offset_s: float = 0.35
    noise_dn: float = 1.8

    def gain(self, t: float) -> float:
        """Global illumination factor at time t (1 without drift)."""
        if not self.drift:
            return 1.0
        return float(1.0 + self.drift * (np.sin(2 * np.pi * t / 17.0) + 0.4 * np.sin(2 * np.pi * t / 5.3 + 1.0)))

    def bush(self, seed: int) -> Bush | None:
        return Bush(self.bush_xy, seed) if self.bush_xy else None

    def flag(self) -> Flag | None:
        return Flag(self.flag_xy) if self.flag_xy else None


_SECOND = Appearance(height_m=1.66, shirt=(0.10, 0.25, 0.50), trousers=(0.30, 0.28, 0.22),
                     skin=(0.50, 0.33, 0.24), hair=(0.20, 0.12, 0.05))

PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("paper-track1", "the paper's track 1: a person walking 9 m back and forth at 10 m range",
               (WalkerSpec((-4.5, 10.0), (4.5, 10.0)),)),
        Preset("paper-track2", "the paper's track 2: a person walking 9 m back and forth at 6 m range",
               (WalkerSpec((-4.5, 6.0), (4.5, 6.0)),)),
        Preset("two-people", "two people crossing at 9 m and 11.5 m range (mutual occlusion)",
               (WalkerSpec((-4.5, 9.0), (4.5, 9.0)),
                WalkerSpec((4.5, 11.5), (-4.5, 11.5), speed_mps=1.05, look=_SECOND, phase0=1.3))),
        Preset("stop-and-go", "track 1 with a 5 s stop in the middle of the first pass",
               (WalkerSpec((-4.5, 10.0), (4.5, 10.0), stop_at=0.5, stop_s=5.0),)),
        Preset("distractors", "track 1 with a swaying bush, a flag, illumination drift and a passing shadow",
               (WalkerSpec((-4.5, 10.0), (4.5, 10.0)),), bush_xy=(-1.2, 11.6), flag_xy=(5.2, 12.5), drift=0.08,
               cloud=CloudShadow()),
    )
}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; raises InputError listing the known names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown scene preset {name!r}; choose one of {', '.join(PRESETS)}") from None
