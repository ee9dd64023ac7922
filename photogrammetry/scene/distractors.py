"""Moving things that are not people, as unions of capsules: flags, bushes, vehicles and birds.

Built from ``DistractorSpec``s; each object's ``pose(t)`` gives its ``body.Capsules`` at time ``t`` (s, video
clock) in the site frame (m, z up). A vehicle or bird follows a polyline path at constant speed from its
start time, faces along the path, and stays at the path's end when it arrives (before it starts: at the
first vertex).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.body import Capsules
from photogrammetry.scene.spec import DISTRACTORS, DistractorSpec

WINDOW = (0.04, 0.05, 0.06)
"""Albedo of a vehicle's windows (dark glass)."""
TYRE = (0.03, 0.03, 0.03)


@dataclass(frozen=True)
class Bush:
    """A cluster of 14 spheres swaying in the wind around ``base_xy`` (site, m); ``size`` scales it."""

    base_xy: tuple[float, float]
    seed: int
    size: float = 1.0

    def pose(self, t: float) -> Capsules:
        rng = np.random.default_rng(self.seed)
        n = 14
        offs = rng.uniform([-0.45, -0.3, 0.25], [0.45, 0.3, 1.1], size=(n, 3)) * self.size
        r = rng.uniform(0.18, 0.32, size=n) * self.size
        phase = rng.uniform(0, 2 * np.pi, size=n)
        green = np.stack([rng.uniform(0.05, 0.12, n), rng.uniform(0.18, 0.32, n), rng.uniform(0.03, 0.08, n)], 1)
        sway = 0.09 * offs[:, 2] * (np.sin(2 * np.pi * 0.45 * t + phase) + 0.5 * np.sin(2 * np.pi * 1.3 * t))
        c = np.array([self.base_xy[0], self.base_xy[1], 0.0]) + offs
        c[:, 0] += sway
        c[:, 1] += 0.4 * sway
        return Capsules(c, c.copy(), r, green, np.zeros(n))


@dataclass(frozen=True)
class Flag:
    """A blue-and-white flag on a pole at ``pole_xy`` (site, m), top edge at ``top_m``: six stacked horizontal
    tubes waving with a phase lag; ``size`` scales its length."""

    pole_xy: tuple[float, float]
    top_m: float = 2.2
    size: float = 1.0

    def pose(self, t: float) -> Capsules:
        rows = 6
        a, b, col = [], [], []
        for i in range(rows):
            z = self.top_m - 0.09 * i
            ang = np.radians(200.0 + 28.0 * np.sin(2 * np.pi * 0.7 * t + 0.5 * i) + 8 * np.sin(2 * np.pi * 1.9 * t))
            p = np.array([self.pole_xy[0], self.pole_xy[1], z])
            a.append(p)
            b.append(p + 0.85 * self.size * np.array([np.cos(ang), np.sin(ang), 0.0])
                     + np.array([0, 0, -0.05 * np.sin(t + i)]))
            col.append((0.05, 0.15, 0.55) if i % 2 == 0 else (0.85, 0.85, 0.85))
        return Capsules(np.array(a), np.array(b), np.full(rows, 0.05), np.array(col), np.zeros(rows))


@dataclass(frozen=True)
class PathMotion:
    """Constant-speed travel along a polyline (site xy, m) from ``start_s``; at rest at either end."""

    path: tuple[tuple[float, float], ...]
    speed_mps: float
    start_s: float

    def state(self, t: float) -> tuple[np.ndarray, float, bool]:
        """(position xy (2,), heading rad from site +x, moving) at time ``t``."""
        pts = np.asarray(self.path, dtype=float)
        seg = np.diff(pts, axis=0)
        length = np.linalg.norm(seg, axis=1)
        keep = length > 1e-9
        if not keep.any():
            return pts[0], 0.0, False
        seg, length, starts = seg[keep], length[keep], pts[:-1][keep]
        cum = np.concatenate([[0.0], np.cumsum(length)])
        s = self.speed_mps * max(float(t) - self.start_s, 0.0)
        moving = 0.0 < s < cum[-1]
        s = min(s, cum[-1])
        i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(length) - 1))
        frac = (s - cum[i]) / length[i]
        return starts[i] + frac * seg[i], float(np.arctan2(seg[i, 1], seg[i, 0])), moving


def _heading_axes(heading: float) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) unit vectors (site frame) of a body facing ``heading`` (rad, from +x towards +y)."""
    return (np.array([np.cos(heading), np.sin(heading), 0.0]), np.array([-np.sin(heading), np.cos(heading), 0.0]))


@dataclass(frozen=True)
class Vehicle:
    """A car-sized rounded body (length 4.2, width 1.8, height 1.5 m times ``size``) of fat horizontal capsules:
    a three-tube lower body in ``colour``, a two-tube cabin with dark windows under a roof tube, four tyres;
    driving ``motion``."""

    motion: PathMotion
    colour: tuple[float, float, float]
    size: float = 1.0

    def pose(self, t: float) -> Capsules:
        xy, heading, _ = self.motion.state(t)
        s = self.size
        fwd, lat = _heading_axes(heading)
        base = np.array([xy[0], xy[1], 0.0])

        def P(f, l, z):
            return base + s * (f * fwd + l * lat + np.array([0.0, 0.0, z]))

        parts = []  # (a, b, r, colour)
        for side in (-0.45, 0.0, 0.45):  # lower body: z 0.15..1.05, length 4.2, width 1.8
            parts.append((P(-1.65, side, 0.6), P(1.65, side, 0.6), 0.45 * s, self.colour))
        for side in (-0.5, 0.5):  # cabin with windows: up to z 1.4
            parts.append((P(-1.0, side, 1.05), P(0.75, side, 1.05), 0.35 * s, WINDOW))
        parts.append((P(-0.95, 0.0, 1.27), P(0.65, 0.0, 1.27), 0.23 * s, self.colour))  # roof: top at 1.5
        for f in (-1.3, 1.3):
            for side in (-0.58, 0.58):
                parts.append((P(f, side, 0.32), P(f, side, 0.32), 0.32 * s, TYRE))
        a, b, r, col = zip(*parts)
        return Capsules(np.array(a), np.array(b), np.array(r), np.array(col), np.zeros(len(parts)))


@dataclass(frozen=True)
class Bird:
    """A small bird (body 0.15 m times ``size``) flapping two thin wings at 4 Hz (±40°), flying ``motion`` at
    ``height_m`` above the ground; wings a darker shade of ``colour``."""

    motion: PathMotion
    height_m: float
    colour: tuple[float, float, float]
    size: float = 1.0
    phase: float = 0.0

    def pose(self, t: float) -> Capsules:
        xy, heading, _ = self.motion.state(t)
        s = self.size
        fwd, lat = _heading_axes(heading)
        c = np.array([xy[0], xy[1], self.height_m])
        flap = np.radians(40.0) * np.sin(2 * np.pi * 4.0 * t + self.phase)
        wing = np.array(self.colour) * 0.7
        a = [c - 0.075 * s * fwd]
        b = [c + 0.075 * s * fwd]
        r = [0.035 * s]
        col = [self.colour]
        for side in (1.0, -1.0):
            root = c + side * 0.02 * s * lat
            tip = root + 0.2 * s * (side * np.cos(flap) * lat + np.array([0.0, 0.0, np.sin(flap)]))
            a.append(root)
            b.append(tip)
            r.append(0.012 * s)
            col.append(wing)
        return Capsules(np.array(a), np.array(b), np.array(r), np.array(col), np.zeros(3))


def build_distractors(specs: tuple[DistractorSpec, ...], seed: int) -> list:
    """Objects with ``pose(t) -> Capsules`` for ``specs``, in order. The k-th bush's shape comes from
    ``seed + 7919 k`` (the first bush of a scene is the one ``seed`` gives); a flag's top is at
    ``height_m`` (2.2 m when 0); a bird's wing phase comes from the seed and its index. ``colour`` paints
    vehicles and birds (flags and bushes keep their own colours). Raises InputError on an unknown kind or
    a vehicle or bird without a path of >= 2 vertices."""
    out: list = []
    bushes = 0
    for i, d in enumerate(specs):
        if d.kind not in DISTRACTORS:
            raise InputError(f"distractor kind {d.kind!r}: choose one of {', '.join(DISTRACTORS)}")
        if d.kind == "bush":
            out.append(Bush(d.xy_m, int(seed) + 7919 * bushes, d.size))
            bushes += 1
        elif d.kind == "flag":
            out.append(Flag(d.xy_m, d.height_m or 2.2, d.size))
        else:
            if len(d.path_m) < 2:
                raise InputError(f"distractor {i} ({d.kind}): path_m needs at least 2 vertices")
            motion = PathMotion(tuple(d.path_m), float(d.speed_mps), float(d.start_s))
            if d.kind == "vehicle":
                out.append(Vehicle(motion, d.colour, d.size))
            else:
                phase = float(np.random.default_rng([int(seed), i]).uniform(0, 2 * np.pi))
                out.append(Bird(motion, float(d.height_m), d.colour, d.size, phase))
    return out
