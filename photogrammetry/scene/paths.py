"""Itineraries of the demo scene's people: where a person is, which way they face, how far they have
walked and how strongly they stride, at any time.

Frames and units: site frame (metres, x along the camera base, y forward, z up; see
``photogrammetry.scene.rig``), headings in radians in the site xy plane from +x towards +y, times in
seconds on the video clock.

An itinerary is a sequence of *phases* over one *unrolled* polyline (a shuttle's way back is appended to
the way there, so arc length along it is the distance walked): a walking phase covers a run of segments
at a constant speed, a standing phase holds the person at a vertex while they turn. All tables are
precomputed; ``Itinerary.state`` finds the phase and the segment with ``np.searchsorted``, so its cost
does not grow with the number of vertices (a densely sampled curve) or phases (many shuttle passes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.spec import PATH_MODES, PersonSpec

RAMP_S = 0.4
"""Time (s) over which the gait builds up after setting off and dies down before stopping: people reach
their walking rhythm within about one step."""

CORNER_S = 0.3
"""Time (s) over which the heading turns at a sharp corner of a path: the body turns over about half a
step instead of snapping to the new direction. On a densely sampled curve the turns of neighbouring
vertices overlap into a smooth change of heading."""

HORIZON_PAD_S = 1.0
"""A shuttle's itinerary is laid out this far (s) beyond the video, for clock offsets and dropped slots."""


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


@dataclass(frozen=True)
class Motion:
    """A person's state at one instant: ``xy`` (2,) ground position (site, m); ``heading`` (rad, site,
    from +x towards +y) the direction the body faces; ``walked_m`` distance walked since the start (m),
    which drives the gait phase; ``gait`` 0..1 strength of the gait (0 = standing)."""

    xy: np.ndarray
    heading: float
    walked_m: float
    gait: float


@dataclass(frozen=True, eq=False)
class Itinerary:
    """Precomputed tables of a person's itinerary (build with ``itinerary_from_spec`` or
    ``itinerary_from_legs``).

    Attributes:
        verts: (V, 2) vertices of the unrolled polyline (site, m); cum: (V,) arc length at each vertex (m);
        seg_heading: (V-1,) heading of each segment (rad).
        corner_s, corner_lo, corner_hi, corner_delta, corner_vertex: (C,) smoothed corners — arc length of
        the vertex, the arc-length window over which the heading turns, the turn (rad, in (-π, π]) and
        the vertex index; corner_half_m: the widest half window (m).
        t_start, t_end, dur: (P,) phase times (s); s0: (P,) arc length at the phase start (m); speed: (P,)
        m/s (0 = standing); k0, k1: (P,) first and last segment of a walking phase, the vertex of a
        standing one (in k0); h0, dh: (P,) a standing phase's heading at its start and its turn (rad).
    """

    verts: np.ndarray
    cum: np.ndarray
    seg_heading: np.ndarray
    corner_s: np.ndarray
    corner_lo: np.ndarray
    corner_hi: np.ndarray
    corner_delta: np.ndarray
    corner_vertex: np.ndarray
    corner_half_m: float
    t_start: np.ndarray
    t_end: np.ndarray
    dur: np.ndarray
    s0: np.ndarray
    speed: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    h0: np.ndarray
    dh: np.ndarray

    @property
    def walking_speed(self) -> float:
        """The fastest walking phase's speed (m/s; 0 if the person never walks)."""
        return float(self.speed.max())

    def state(self, t: float) -> Motion:
        """The person's ``Motion`` at time ``t`` (s); before 0 as at 0, after the last phase as at its end."""
        t = max(float(t), 0.0)
        i = min(int(np.searchsorted(self.t_end, t, side="left")), self.t_end.size - 1)
        dur = float(self.dur[i])
        tau = min(max(t - float(self.t_start[i]), 0.0), dur)
        if self.speed[i] == 0.0:
            u = tau / dur if dur > 0 else 1.0
            heading = float(self.h0[i]) + u * u * (3 - 2 * u) * float(self.dh[i])
            return Motion(self.verts[self.k0[i]].copy(), heading, float(self.s0[i]), 0.0)
        s = float(self.s0[i]) + float(self.speed[i]) * tau
        k = min(max(int(np.searchsorted(self.cum, s, side="right")) - 1, int(self.k0[i])), int(self.k1[i]))
        p, q = self.verts[k], self.verts[k + 1]
        xy = p + (s - float(self.cum[k])) / float(self.cum[k + 1] - self.cum[k]) * (q - p)
        ramp = min(1.0, tau / RAMP_S, (dur - tau) / RAMP_S)
        return Motion(xy, self.heading_at(s, k), s, max(ramp, 0.0) ** 0.5)

    def heading_at(self, s: float, k: int) -> float:
        """Heading (rad) of a person at arc length ``s`` (m) on segment ``k``: the segment's heading, with
        every corner whose window holds ``s`` turned in proportion to how far through its window ``s``
        is (a box-smoothed heading; exactly the segment's heading away from corners)."""
        lo = int(np.searchsorted(self.corner_s, s - self.corner_half_m, side="left"))
        hi = int(np.searchsorted(self.corner_s, s + self.corner_half_m, side="right"))
        h = float(self.seg_heading[k])
        if hi > lo:
            c = slice(lo, hi)
            ramp = np.clip((s - self.corner_lo[c]) / (self.corner_hi[c] - self.corner_lo[c]), 0.0, 1.0)
            passed = self.corner_vertex[c] <= k
            h += float(np.sum(self.corner_delta[c] * (ramp - passed)))
        return h


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-π, π) (rad)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


class _Builder:
    """Lays out an itinerary phase by phase along an unrolled polyline (site, m; s)."""

    def __init__(self, start_xy) -> None:
        self.verts: list[tuple[float, float]] = [(float(start_xy[0]), float(start_xy[1]))]
        self.phases: list[tuple[str, float, float, int, int]] = []  # kind, duration, speed, first, last
        self.t = 0.0

    def walk(self, points, speed_mps: float) -> None:
        """Walk through ``points`` (site xy, m) at ``speed_mps`` without pausing; repeated points are
        dropped, and a walk that goes nowhere adds no phase."""
        first = len(self.verts) - 1
        for x, y in points:
            if (float(x), float(y)) != self.verts[-1]:
                self.verts.append((float(x), float(y)))
        last = len(self.verts) - 2
        if last < first:
            return
        seg = np.diff(np.asarray(self.verts[first:]), axis=0)
        duration = float(np.hypot(seg[:, 0], seg[:, 1]).sum()) / speed_mps
        self.phases.append(("walk", duration, float(speed_mps), first, last))
        self.t += duration

    def stand(self, duration_s: float) -> None:
        """Stand still at the current vertex for ``duration_s`` (s), turning towards the next walk."""
        v = len(self.verts) - 1
        self.phases.append(("stand", float(duration_s), 0.0, v, v))
        self.t += float(duration_s)

    def build(self) -> Itinerary:
        if not any(kind == "walk" for kind, *_ in self.phases):
            raise InputError("itinerary: the person never walks (a path needs two distinct points)")
        verts = np.asarray(self.verts, float)
        seg = np.diff(verts, axis=0)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
        seg_heading = np.arctan2(seg[:, 1], seg[:, 0])
        corners = self._corners(cum, seg_heading)
        dur = np.array([p[1] for p in self.phases])
        t_end = np.cumsum(dur)
        speed = np.array([p[2] for p in self.phases])
        k0 = np.array([p[3] for p in self.phases], dtype=np.int64)
        k1 = np.array([p[4] for p in self.phases], dtype=np.int64)
        s0 = cum[k0]
        partial = Itinerary(verts, cum, seg_heading, *corners, t_end - dur, t_end, dur, s0, speed, k0, k1,
                            np.zeros(dur.size), np.zeros(dur.size))
        h0, dh = self._turns(partial)
        return Itinerary(verts, cum, seg_heading, *corners, t_end - dur, t_end, dur, s0, speed, k0, k1, h0, dh)

    def _corners(self, cum: np.ndarray, seg_heading: np.ndarray):
        """Tables of the inner vertices of walking phases where the heading changes: each turns over
        ``CORNER_S`` of walking, centred on the vertex and kept inside its phase."""
        rows = []
        for kind, _, speed, first, last in self.phases:
            if kind != "walk":
                continue
            for v in range(first + 1, last + 1):
                delta = float(_wrap(seg_heading[v] - seg_heading[v - 1]))
                if delta != 0.0:
                    half = 0.5 * CORNER_S * speed
                    rows.append((cum[v], max(cum[v] - half, cum[first]), min(cum[v] + half, cum[last + 1]),
                                 delta, v, half))
        table = np.array(rows, float).reshape(-1, 6)
        return (table[:, 0], table[:, 1], table[:, 2], table[:, 3], table[:, 4].astype(np.int64),
                float(table[:, 5].max(initial=0.0)))

    def _turns(self, it: Itinerary) -> tuple[np.ndarray, np.ndarray]:
        """Each standing phase turns (smoothstep in time) from the heading it arrived with to the heading
        of the next walk (the shorter way round; a U-turn turns clockwise by -π); before any walk it
        faces the first walk, after the last it keeps its heading."""
        n = len(self.phases)
        h0, dh = np.zeros(n), np.zeros(n)
        arrive = None
        for i, (kind, _, _, _, last) in enumerate(self.phases):
            if kind == "walk":
                arrive = it.heading_at(float(it.cum[last + 1]), last)
                continue
            leave = next((it.heading_at(float(it.cum[p[3]]), p[3]) for p in self.phases[i + 1:] if p[0] == "walk"),
                         None)
            start = arrive if arrive is not None else leave
            end = leave if leave is not None else start
            h0[i], dh[i] = start, _wrap(end - start)
            arrive = start + dh[i]
        return h0, dh


def itinerary_from_legs(legs: tuple[PathLeg, ...]) -> Itinerary:
    """The itinerary of contiguous legs (each leg starts where the previous one ended): every walking leg
    is its own phase (the gait ramps up and down on each), every standing leg a standing phase."""
    if not legs:
        raise InputError("itinerary: no legs")
    b = _Builder(legs[0].start_xy)
    for leg in legs:
        if leg.speed_mps > 0:
            b.walk([leg.end_xy], leg.speed_mps)
        else:
            b.stand(leg.duration_s)
    return b.build()


def itinerary_from_spec(p: PersonSpec, seconds: float) -> Itinerary:
    """The itinerary of a scene spec's person (see ``PersonSpec``): stand at the first vertex until
    ``start_s``; walk the polyline at ``speed_mps``, standing at each of ``stops`` (distance along the
    first pass, m; duration, s); then ``once``: stand at the end for good, or ``shuttle``: turn for
    ``turn_s`` and walk back, and so on until ``seconds + HORIZON_PAD_S`` are covered."""
    pts = _check(p)
    b = _Builder(pts[0])
    if p.start_s > 0:
        b.stand(p.start_s)
    for piece, stop in _pieces(pts, sorted(p.stops)):
        b.walk(piece, p.speed_mps)
        if stop is not None:
            b.stand(stop)
    forward = False
    while p.mode == "shuttle" and b.t <= seconds + HORIZON_PAD_S:
        b.stand(p.turn_s)
        b.walk(pts[1:] if forward else pts[-2::-1], p.speed_mps)
        forward = not forward
    return b.build()


def _check(p: PersonSpec) -> np.ndarray:
    """The person's waypoints (N, 2; repeated vertices dropped) after checking the spec's walking fields."""
    pts = np.asarray(p.waypoints_m, float).reshape(-1, 2)
    pts = pts[np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]]  # drop repeated vertices
    if p.mode not in PATH_MODES:
        raise InputError(f"person: mode {p.mode!r} is not one of {PATH_MODES}")
    if not p.speed_mps > 0 or p.turn_s < 0 or p.start_s < 0 or any(d < 0 for _, d in p.stops):
        raise InputError("person: need speed_mps > 0 and non-negative turn_s, start_s and stop durations")
    if len(pts) < 2:
        raise InputError("person: a path needs at least two distinct waypoints")
    return pts


def _pieces(pts: np.ndarray, stops: list[tuple[float, float]]):
    """The polyline cut at the stops' distances (m, clipped to the path): (points after the cut before,
    up to and including the stop point; the stop's duration or None for the last piece)."""
    seg = np.diff(pts, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
    done = 0.0
    for dist, duration in stops:
        d = min(max(float(dist), 0.0), float(cum[-1]))
        inner = [tuple(v) for v, c in zip(pts, cum) if done < c < d]
        yield inner + [tuple(_point_at(pts, cum, d))], duration
        done = d
    yield [tuple(v) for v, c in zip(pts, cum) if c > done], None


def _point_at(pts: np.ndarray, cum: np.ndarray, d: float) -> np.ndarray:
    """The point at arc length ``d`` (m) along the polyline ``pts`` with vertex arc lengths ``cum``."""
    k = min(int(np.searchsorted(cum, d, side="right")) - 1, len(pts) - 2)
    return pts[k] + (d - cum[k]) / (cum[k + 1] - cum[k]) * (pts[k + 1] - pts[k])

