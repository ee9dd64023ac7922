"""Light of a scene from its ``LightSpec``: the sun's direction, lamps, and the per-frame light variation.

Frames and units: site frame (metres, z up); the sun's azimuth is measured from site +y towards +x, its
elevation above the horizon (degrees). Irradiance is a dimensionless factor (radiance = albedo x irradiance,
linear); a lamp's ``intensity`` is its irradiance on a surface 1 m away facing it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.spec import CloudShadowSpec, LampSpec, LightSpec

if TYPE_CHECKING:
    from photogrammetry.scene.video import CameraRenderer

CONE_EDGE_DEG = 4.0
"""Width of a lamp cone's soft edge: the light fades linearly (in cos) over the last few degrees."""


def sun_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """(3,) unit vector towards the sun (site frame) for its azimuth (from +y towards +x) and elevation."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])


def lighting_from_spec(light: LightSpec) -> Lighting:
    """The renderer's ``Lighting`` for ``light``; a sun on or below the horizon gives no direct light."""
    s = sun_direction(light.sun_azimuth_deg, light.sun_elevation_deg)
    sun = float(light.sun) if light.sun_elevation_deg > 0.0 else 0.0
    return Lighting(sun_dir=tuple(float(v) for v in s), sun=sun, ambient=float(light.ambient),
                    tint=tuple(float(v) for v in light.tint), lamps=tuple(light.lamps))


def lamp_irradiance(lamp: LampSpec, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(N,) irradiance from ``lamp`` at surface ``points`` (N, 3) with unit ``normals`` (N, 3), without the
    colour and without occlusion: ``intensity * cos(incidence) / d²`` inside the lamp's downward cone.

    The cone: a point whose direction from the lamp makes angle θ with straight down is lit for
    θ < ``cone_deg`` - ``CONE_EDGE_DEG``, dark for θ > ``cone_deg``, and fades linearly in cos θ between, so a
    flood light's pool has a soft rim rather than an aliased edge. ``cone_deg`` = 90: the whole half-space
    below the lamp."""
    to_lamp = np.asarray(lamp.position_m, dtype=float) - points
    d2 = np.maximum((to_lamp * to_lamp).sum(axis=1), 1e-6)
    d = np.sqrt(d2)
    cos_inc = np.clip((normals * to_lamp).sum(axis=1) / d, 0.0, None)
    cos_down = to_lamp[:, 2] / d
    c_out = np.cos(np.radians(lamp.cone_deg))
    c_in = np.cos(np.radians(max(lamp.cone_deg - CONE_EDGE_DEG, 0.0)))
    cone = np.clip((cos_down - c_out) / max(c_in - c_out, 1e-9), 0.0, 1.0)
    return lamp.intensity * cos_inc / d2 * cone


def varies(light: LightSpec) -> bool:
    """The light changes during the clip (cloud shadows or drift), so frames are not static + regions."""
    return bool(light.clouds) or bool(light.drift)


def cloud_darkness(cloud: CloudShadowSpec, xy: np.ndarray, t: float) -> np.ndarray:
    """(...,) fraction of direct sunlight removed at ground points ``xy`` (..., 2) (site, m) at time ``t``:
    a soft disk ``strength * exp(-(r/R)^4)`` whose centre moves along site x from ``x0_m`` at ``speed_mps``."""
    cx = cloud.x0_m + cloud.speed_mps * t
    r2 = ((xy[..., 0] - cx) ** 2 + (xy[..., 1] - cloud.y_m) ** 2) / cloud.radius_m**2
    return cloud.strength * np.exp(-(r2**2))


def gain(light: LightSpec, t: float) -> float:
    """Global illumination factor at time ``t`` (1 without drift): two slow sines (17 s and 5.3 s periods)
    of relative amplitude ``drift`` and 0.4 ``drift`` (auto exposure, passing haze)."""
    if not light.drift:
        return 1.0
    return float(1.0 + light.drift * (np.sin(2 * np.pi * t / 17.0) + 0.4 * np.sin(2 * np.pi * t / 5.3 + 1.0)))


def apply_light_variation(light: LightSpec, renderer: CameraRenderer, linear: np.ndarray, t: float) -> np.ndarray:
    """``linear`` (H, W, 3) with the cloud shadows and the drift of time ``t`` applied.

    Clouds remove a fraction of the direct sunlight at the ground point behind each pixel: the pixel keeps
    its non-sun part ``renderer.static_fac`` and loses ``darkness`` of the rest (overlapping clouds combine
    as independent transmissions). The drift scales the whole frame."""
    if light.clouds:
        keep = np.ones(linear.shape[:2], dtype=np.float32)
        for cloud in light.clouds:
            keep *= (1.0 - cloud_darkness(cloud, renderer.ground_xy, t)).astype(np.float32)
        linear = linear * (1.0 - (1.0 - keep) * (1.0 - renderer.static_fac))[..., None]
    g = gain(light, t)
    return linear * np.float32(g) if g != 1.0 else linear
