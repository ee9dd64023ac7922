"""A rendered scene, fully described: the value the renderer consumes and ``scene.json`` records.

A ``SceneSpec`` holds every factor of a scene — the cameras (intrinsics, placement, mounting errors, sensor
noise, clock, dropped frames), the people (path, speed, stops, body, clothing, bag), the static world
(textures, occluders, surveyed targets), moving distractors, the light and the video encoding — so that a
named preset and a randomised ensemble member are the same kind of thing, and a member's draw is on disk
(``scene.json`` key ``spec``) beside what it produced.

Frames and units: the *site* frame S (metres) has x along the camera base, y forward (the horizontal
viewing direction), z up, origin on the ground below the middle of the base; the world frame is local
ENU with the same origin, the site's +y pointing to azimuth ``heading_deg`` (clockwise from north).
Angles are degrees, times seconds on the video clock, colours linear RGB albedo in 0..1.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from photogrammetry.errors import InputError

Colour = tuple[float, float, float]
XY = tuple[float, float]
XYZ = tuple[float, float, float]


@dataclass(frozen=True)
class CameraSpec:
    """One fixed camera.

    Attributes:
        name: camera name in the project file (``left``, ``right``).
        size_px: (width, height) of the image in pixels.
        f_px: focal length in pixels (square pixels).
        principal_px: (cx, cy) principal point in pixels (OpenCV convention: pixel centres at integers).
        dist: OpenCV (k1, k2, p1, p2) of the forward model in normalised image coordinates (k3 = 0).
        centre_site_m: projection centre in the site frame (m).
        yaw_deg: azimuth of the optical axis from site +y towards +x.
        pitch_deg: depression of the optical axis below the horizon.
        roll_deg: rotation of the image about the optical axis (mounting error; + = clockwise as seen
            from behind the camera).
        noise_dn: sensor noise σ in 8-bit digital numbers.
        clock_offset_s: exposure time (s, video clock) of capture slot 0; slot k is exposed at
            ``(k / fps) * (1 + clock_drift_ppm * 1e-6) + clock_offset_s``.
        clock_drift_ppm: rate error of the camera's free-running clock against the video clock (parts per
            million; + = its frames come later and later).
        dropped_slots: capture slots that the recorder lost; the video holds the remaining slots in order,
            and as many frames as every other camera (the camera records extra slots at the end).
        pixel_pitch_mm: sensor pixel pitch, for the photogrammetric units in reports.
    """

    name: str
    size_px: tuple[int, int]
    f_px: float
    principal_px: XY
    dist: tuple[float, float, float, float]
    centre_site_m: XYZ
    yaw_deg: float
    pitch_deg: float
    roll_deg: float = 0.0
    noise_dn: float = 1.8
    clock_offset_s: float = 0.0
    clock_drift_ppm: float = 0.0
    dropped_slots: tuple[int, ...] = ()
    pixel_pitch_mm: float = 0.0044


@dataclass(frozen=True)
class Look:
    """A person's body and clothing.

    Attributes:
        height_m: standing height (top of the head above the ground).
        build: width scale of the torso, hips and limbs (1 = average; 0.85 slim … 1.25 broad).
        shirt, trousers, skin, hair, shoes: linear RGB albedo.
        bag: ``none``, ``backpack``, ``shoulder`` (bag at the hip on a strap) or ``hand`` (carried).
        bag_colour: the bag's albedo.
    """

    height_m: float = 1.75
    build: float = 1.0
    shirt: Colour = (0.55, 0.12, 0.10)
    trousers: Colour = (0.10, 0.12, 0.20)
    skin: Colour = (0.62, 0.42, 0.32)
    hair: Colour = (0.08, 0.06, 0.05)
    shoes: Colour = (0.05, 0.05, 0.05)
    bag: str = "none"
    bag_colour: Colour = (0.12, 0.12, 0.12)


BAGS = ("none", "backpack", "shoulder", "hand")


@dataclass(frozen=True)
class PersonSpec:
    """A person walking a polyline (site xy, m).

    Attributes:
        waypoints_m: the path's vertices (≥ 2); a curved path is a densely sampled polyline. The person
            walks from the first to the last vertex without pausing at inner vertices.
        speed_mps: walking speed (m/s).
        mode: ``once`` (walk the path once, then stand at its end) or ``shuttle`` (back and forth, turning
            on the spot for ``turn_s`` at each end).
        start_s: the person stands at the first vertex until this time, then sets off.
        stops: (distance along the first pass of the path in m, duration in s): stand still there.
        turn_s: time to turn round at a shuttle's end (s).
        look: body and clothing. phase0: gait phase at the start (rad).
        antenna: the person carries the GNSS antenna (3 cm above the head top); at most one person does.
    """

    waypoints_m: tuple[XY, ...]
    speed_mps: float = 1.2
    mode: str = "shuttle"
    start_s: float = 0.0
    stops: tuple[tuple[float, float], ...] = ()
    turn_s: float = 1.0
    look: Look = Look()
    phase0: float = 0.0
    antenna: bool = False


PATH_MODES = ("once", "shuttle")


@dataclass(frozen=True)
class BoxSpec:
    """A static axis-aligned box (site frame, m): walls, crates, planters, parked cars.

    ``material``: ``brick``, ``wood``, ``concrete``, ``plaster``, ``metal`` (painted, with ``colour``),
    ``glass`` (dark, for car windows) or ``photo`` (the world's photo texture)."""

    lo_m: XYZ
    hi_m: XYZ
    material: str = "brick"
    colour: Colour = (0.5, 0.5, 0.5)


@dataclass(frozen=True)
class PoleSpec:
    """A static vertical cylinder standing on the ground (posts, lamp posts, sign poles)."""

    xy_m: XY
    radius_m: float
    top_m: float


@dataclass(frozen=True)
class TargetSpec:
    """A surveyed plate (see ``photogrammetry.scene.world``): centre, in-plane axes (normal = e1 × e2
    faces the cameras), half side (m), role ``control`` or ``check``."""

    id: str
    centre_m: XYZ
    e1: XYZ
    e2: XYZ
    half_m: float
    role: str


@dataclass(frozen=True)
class WorldSpec:
    """Everything that does not move.

    Attributes:
        ground: ``paving``, ``asphalt``, ``gravel``, ``grass`` or ``photo``.
        photo: with ``photo`` ground or box material: path of an image (e.g. a real MEVA frame) used as
            albedo, tiled with ``photo_m_per_px``; its SHA-256 prefix is kept in ``photo_sha``.
        ground_tint: albedo multiplier of the ground (1 = nominal).
        boxes, poles, targets: static objects and surveyed plates.
    """

    ground: str = "paving"
    photo: str | None = None
    photo_sha: str | None = None
    photo_m_per_px: float = 0.01
    ground_tint: float = 1.0
    boxes: tuple[BoxSpec, ...] = ()
    poles: tuple[PoleSpec, ...] = ()
    targets: tuple[TargetSpec, ...] = ()


GROUNDS = ("paving", "asphalt", "gravel", "grass", "photo")
MATERIALS = ("brick", "wood", "concrete", "plaster", "metal", "glass", "photo")


@dataclass(frozen=True)
class DistractorSpec:
    """A moving thing that is not a person.

    Attributes:
        kind: ``flag`` (on a pole at ``xy_m``), ``bush`` (swaying spheres around ``xy_m``), ``vehicle``
            (a car-sized body driving ``path_m`` at ``speed_mps``, then parked at its end) or ``bird``
            (a small body flying ``path_m`` at ``height_m`` and ``speed_mps``).
        xy_m: anchor of a flag or bush. path_m: vertices of a vehicle's or bird's path.
        speed_mps, height_m: as above. start_s: a vehicle or bird sets off at this time.
        colour: main albedo. size: scale of the object (1 = nominal).
    """

    kind: str
    xy_m: XY = (0.0, 0.0)
    path_m: tuple[XY, ...] = ()
    speed_mps: float = 0.0
    height_m: float = 0.0
    start_s: float = 0.0
    colour: Colour = (0.5, 0.5, 0.5)
    size: float = 1.0


DISTRACTORS = ("flag", "bush", "vehicle", "bird")


@dataclass(frozen=True)
class CloudShadowSpec:
    """A soft shadow (radius ``radius_m``) drifting along site x at ``speed_mps`` from ``x0_m`` at site
    ``y_m``, removing ``strength`` of the direct light at its centre."""

    y_m: float = 13.0
    x0_m: float = -10.0
    speed_mps: float = 1.6
    radius_m: float = 3.5
    strength: float = 0.75


@dataclass(frozen=True)
class LampSpec:
    """A point light (street lamp, flood light) at ``position_m`` (site frame).

    ``intensity``: irradiance factor on a surface 1 m away facing the lamp (falls off as 1/d²);
    ``colour``: its tint; ``cone_deg``: half-angle of a downward cone (flood light), 90 = omnidirectional
    below the lamp."""

    position_m: XYZ
    intensity: float
    colour: Colour = (1.0, 0.85, 0.6)
    cone_deg: float = 90.0


@dataclass(frozen=True)
class LightSpec:
    """Sun, sky and lamps.

    Attributes:
        sun_azimuth_deg: the sun's azimuth in the site frame (from +y towards +x); the defaults give the
            demo courtyard's sun, direction (0.42, -0.50, 0.76) normalised.
        sun_elevation_deg: the sun's elevation above the horizon (≤ 0: below it, no direct light).
        sun: direct irradiance factor; ambient: sky factor; tint: colour of sun and sky light.
        lamps: point lights (night, dusk). clouds: drifting cloud shadows.
        drift: amplitude of a slow global illumination change (0 = none; auto exposure, passing haze).
    """

    sun_azimuth_deg: float = 139.97
    sun_elevation_deg: float = 49.33
    sun: float = 0.80
    ambient: float = 0.32
    tint: Colour = (1.0, 1.0, 1.0)
    lamps: tuple[LampSpec, ...] = ()
    clouds: tuple[CloudShadowSpec, ...] = ()
    drift: float = 0.0


@dataclass(frozen=True)
class VideoSpec:
    """Recording: ``fps`` frames per second for ``seconds``; ``codec`` ``mjpg``, ``ffv1`` (lossless) or
    ``h264``; ``quality``: MJPG quality 1–100 or H.264 CRF 0–51 (ignored by ffv1).

    ``timestamps``: what the recorder knows of the exposure times. True: it stamps every frame from one clock
    shared by all cameras (a PTP/NTP-disciplined recorder), so ``video/timestamps.csv`` holds each frame's
    true exposure time and the project names it (``[stereo] timestamps``). False: the cameras run on their
    own clocks and the recorder keeps only the frame order, so the project has no timestamps (the pipeline
    estimates the offsets) and the true times are written to ``truth/timestamps.csv`` only."""

    fps: float = 10.0
    seconds: float = 20.0
    codec: str = "mjpg"
    quality: int = 95
    timestamps: bool = True


CODECS = ("mjpg", "ffv1", "h264")


@dataclass(frozen=True)
class GnssSpec:
    """The simulated RTK log of the antenna person: receiver clock minus video clock (s), rate (Hz),
    horizontal and vertical noise σ (m). ``enabled`` = False: no log is written."""

    enabled: bool = True
    offset_s: float = 0.35
    rate_hz: float = 10.0
    sigma_h_m: float = 0.01
    sigma_v_m: float = 0.015


@dataclass(frozen=True)
class SceneSpec:
    """A whole scene (see the module docstring).

    Attributes:
        name, description: identification. seed: drives textures and noise (not the geometry, which is
        in the spec). heading_deg: azimuth of site +y. origin_deg_m: WGS84 (lat_deg, lon_deg, h_ell_m) of
        the site origin. cameras: one or more cameras (the first one's clock is the video clock of the
        presets and members: offset 0, no drift). people: the walkers. world, distractors, light,
        video, gnss: as their types. supersample: K x K rays per pixel.
    """

    name: str
    description: str
    seed: int
    cameras: tuple[CameraSpec, ...]
    people: tuple[PersonSpec, ...]
    world: WorldSpec
    heading_deg: float = 32.0
    origin_deg_m: XYZ = (37.97805, 23.78300, 236.0)
    distractors: tuple[DistractorSpec, ...] = ()
    light: LightSpec = LightSpec()
    video: VideoSpec = VideoSpec()
    gnss: GnssSpec = GnssSpec()
    supersample: int = 2
    extra: dict[str, Any] = field(default_factory=dict)

    def camera(self, name: str) -> CameraSpec:
        for c in self.cameras:
            if c.name == name:
                return c
        raise InputError(f"scene {self.name!r} has no camera {name!r}")

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (tuples become lists); ``spec_from_json`` reads it back to an equal spec."""
        return json.loads(json.dumps(dataclasses.asdict(self)))


def spec_from_json(data: dict[str, Any]) -> SceneSpec:
    """The ``SceneSpec`` written by ``SceneSpec.to_json`` (raises InputError on a malformed record)."""
    try:
        return _build(SceneSpec, data)
    except (TypeError, KeyError, ValueError) as exc:
        raise InputError(f"scene spec: malformed record ({exc})") from None


def _build(hint: Any, value: Any) -> Any:
    """Rebuild a value of type ``hint`` (dataclasses, tuples, unions with None) from its JSON form."""
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        hints = typing.get_type_hints(hint)
        return hint(**{f.name: _build(hints[f.name], value[f.name]) for f in dataclasses.fields(hint)
                       if f.name in value})
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return None if value is None else _build(args[0], value)
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_build(args[0], v) for v in value)
        return tuple(_build(a, v) for a, v in zip(args, value))
    if origin is dict or hint is Any:
        return value
    if hint is float:
        return float(value)
    if hint is int:
        return int(value)
    return value
