"""Moving things of the demo scene as unions of capsules: a walking person, a swaying bush, a flag.

All coordinates are in the site frame (metres, z up; see ``photogrammetry.scene.rig``), times in seconds
on the video clock. A capsule is the set of points within ``r`` of the segment ``a``-``b``; a sphere is a
capsule with ``a == b``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.spec import Look, PersonSpec

STRIDE_M = 1.35
"""Distance walked per full gait cycle (two steps)."""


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

    def centroid(self) -> np.ndarray:
        """(3,) volume-weighted centroid of the capsules (overlaps counted twice), m."""
        length = np.linalg.norm(self.b - self.a, axis=1)
        vol = np.pi * self.r**2 * length + 4.0 / 3.0 * np.pi * self.r**3
        mid = (self.a + self.b) / 2
        return (vol[:, None] * mid).sum(axis=0) / vol.sum()


@dataclass(frozen=True)
class PathLeg:
    """One leg of a walker's itinerary: walk from ``start_xy`` to ``end_xy`` at ``speed_mps``, or stand
    still for ``duration_s`` (``speed_mps == 0``; the person turns to the next leg's heading meanwhile)."""

    start_xy: tuple[float, float]
    end_xy: tuple[float, float]
    speed_mps: float
    duration_s: float


def shuttle(start_xy, end_xy, speed_mps: float, turn_s: float, seconds: float, stop_at: float | None = None,
            stop_s: float = 0.0) -> tuple[PathLeg, ...]:
    """Walk back and forth between two points (m, site) until ``seconds`` are covered, turning on the spot
    for ``turn_s`` at each end; optionally stand still ``stop_s`` once, at fraction ``stop_at`` of the
    first pass."""
    legs: list[PathLeg] = []
    p, q = np.asarray(start_xy, float), np.asarray(end_xy, float)

    def walk(a: np.ndarray, b: np.ndarray) -> None:
        legs.append(PathLeg(tuple(a), tuple(b), speed_mps, float(np.linalg.norm(b - a) / speed_mps)))

    first = True
    while sum(leg.duration_s for leg in legs) <= seconds:
        if first and stop_at is not None:
            mid = p + stop_at * (q - p)
            walk(p, mid)
            legs.append(PathLeg(tuple(mid), tuple(mid), 0.0, stop_s))
            walk(mid, q)
        else:
            walk(p, q)
        legs.append(PathLeg(tuple(q), tuple(q), 0.0, turn_s))
        first = False
        p, q = q, p
    return tuple(legs)


Appearance = Look
"""Body size and clothing: the scene spec's ``Look`` (kept under its old name for the presets)."""


@dataclass(frozen=True)
class Walker:
    """A person walking an itinerary with a sinusoidal gait, an RTK antenna on the head.

    Reference points (``reference_points``): ``centroid`` = volume-weighted centroid of the body capsules;
    ``feet`` = midpoint of the two ankle joints projected onto the ground (z = 0); ``head_top`` = top of
    the head sphere; ``antenna`` = the antenna phase centre, 3 cm above the head top.
    """

    track_id: int
    legs: tuple[PathLeg, ...]
    look: Appearance = Appearance()
    phase0: float = 0.0

    def _state(self, t: float) -> tuple[np.ndarray, float, float, float]:
        """(position xy (2,), heading rad (site, from +x), distance walked m, gait amplitude 0..1)."""
        t = max(float(t), 0.0)
        walked = 0.0
        t0 = 0.0
        for i, leg in enumerate(self.legs):
            t1 = t0 + leg.duration_s
            p, q = np.asarray(leg.start_xy, float), np.asarray(leg.end_xy, float)
            if t <= t1 or i == len(self.legs) - 1:
                tau = min(t - t0, leg.duration_s)
                if leg.speed_mps > 0:
                    d = q - p
                    heading = float(np.arctan2(d[1], d[0]))
                    frac = tau / leg.duration_s
                    ramp = min(1.0, tau / 0.4, (leg.duration_s - tau) / 0.4)  # start and stop over 0.4 s
                    amp = float(np.clip(ramp, 0.0, 1.0)) ** 0.5
                    return p + frac * d, heading, walked + tau * leg.speed_mps, amp
                h0 = self._heading_of(i - 1) if i > 0 else self._heading_of(i + 1)
                h1 = self._heading_of(i + 1) if i + 1 < len(self.legs) else h0
                dh = (h1 - h0 + np.pi) % (2 * np.pi) - np.pi
                s = tau / leg.duration_s if leg.duration_s > 0 else 1.0
                s = s * s * (3 - 2 * s)
                return p, h0 + s * dh, walked, 0.0
            walked += leg.speed_mps * leg.duration_s
            t0 = t1
        raise AssertionError("unreachable: legs is never empty")

    def _heading_of(self, i: int) -> float:
        leg = self.legs[min(max(i, 0), len(self.legs) - 1)]
        d = np.asarray(leg.end_xy, float) - np.asarray(leg.start_xy, float)
        if np.linalg.norm(d) == 0:
            return 0.0
        return float(np.arctan2(d[1], d[0]))

    def pose(self, t: float) -> tuple[Capsules, dict[str, np.ndarray]]:
        """The body's capsules and reference points (each (3,), site frame) at time ``t``."""
        xy, heading, walked, amp = self._state(t)
        s = self.look.height_m / 1.75
        phi = 2 * np.pi * walked / STRIDE_M + self.phase0
        fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
        lat = np.array([-np.sin(heading), np.cos(heading), 0.0])  # to the person's left
        up = np.array([0.0, 0.0, 1.0])
        thigh, shin = 0.44 * s, 0.43 * s
        ankle_h = 0.07 * s
        legs = []
        for side, sign in ((+1, 1.0), (-1, -1.0)):
            hip_flex = amp * np.radians(24.0) * np.sin(phi) * sign
            knee = np.radians(6.0) + amp * np.radians(48.0) * max(0.0, np.cos(phi) * sign) ** 1.5
            legs.append((side, hip_flex, knee))
        leg_len = [thigh * np.cos(h) + shin * np.cos(h - k) for _, h, k in legs]
        pelvis_z = max(leg_len) + ankle_h
        origin = np.array([xy[0], xy[1], 0.0])

        def P(f, l, z):
            return origin + f * fwd + l * lat + z * up

        a, b, r, col, stripes = [], [], [], [], []

        def add(p, q, radius, color, stripe=0.0):
            a.append(p)
            b.append(q)
            r.append(radius)
            col.append(color)
            stripes.append(stripe)

        look = self.look
        ankles = []
        for side, hip_flex, knee in legs:
            hip = P(0.0, side * 0.09 * s, pelvis_z)
            knee_p = hip + thigh * (np.sin(hip_flex) * fwd - np.cos(hip_flex) * up)
            ankle = knee_p + shin * (np.sin(hip_flex - knee) * fwd - np.cos(hip_flex - knee) * up)
            toe = ankle + 0.17 * s * fwd - 0.02 * s * up
            add(hip, knee_p, 0.075 * s, look.trousers)
            add(knee_p, ankle, 0.058 * s, look.trousers)
            add(ankle - 0.04 * s * fwd, toe, 0.045 * s, look.shoes)
            ankles.append(ankle)
        lean = 0.04 * amp
        chest_z = pelvis_z + 0.50 * s
        add(P(0.0, 0.08 * s, pelvis_z), P(0.0, -0.08 * s, pelvis_z), 0.12 * s, look.trousers)
        for side in (+1, -1):
            add(P(0.0, side * 0.07 * s, pelvis_z + 0.05 * s), P(lean, side * 0.075 * s, chest_z), 0.125 * s,
                look.shirt, 0.25)
        neck_base = P(lean, 0.0, chest_z + 0.06 * s)
        head_c = P(lean + 0.01, 0.0, chest_z + 0.23 * s)
        add(neck_base, head_c - 0.08 * s * up, 0.05 * s, look.skin)
        add(head_c, head_c, 0.105 * s, look.skin)
        add(head_c + 0.02 * s * up - 0.02 * s * fwd, head_c + 0.02 * s * up - 0.02 * s * fwd, 0.095 * s, look.hair)
        head_top = head_c + 0.105 * s * up
        add(head_top - 0.005 * up, head_top - 0.005 * up, 0.035, (0.55, 0.55, 0.55))
        for side, sign in ((+1, 1.0), (-1, -1.0)):
            shoulder = P(lean, side * 0.19 * s, chest_z - 0.03 * s)
            swing = -amp * np.radians(22.0) * np.sin(phi) * sign
            elbow = shoulder + 0.29 * s * (np.sin(swing) * fwd - np.cos(swing) * up) + side * 0.02 * s * lat
            fore = swing + np.radians(12.0 + 14.0 * amp * max(0.0, -np.sin(phi) * sign))
            wrist = elbow + 0.26 * s * (np.sin(fore) * fwd - np.cos(fore) * up)
            add(shoulder, elbow, 0.048 * s, look.shirt, 0.25)
            add(elbow, wrist, 0.04 * s, look.skin)
            add(wrist, wrist, 0.045 * s, look.skin)
        caps = Capsules(np.array(a), np.array(b), np.array(r), np.array(col), np.array(stripes))
        feet = (ankles[0] + ankles[1]) / 2
        refs = {
            "centroid": caps.centroid(),
            "feet": np.array([feet[0], feet[1], 0.0]),
            "head_top": head_top,
            "antenna": head_top + np.array([0.0, 0.0, 0.03]),
        }
        return caps, refs


@dataclass(frozen=True)
class Bush:
    """A cluster of spheres swaying in the wind around ``base_xy`` (site, m)."""

    base_xy: tuple[float, float]
    seed: int

    def pose(self, t: float) -> Capsules:
        rng = np.random.default_rng(self.seed)
        n = 14
        offs = rng.uniform([-0.45, -0.3, 0.25], [0.45, 0.3, 1.1], size=(n, 3))
        r = rng.uniform(0.18, 0.32, size=n)
        phase = rng.uniform(0, 2 * np.pi, size=n)
        green = np.stack([rng.uniform(0.05, 0.12, n), rng.uniform(0.18, 0.32, n), rng.uniform(0.03, 0.08, n)], 1)
        sway = 0.09 * offs[:, 2] * (np.sin(2 * np.pi * 0.45 * t + phase) + 0.5 * np.sin(2 * np.pi * 1.3 * t))
        c = np.array([self.base_xy[0], self.base_xy[1], 0.0]) + offs
        c[:, 0] += sway
        c[:, 1] += 0.4 * sway
        return Capsules(c, c.copy(), r, green, np.zeros(n))


@dataclass(frozen=True)
class Flag:
    """A flag on a pole at ``pole_xy`` (site, m): stacked horizontal tubes waving with a phase lag."""

    pole_xy: tuple[float, float]
    top_m: float = 2.2

    def pose(self, t: float) -> Capsules:
        rows = 6
        a, b, col = [], [], []
        for i in range(rows):
            z = self.top_m - 0.09 * i
            ang = np.radians(200.0 + 28.0 * np.sin(2 * np.pi * 0.7 * t + 0.5 * i) + 8 * np.sin(2 * np.pi * 1.9 * t))
            p = np.array([self.pole_xy[0], self.pole_xy[1], z])
            a.append(p)
            b.append(p + 0.85 * np.array([np.cos(ang), np.sin(ang), 0.0]) + np.array([0, 0, -0.05 * np.sin(t + i)]))
            col.append((0.05, 0.15, 0.55) if i % 2 == 0 else (0.85, 0.85, 0.85))
        return Capsules(np.array(a), np.array(b), np.full(rows, 0.05), np.array(col), np.zeros(rows))


def walker_from_spec(p: PersonSpec, track_id: int, seconds: float) -> Walker:
    """The walker of a scene spec's person, its itinerary covering at least ``seconds`` (s) of video."""
    if p.mode not in ("once", "shuttle") or len(p.waypoints_m) < 2 or p.speed_mps <= 0:
        raise InputError(f"person {track_id}: need >= 2 waypoints, speed > 0 and mode once|shuttle")
    pts = [np.asarray(w, float) for w in p.waypoints_m]
    legs = [PathLeg(p.waypoints_m[0], p.waypoints_m[0], 0.0, p.start_s)] if p.start_s > 0 else []
    legs += _pass_legs(pts, sorted(p.stops), p.speed_mps)
    if p.mode == "shuttle":
        turn_end = PathLeg(tuple(pts[-1]), tuple(pts[-1]), 0.0, p.turn_s)
        turn_start = PathLeg(tuple(pts[0]), tuple(pts[0]), 0.0, p.turn_s)
        legs.append(turn_end)
        while sum(leg.duration_s for leg in legs) <= seconds + 1.0:
            legs += [*_pass_legs(pts[::-1], [], p.speed_mps), turn_start, *_pass_legs(pts, [], p.speed_mps), turn_end]
    return Walker(track_id, tuple(legs), p.look, p.phase0)


def _pass_legs(pts: list[np.ndarray], stops: list[tuple[float, float]], speed: float) -> list[PathLeg]:
    """Legs walking the polyline ``pts`` once, standing ``dur`` s at each (distance m, dur) stop."""
    legs: list[PathLeg] = []
    walked = 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        seg = float(np.linalg.norm(b - a))
        cur = a
        for d, dur in [s for s in stops if walked <= s[0] < walked + seg]:
            mid = a + (d - walked) / seg * (b - a)
            legs += [PathLeg(tuple(cur), tuple(mid), speed, float(np.linalg.norm(mid - cur)) / speed),
                     PathLeg(tuple(mid), tuple(mid), 0.0, dur)]
            cur = mid
        legs.append(PathLeg(tuple(cur), tuple(b), speed, float(np.linalg.norm(b - cur)) / speed))
        walked += seg
    return legs
