"""Moving people of the demo scene as unions of capsules (distractors: ``photogrammetry.scene.distractors``).

All coordinates are in the site frame (metres, z up; see ``photogrammetry.scene.rig``), times in seconds
on the video clock. A capsule is the set of points within ``r`` of the segment ``a``-``b``; a sphere is a
capsule with ``a == b``. A person's body is laid out in its own *body frame* (metres: f forward along the
heading, l to the person's left, z up from the ground below the hips) and moved into the site frame in
one matrix product per pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.paths import Itinerary, PathLeg, itinerary_from_legs, itinerary_from_spec, shuttle
from photogrammetry.scene.spec import BAGS, Look, PersonSpec

STRIDE_M = 1.35
"""Distance walked per full gait cycle (two steps) by the reference person (``REF_HEIGHT_M`` tall, at
``REF_SPEED_MPS``); see ``stride_length``."""

REF_HEIGHT_M = 1.75
"""Height (m) at which the body's proportions below are given; a person of height h is scaled by h / 1.75."""

REF_SPEED_MPS = 1.2
"""Walking speed (m/s) at which the gait angles below are given."""

ANTENNA_UP_M = 0.03
"""Height (m) of the antenna phase centre above the head top."""

Appearance = Look
"""Body size and clothing: the scene spec's ``Look`` (kept under its old name for the presets)."""

__all__ = ["ANTENNA_UP_M", "Appearance", "Capsules", "PathLeg", "STRIDE_M", "Walker", "shuttle",
           "stride_length", "walker_from_spec"]


def stride_length(height_m: float, speed_mps: float) -> float:
    """Stride (two steps, m) of a person ``height_m`` tall walking at ``speed_mps``.

    Walking biomechanics: step length is about 0.4–0.45 × height at a normal speed (~1.3–1.4 m/s), and
    stride length grows with about the square root of speed (stride length and cadence share the rise in
    speed), so cadence = speed / stride also rises. Calibrated so that the reference person keeps today's
    ``STRIDE_M``: 1.75 m at 1.4 m/s strides 1.46 m (step 0.42 × height); 0.5 m/s gives 0.87 m at 0.57
    Hz, 2.0 m/s 1.74 m at 1.15 Hz (69 and 138 steps per minute)."""
    return STRIDE_M * (height_m / REF_HEIGHT_M) * math.sqrt(max(speed_mps, 0.0) / REF_SPEED_MPS)


@dataclass(frozen=True)
class Capsules:
    """A set of capsules at one instant.

    Attributes:
        a, b: (M, 3) segment end points (site frame, m); r: (M,) radii (m); color: (M, 3) linear RGB albedo
        in 0..1; stripes: (M,) amplitude of a horizontal stripe texture (0 = plain).
    """

    a: np.ndarray
    b: np.ndarray
    r: np.ndarray
    color: np.ndarray
    stripes: np.ndarray

    @staticmethod
    def concat(parts: list[Capsules]) -> Capsules:
        return Capsules(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("a", "b", "r", "color", "stripes")))

    def select(self, mask: np.ndarray) -> Capsules:
        """The capsules where ``mask`` ((M,) bool) is set."""
        return Capsules(self.a[mask], self.b[mask], self.r[mask], self.color[mask], self.stripes[mask])

    def centroid(self) -> np.ndarray:
        """(3,) volume-weighted centroid of the capsules (overlaps counted twice), m."""
        length = np.linalg.norm(self.b - self.a, axis=1)
        vol = np.pi * self.r**2 * length + 4.0 / 3.0 * np.pi * self.r**3
        mid = (self.a + self.b) / 2
        return (vol[:, None] * mid).sum(axis=0) / vol.sum()


class _Figure:
    """Capsules collected in the body frame (f, l, z; m), in groups (body, antenna, bag)."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []
        self.group: list[str] = []

    def add(self, group: str, a, b, radius: float, colour, stripe: float = 0.0) -> None:
        self.rows.append((*a, *b, radius, *colour, stripe))
        self.group.append(group)

    def place(self, xy: np.ndarray, heading: float, points: list[tuple]) -> tuple[Capsules, np.ndarray, np.ndarray]:
        """The capsules in the site frame (the body frame turned by ``heading`` about z and moved to
        ``xy``), the (M,) mask of the body group, and ``points`` (body frame) placed likewise ((K, 3))."""
        rows = np.asarray(self.rows, float)
        c, s = math.cos(heading), math.sin(heading)
        rot_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # rows: forward, left, up (site)
        origin = np.array([xy[0], xy[1], 0.0])
        a = rows[:, 0:3] @ rot_t + origin
        b = rows[:, 3:6] @ rot_t + origin
        body = np.array([g == "body" for g in self.group])
        placed = np.asarray(points, float) @ rot_t + origin
        return Capsules(a, b, rows[:, 6], rows[:, 7:10], rows[:, 10]), body, placed


@dataclass(frozen=True)
class _Gait:
    """One instant of the gait: phase ``phi`` (rad), strength ``amp`` 0..1, angle scale ``swing`` (the
    stride relative to the reference person's, which scales hip and arm swing angles), body length scale
    ``s`` and width scale ``w`` (``s`` × build)."""

    phi: float
    amp: float
    swing: float
    s: float
    w: float


def _legs(fig: _Figure, g: _Gait, look: Look) -> tuple[float, list[tuple[float, float, float]]]:
    """Add thighs, shins and shoes; return the hip height (m) and the two ankle joints (body frame).

    The stance leg is the longer one and carries the pelvis; hip flexion swings ±24° × ``swing`` and the
    knee bends by up to 48° in the swing phase (sagittal-plane gait curves, simplified to sinusoids)."""
    s, w = g.s, g.w
    thigh, shin, ankle_h = 0.44 * s, 0.43 * s, 0.07 * s
    joints = []
    for side in (1.0, -1.0):
        hip_flex = g.amp * math.radians(24.0) * g.swing * math.sin(g.phi) * side
        knee = math.radians(6.0) + g.amp * math.radians(48.0) * max(0.0, math.cos(g.phi) * side) ** 1.5
        joints.append((side, hip_flex, knee))
    pelvis_z = max(thigh * math.cos(h) + shin * math.cos(h - k) for _, h, k in joints) + ankle_h
    ankles = []
    for side, h, k in joints:
        hip = (0.0, side * 0.09 * w, pelvis_z)
        knee_p = (hip[0] + thigh * math.sin(h), hip[1], hip[2] - thigh * math.cos(h))
        ankle = (knee_p[0] + shin * math.sin(h - k), hip[1], knee_p[2] - shin * math.cos(h - k))
        fig.add("body", hip, knee_p, 0.075 * w, look.trousers)
        fig.add("body", knee_p, ankle, 0.058 * w, look.trousers)
        fig.add("body", (ankle[0] - 0.04 * s, ankle[1], ankle[2]), (ankle[0] + 0.17 * s, ankle[1], ankle[2] - 0.02 * s),
                0.045 * s, look.shoes)
        ankles.append(ankle)
    return pelvis_z, ankles


def _trunk(fig: _Figure, g: _Gait, look: Look, pelvis_z: float) -> tuple[float, float, tuple]:
    """Add pelvis, torso, neck, head and hair; return the chest height (m), the forward lean of the chest
    (m; 4 cm at full gait) and the head top (body frame). Head and hair scale with height only."""
    s, w = g.s, g.w
    lean = 0.04 * g.amp
    chest_z = pelvis_z + 0.50 * s
    fig.add("body", (0.0, 0.08 * w, pelvis_z), (0.0, -0.08 * w, pelvis_z), 0.12 * w, look.trousers)
    for side in (1.0, -1.0):
        fig.add("body", (0.0, side * 0.07 * w, pelvis_z + 0.05 * s), (lean, side * 0.075 * w, chest_z), 0.125 * w,
                look.shirt, 0.25)
    head = (lean + 0.01, 0.0, chest_z + 0.23 * s)
    fig.add("body", (lean, 0.0, chest_z + 0.06 * s), (head[0], 0.0, head[2] - 0.08 * s), 0.05 * w, look.skin)
    fig.add("body", head, head, 0.105 * s, look.skin)
    hair = (head[0] - 0.02 * s, 0.0, head[2] + 0.02 * s)
    fig.add("body", hair, hair, 0.095 * s, look.hair)
    return chest_z, lean, (head[0], 0.0, head[2] + 0.105 * s)


def _arms(fig: _Figure, g: _Gait, look: Look, chest_z: float, lean: float) -> dict[float, tuple]:
    """Add upper arms, forearms and hands; return the wrist of each side (+1 left, -1 right; body frame).

    The arms swing opposite to the legs, ±22° × ``swing`` at the shoulder, the elbow bending more on the
    forward swing."""
    s, w = g.s, g.w
    wrists = {}
    for side in (1.0, -1.0):
        shoulder = (lean, side * 0.19 * w, chest_z - 0.03 * s)
        swing = -g.amp * math.radians(22.0) * g.swing * math.sin(g.phi) * side
        elbow = (shoulder[0] + 0.29 * s * math.sin(swing), shoulder[1] + side * 0.02 * w,
                 shoulder[2] - 0.29 * s * math.cos(swing))
        fore = swing + math.radians(12.0 + 14.0 * g.amp * max(0.0, -math.sin(g.phi) * side))
        wrist = (elbow[0] + 0.26 * s * math.sin(fore), elbow[1], elbow[2] - 0.26 * s * math.cos(fore))
        fig.add("body", shoulder, elbow, 0.048 * w, look.shirt, 0.25)
        fig.add("body", elbow, wrist, 0.04 * w, look.skin)
        fig.add("body", wrist, wrist, 0.045 * s, look.skin)
        wrists[side] = wrist
    return wrists


def _backpack(fig: _Figure, g: _Gait, look: Look, pelvis_z: float, chest_z: float, lean: float) -> None:
    """A backpack: a 2 × 2 cluster of vertical capsules (r 6 cm) making a box about 29 cm wide, 17 cm
    deep and 42 cm tall, its front 1 cm behind the back of the torso, hanging from shoulder height and
    leaning with the torso."""
    r, top, bottom = 0.06, chest_z - 0.06, chest_z - 0.36
    base = pelvis_z + 0.05 * g.s

    def axis_f(z: float) -> float:  # torso axis (f, m) at height z
        return lean * (z - base) / (chest_z - base)

    for depth in (0.0, 0.05):
        off = 0.125 * g.w + 0.01 + r + depth
        for lat in (0.085, -0.085):
            fig.add("bag", (axis_f(bottom) - off, lat, bottom), (axis_f(top) - off, lat, top), r, look.bag_colour)


def _shoulder_bag(fig: _Figure, g: _Gait, look: Look, pelvis_z: float, chest_z: float, lean: float) -> None:
    """A bag at the right hip (two stacked capsules along the heading: about 32 cm long, 12 cm thick,
    22 cm tall, just outside the pelvis) on a strap across the chest to the left shoulder."""
    lat, z = -(0.20 * g.w + 0.07), pelvis_z + 0.05
    for dz in (0.05, -0.05):
        fig.add("bag", (-0.10, lat, z + dz), (0.10, lat, z + dz), 0.06, look.bag_colour)
    chest_front = (0.5 * lean + 0.125 * g.w + 0.012, -0.02, 0.5 * (z + chest_z))
    fig.add("bag", (0.0, lat, z + 0.11), chest_front, 0.012, look.bag_colour)
    fig.add("bag", chest_front, (lean, 0.15 * g.w, chest_z + 0.04 * g.s), 0.012, look.bag_colour)


def _hand_bag(fig: _Figure, look: Look, wrist: tuple) -> None:
    """A bag carried in the right hand: hanging plumb below the wrist on a 10 cm handle (so it swings
    with the arm), two vertical capsules making a box about 28 cm along the heading, 10 cm thick and
    30 cm tall, 3 cm outboard of the hand."""
    f, lat, z = wrist[0], wrist[1] - 0.03, wrist[2] - 0.10
    fig.add("bag", wrist, (f, lat, z), 0.01, look.bag_colour)
    for df in (0.09, -0.09):
        fig.add("bag", (f + df, lat, z - 0.05), (f + df, lat, z - 0.25), 0.05, look.bag_colour)


@dataclass(frozen=True)
class Walker:
    """A person walking an itinerary with a sinusoidal gait.

    Attributes:
        track_id: the person's id in the truth. route: an ``Itinerary`` (from ``itinerary_from_spec``),
            or contiguous ``PathLeg`` s (e.g. ``shuttle``), converted to one.
        look: body and clothing (``height_m`` scales all lengths, ``build`` the widths of torso, hips and
            limbs, not the head, hands or feet). phase0: gait phase at the start (rad).
        antenna: carries the RTK antenna, a 3.5 cm ball on the head top.
        stride_m: stride (m); None: ``stride_length(look.height_m, route.walking_speed)``.

    Reference points (``pose``; site frame, m): ``centroid`` = volume-weighted centroid of the *body*
    capsules — the person, not what they carry: the bag and the antenna ball are left out (the antenna
    ball was included until the scene ensemble; leaving it out lowers the centroid by about 1 mm);
    ``feet`` = midpoint of the two ankle joints projected onto the ground (z = 0); ``head_top`` = top of
    the head sphere; ``antenna`` = the antenna phase centre, 3 cm above the head top (defined whether or
    not the ball is drawn). All are defined in every pose, standing or walking. The bag is part of the
    person's capsules (so of their silhouette and truth mask).
    """

    track_id: int
    route: Itinerary | tuple[PathLeg, ...]
    look: Look = Look()
    phase0: float = 0.0
    antenna: bool = True
    stride_m: float | None = None
    _it: Itinerary = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.look.bag not in BAGS:
            raise InputError(f"person {self.track_id}: bag {self.look.bag!r} is not one of {BAGS}")
        it = self.route if isinstance(self.route, Itinerary) else itinerary_from_legs(tuple(self.route))
        object.__setattr__(self, "_it", it)
        if self.stride_m is None:
            object.__setattr__(self, "stride_m", stride_length(self.look.height_m, it.walking_speed))

    @property
    def itinerary(self) -> Itinerary:
        return self._it

    def pose(self, t: float) -> tuple[Capsules, dict[str, np.ndarray]]:
        """The body's capsules and reference points (each (3,), site frame, m) at time ``t`` (s)."""
        m = self._it.state(t)
        s = self.look.height_m / REF_HEIGHT_M
        stride = self.stride_m if self.stride_m > 0 else STRIDE_M * s
        g = _Gait(2 * math.pi * m.walked_m / stride + self.phase0, m.gait, stride / (STRIDE_M * s), s,
                  s * self.look.build)
        fig = _Figure()
        pelvis_z, ankles = _legs(fig, g, self.look)
        chest_z, lean, head_top = _trunk(fig, g, self.look, pelvis_z)
        wrists = _arms(fig, g, self.look, chest_z, lean)
        feet = (0.5 * (ankles[0][0] + ankles[1][0]), 0.5 * (ankles[0][1] + ankles[1][1]), 0.0)
        if self.antenna:
            ball = (head_top[0], head_top[1], head_top[2] - 0.005)
            fig.add("antenna", ball, ball, 0.035, (0.55, 0.55, 0.55))
        if self.look.bag == "backpack":
            _backpack(fig, g, self.look, pelvis_z, chest_z, lean)
        elif self.look.bag == "shoulder":
            _shoulder_bag(fig, g, self.look, pelvis_z, chest_z, lean)
        elif self.look.bag == "hand":
            _hand_bag(fig, self.look, wrists[-1.0])
        caps, body, (top, foot) = fig.place(m.xy, m.heading, [head_top, feet])
        refs = {"centroid": caps.select(body).centroid(), "feet": foot, "head_top": top,
                "antenna": top + np.array([0.0, 0.0, ANTENNA_UP_M])}
        return caps, refs


def walker_from_spec(p: PersonSpec, track_id: int, seconds: float) -> Walker:
    """The walker of a scene spec's person, its itinerary covering at least ``seconds`` (s) of video (see
    ``itinerary_from_spec``); its stride follows ``stride_length`` of its height and speed."""
    return Walker(track_id, itinerary_from_spec(p, seconds), p.look, p.phase0, p.antenna,
                  stride_length(p.look.height_m, p.speed_mps))
