"""The scene ensemble: randomised members with a held-back test split.

Each member is a ``SceneSpec`` drawn from wide distributions of every factor that matters to the chain —
the rig (camera height 3–15 m, base 1–8 m, convergence 0–45°, mounting roll/pitch/yaw errors, image size
640×480 … 1920×1080, field of view, principal point, radial and tangential distortion, sensor noise,
MJPG/H.264 at several qualities, 5–30 fps, dropped frames, clock offsets), the people (1–6, or a crowd of
30–50; height 1.5–2.0 m, build, clothing, colours close to the ground, bags, 0.5–2 m/s, straight, curved,
radial and stop-and-go paths, entering and leaving through the image borders, walking behind occluders),
the world (ground and wall textures, real MEVA photographs when available, posts, parked cars, crates) and
moving distractors (flags, bushes, vehicles, birds), and the light (sun azimuth/elevation, overcast, cloud
shadows, drift, dusk, night with street lamps and flood lights).

Splits: a member's seed is derived from (split, kind, index) only, so ``test`` members are a fixed set
that no tuning reads (develop on ``train``, report ``test``). The draw is recorded in the spec
(``scene.json`` key ``spec``; the flat factor table under ``spec.extra.draw``).

Two factors are stratified by the member's index rather than drawn, so that a split of a dozen members
already holds every stratum more than once (a dozen independent draws miss a condition of probability
1/6 one time in nine): even indices are of the paper's class (base ≥ 2 m, image ≥ 1024×768, people within
10 m of the cameras: the geometry the accuracy targets are stated for), odd ones draw from the full ranges;
and the light condition of the pair (2k, 2k + 1) cycles through ``LIGHT_CYCLE`` (half daylight, and night,
overcast and dusk once each in six pairs). Everything else is drawn from the member's seed.

Cameras beyond the pair (``n_cameras`` 3 or 4, members of their own seeds and names ``<split>-<N>cam-<index>``):
each further camera stands around the pair's common view, at a distance from its middle like the pair's
and 25–90° to either side of the pair's viewing direction, aims at it and sees at least half of it (the
ground where a whole person is in view); people and control plates are then drawn where every camera sees
them. Such a member's cameras run on free-running clocks — every camera but the first (the video clock) is
offset by U(−80, 80) ms and drifts by U(−30, 30) ppm, the recorder stamps no frames (``VideoSpec.timestamps``)
and loses none (a loss the files could not reveal) — so the pipeline must estimate the clocks; its
synchronised twin (``photogrammetry.scene.cameras.synchronised``) is the same member with every clock at 0.
Two-camera members are drawn exactly as before the option existed.

Frames: site frame as ``photogrammetry.scene.spec`` (x along the base, y forward, z up, metres).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.member_cameras import MAX_FRAMES, N_CAMERAS, extra_cameras, free_clocks, pair_cameras
from photogrammetry.scene.spec import (
    BoxSpec,
    CameraSpec,
    CloudShadowSpec,
    DistractorSpec,
    GnssSpec,
    LampSpec,
    LightSpec,
    Look,
    PersonSpec,
    PoleSpec,
    SceneSpec,
    TargetSpec,
    VideoSpec,
    WorldSpec,
)
from photogrammetry.scene.visibility import (
    View,
    common_region,
    seen_long_enough,
    unobstructed,
    view_of,
)

SPLITS = {"train": 0, "test": 1}
KINDS = {"standard": 0, "crowd": 1}
LIGHT_CYCLE = ("day", "night", "overcast", "day", "dusk", "day")
FPS_CHOICES = (5.0, 7.5, 10.0, 12.5, 15.0, 25.0, 30.0)
MIN_COMMON_M2 = 12.0
MEVA_FRAMES = ("G328.png", "G341.png", "G424.png", "G436.png", "G505.png", "G506.png")


def member_seed(split: str, index: int, kind: str = "standard", n_cameras: int = 2) -> int:
    """The seed of member ``index`` of ``split`` ("train"/"test"), ``kind`` ("standard"/"crowd") and
    ``n_cameras`` (2 to 4; members with more than two cameras have seeds of their own)."""
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}; choose train or test")
    if kind not in KINDS:
        raise InputError(f"unknown ensemble kind {kind!r}; choose {' or '.join(KINDS)}")
    if int(index) != index or index < 0:
        raise InputError(f"member index must be a non-negative integer, got {index!r}")
    if n_cameras not in N_CAMERAS:
        raise InputError(f"ensemble members have {', '.join(map(str, N_CAMERAS))} cameras, got {n_cameras!r} "
                         "(stereotrack scene ensemble --cameras N)")
    key = [20261217, SPLITS[split], KINDS[kind], int(index)] + ([int(n_cameras)] if n_cameras > 2 else [])
    return int(np.random.SeedSequence(key).generate_state(1)[0])


def member_name(split: str, index: int, kind: str = "standard", n_cameras: int = 2) -> str:
    cams = f"{n_cameras}cam-" if n_cameras > 2 else ""
    return f"{split}-{'crowd-' if kind == 'crowd' else ''}{cams}{index:03d}"


def member_spec(split: str, index: int, kind: str = "standard", n_cameras: int = 2) -> SceneSpec:
    """The ``SceneSpec`` of one ensemble member (deterministic for its split, kind, index and number of
    cameras)."""
    seed = member_seed(split, index, kind, n_cameras)
    rng = np.random.default_rng(seed)
    paper = kind == "standard" and index % 2 == 0
    light = LIGHT_CYCLE[(index // 2) % len(LIGHT_CYCLE)] if kind == "standard" else "day"
    return draw_scene(rng, seed, member_name(split, index, kind, n_cameras), kind, paper, light, n_cameras)


def _colour(rng: np.random.Generator, near: tuple[float, float, float] | None = None) -> tuple[float, float, float]:
    """A clothing albedo: a random hue and value, or (camouflage) within ±15 % of ``near``."""
    if near is not None:
        c = np.asarray(near) * rng.uniform(0.85, 1.15, 3)
    else:
        hue = rng.uniform(0, 1)
        val = rng.uniform(0.03, 0.75)
        sat = rng.uniform(0.0, 0.8)
        base = np.array([abs(((hue * 6 + k) % 6) - 3) - 1 for k in (0, 4, 2)]).clip(0, 1)
        c = val * ((1 - sat) + sat * base)
    return tuple(float(v) for v in np.clip(c, 0.01, 0.95))


GROUND_ALBEDO = {"paving": (0.34, 0.32, 0.29), "asphalt": (0.12, 0.12, 0.12), "gravel": (0.35, 0.33, 0.30),
                 "grass": (0.10, 0.18, 0.06), "photo": (0.25, 0.25, 0.25)}
"""Mean ground albedo of each ground kind, for clothing drawn close to the background."""


def _path(rng: np.random.Generator, common: np.ndarray, seen: np.ndarray, draw_kind: str
          ) -> tuple[tuple[tuple[float, float], ...], bool]:
    """Waypoints (site xy) of one walker's path of kind ``draw_kind`` and whether it enters/leaves through
    the image borders (its ends lie outside every view)."""
    lo, hi = common.min(axis=0), common.max(axis=0)
    a = common[int(rng.integers(len(common)))]
    if draw_kind == "radial":
        direction = np.array([rng.normal(0, 0.2), 1.0])
    elif draw_kind == "diagonal":
        ang = rng.uniform(25, 65) * rng.choice([-1, 1])
        direction = np.array([math.sin(math.radians(ang)), math.cos(math.radians(ang))])
    else:
        direction = np.array([1.0, rng.normal(0, 0.1)])
    direction /= np.linalg.norm(direction)
    span = max(float(np.linalg.norm(hi - lo)), 4.0)
    through_border = rng.random() < 0.4
    half = span * (0.9 if through_border else rng.uniform(0.25, 0.45))
    p, q = a - half * direction, a + half * direction
    if through_border:
        # each end just outside every view (0.5 m steps from the drawn point ``a``): the person enters and
        # leaves through the image borders, and is in view soon after setting off
        def outside(sign: float) -> np.ndarray:
            e = a.copy()
            for _ in range(120):
                e = e + sign * 0.5 * direction
                if not np.any(np.linalg.norm(seen - e, axis=1) < 0.3):
                    break
            return e + sign * 0.5 * direction

        p, q = outside(-1.0), outside(+1.0)
    # nobody walks under the cameras: the path stops 1.5 m short of the near edge of the seen ground
    # (a person there is already partly below the bottom border, so they still enter through it)
    y_min = max(1.0, float(seen[:, 1].min()) - 1.5)
    p[1], q[1] = max(p[1], y_min), max(q[1], y_min)
    if draw_kind == "curve":
        bulge = rng.uniform(0.15, 0.4) * np.linalg.norm(q - p) * rng.choice([-1, 1])
        normal = np.array([-direction[1], direction[0]])
        s = np.linspace(0, 1, 40)
        # the bulge is measured from the chord, shifted so that the curve's middle is the drawn point ``a``
        pts = p[None] + s[:, None] * (q - p)[None] + ((4 * s * (1 - s) - 1) * bulge)[:, None] * normal[None]
        pts[:, 1] = np.maximum(pts[:, 1], y_min)
        return tuple((float(x), float(y)) for x, y in pts), through_border
    return ((float(p[0]), float(p[1])), (float(q[0]), float(q[1]))), through_border


def _people(rng: np.random.Generator, common: np.ndarray, seen: np.ndarray, views: list[View], ground: str,
            seconds: float, crowd: bool, gnss: bool, draw: dict) -> tuple[PersonSpec, ...]:
    n = int(rng.integers(30, 51)) if crowd else int(rng.choice([1, 1, 2, 2, 3, 4, 5, 6]))
    kinds = ("across", "radial", "diagonal", "curve", "stop-and-go")
    people = []
    stats = {k: 0 for k in kinds} | {"border": 0, "camouflage": 0, "shortened": 0}
    for i in range(n):
        kind = kinds[int(rng.integers(len(kinds)))]
        for _attempt in range(5):  # a path the walker takes wholly into both views within the clip
            waypoints, border = _path(rng, common, seen, "across" if kind == "stop-and-go" else kind)
            probe = PersonSpec(waypoints_m=waypoints, speed_mps=1.0, mode="once" if border else "shuttle")
            if seen_long_enough(probe, views, seconds):
                break
        length = float(sum(np.linalg.norm(np.subtract(waypoints[j + 1], waypoints[j]))
                           for j in range(len(waypoints) - 1)))
        speed = float(rng.uniform(0.5, 2.0))
        stops = ((float(rng.uniform(0.2, 0.8) * length), float(rng.uniform(1.5, 0.5 * seconds))),) \
            if kind == "stop-and-go" else ()
        camo = rng.random() < 0.25
        near = GROUND_ALBEDO[ground] if camo else None
        bag = ("none", "none", "backpack", "shoulder", "hand")[int(rng.integers(5))]
        look = Look(height_m=float(rng.uniform(1.5, 2.0)), build=float(rng.uniform(0.85, 1.25)),
                    shirt=_colour(rng, near), trousers=_colour(rng, near), skin=_colour(rng), hair=_colour(rng),
                    shoes=_colour(rng), bag=bag, bag_colour=_colour(rng))
        start = float(rng.uniform(0.0, 0.3 * seconds)) if (border or crowd) else 0.0
        person = PersonSpec(waypoints_m=waypoints, speed_mps=speed, mode="once" if border else "shuttle",
                            start_s=start, stops=stops, turn_s=float(rng.uniform(0.6, 1.5)), look=look,
                            phase0=float(rng.uniform(0, 2 * np.pi)), antenna=gnss and i == 0)
        if not seen_long_enough(person, views, seconds):
            # a walker who never comes wholly into both views measures nothing: walk the path from its
            # middle instead (it passes the drawn point of the common view within half the clip)
            wp = np.asarray(waypoints)
            half = np.vstack([(wp[0] + wp[1]) / 2, wp[1:]]) if len(wp) == 2 else wp[len(wp) // 2:]
            person = replace(person, waypoints_m=tuple((float(x), float(y)) for x, y in half), start_s=0.0)
            stats["shortened"] += 1
        people.append(person)
        stats[kind] += 1
        stats["border"] += int(border)
        stats["camouflage"] += int(camo)
        draw.setdefault("person_height_m", []).append(look.height_m)
        draw.setdefault("person_build", []).append(look.build)
        draw.setdefault("person_speed_mps", []).append(speed)
        draw.setdefault("person_bag", []).append(bag)
        draw.setdefault("person_path", []).append(kind)
    draw["n_people"] = n
    draw.update({f"paths_{k}": v for k, v in stats.items()})
    return tuple(people)


def _targets(rng: np.random.Generator, common: np.ndarray, cams: tuple[CameraSpec, ...]) -> tuple[TargetSpec, ...]:
    """8–16 ground plates spread over the common view (≥ 4 control, ≥ 3 check) sized to stay ≥ ~14 px in
    the image at their range: side ≈ 14 px · range / f / sin(depression) (a plate seen at a grazing angle is
    foreshortened by the sine of the depression angle)."""
    n = int(rng.integers(8, 17))
    # farthest-point sampling over the common region spreads the plates (a well-conditioned resection)
    idx = [int(rng.integers(len(common)))]
    d = np.linalg.norm(common - common[idx[0]], axis=1)
    for _ in range(n - 1):
        idx.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(common - common[idx[-1]], axis=1))
    mid = np.mean([c.centre_site_m for c in cams], axis=0)
    f = min(c.f_px for c in cams)
    roles = ["control"] * n
    for j in rng.permutation(n)[: max(3, n // 3)]:
        roles[int(j)] = "check"
    out = []
    for k, j in enumerate(idx):
        x, y = (float(v) for v in common[j])
        rng_m = math.hypot(math.hypot(x - mid[0], y - mid[1]), mid[2])
        dep = max(math.sin(math.atan2(mid[2], math.hypot(x - mid[0], y - mid[1]))), 0.2)
        half = float(np.clip(0.5 * 14.0 * rng_m / f / dep, 0.12, 0.8))
        a = math.radians(rng.uniform(-30, 30))
        out.append(TargetSpec(f"T{k + 1:02d}", (x, y, 0.0), (math.cos(a), math.sin(a), 0.0),
                              (-math.sin(a), math.cos(a), 0.0), half, roles[k]))
    return tuple(out)


def _world(rng: np.random.Generator, common: np.ndarray, cams: tuple[CameraSpec, ...], night: bool, draw: dict
           ) -> tuple[WorldSpec, list[tuple[float, float]]]:
    """Ground, walls, crates, posts and parked cars; returns the world and the post positions."""
    grounds = ("paving", "asphalt", "gravel", "grass", "photo")
    ground = grounds[int(rng.integers(len(grounds)))]
    walls = ("brick", "plaster", "concrete", "wood", "metal", "photo")
    wall = walls[int(rng.integers(len(walls)))]
    photo = None
    if "photo" in (ground, wall):
        # relative to the real-data folder (photogrammetry.scene.textures.photo_path): the same on every machine
        photo = f"meva_2018-03_scene/frames/{MEVA_FRAMES[int(rng.integers(6))]}"
    lo, hi = common.min(axis=0), common.max(axis=0)
    far = float(hi[1] + rng.uniform(3.0, 10.0))
    width = float(max(abs(lo[0]), abs(hi[0])) + rng.uniform(4.0, 12.0))
    # the courtyard's side walls stand beyond every camera (cameras are mounted inside the site)
    width = max(width, *(abs(c.centre_site_m[0]) + 1.0 for c in cams))
    wall_h = float(rng.uniform(2.5, 8.0))
    colour = _colour(rng)
    boxes = [BoxSpec((-width, far, 0.0), (width, far + 0.4, wall_h), wall, colour)]
    if rng.random() < 0.5:
        side = float(rng.choice([-1, 1]))
        x = side * width
        boxes.append(BoxSpec((min(x, x + side * 0.4), 2.0, 0.0), (max(x, x + side * 0.4), far + 0.4, wall_h),
                             wall, colour))
    posts: list[tuple[float, float]] = []
    poles = []
    n_posts = int(rng.integers(0, 5))
    for _ in range(n_posts):
        x, y = common[int(rng.integers(len(common)))] + rng.normal(0, 1.0, 2)
        poles.append(PoleSpec((float(x), float(max(y, 1.5))), float(rng.uniform(0.04, 0.15)),
                              float(rng.uniform(1.0, 5.0))))
        posts.append((float(x), float(y)))
    n_cars = int(rng.integers(0, 3))
    for _ in range(n_cars):
        x, y = common[int(rng.integers(len(common)))] + rng.normal(0, 2.0, 2)
        y = max(float(y), 3.0)
        along_x = rng.random() < 0.6
        L, W = rng.uniform(3.8, 4.8), rng.uniform(1.7, 1.9)
        dx, dy = (L / 2, W / 2) if along_x else (W / 2, L / 2)
        paint = _colour(rng)
        boxes.append(BoxSpec((x - dx, y - dy, 0.15), (x + dx, y + dy, 0.95), "metal", paint))
        boxes.append(BoxSpec((x - 0.7 * dx, y - 0.9 * dy, 0.95), (x + 0.7 * dx, y + 0.9 * dy, 1.45), "glass", paint))
    n_crates = int(rng.integers(0, 4))
    for _ in range(n_crates):
        x, y = common[int(rng.integers(len(common)))] + rng.normal(0, 2.5, 2)
        s = rng.uniform(0.4, 1.0)
        boxes.append(BoxSpec((float(x), float(max(y, 2.0)), 0.0), (float(x + s), float(max(y, 2.0) + s),
                                                                   float(rng.uniform(0.4, 1.1))),
                             ("wood", "concrete")[int(rng.integers(2))]))
    clear = unobstructed(common, cams, boxes, poles)
    targets = _targets(rng, clear if len(clear) >= 20 else common, cams)
    draw.update(ground=ground, wall=wall, n_posts=n_posts, n_cars=n_cars, n_crates=n_crates, n_targets=len(targets),
                photo=photo is not None)
    world = WorldSpec(ground=ground, photo=photo, photo_m_per_px=float(rng.uniform(0.005, 0.02)),
                      ground_tint=float(rng.uniform(0.7, 1.3)) if not night else 1.0, boxes=tuple(boxes),
                      poles=tuple(poles), targets=targets)
    return world, posts


def _light(rng: np.random.Generator, common: np.ndarray, kind: str, draw: dict) -> LightSpec:
    """Light of condition ``kind``: daylight (sun anywhere above 15°), overcast, dusk (sun 1–10° up, warm
    and dim) or night (1–3 street lamps on posts or flood lights, a faint sky)."""
    if kind not in ("day", "overcast", "dusk", "night"):
        raise InputError(f"unknown light condition {kind!r}")
    az = float(rng.uniform(0, 360))
    clouds: tuple[CloudShadowSpec, ...] = ()
    lamps: tuple[LampSpec, ...] = ()
    drift = float(rng.uniform(0.02, 0.08)) if rng.random() < 0.3 else 0.0
    if kind == "day":
        el, sun, amb, tint = rng.uniform(15, 70), rng.uniform(0.6, 0.9), rng.uniform(0.25, 0.4), (1.0, 1.0, 1.0)
        if rng.random() < 0.35:
            y = float(np.median(common[:, 1]))
            clouds = tuple(CloudShadowSpec(y_m=y + rng.normal(0, 3), x0_m=float(rng.uniform(-25, -10)),
                                           speed_mps=float(rng.uniform(0.8, 3.0)), radius_m=float(rng.uniform(2, 6)),
                                           strength=float(rng.uniform(0.4, 0.85)))
                           for _ in range(int(rng.integers(1, 3))))
    elif kind == "overcast":
        el, sun, amb, tint = rng.uniform(20, 60), rng.uniform(0.0, 0.1), rng.uniform(0.5, 0.7), (0.95, 0.97, 1.0)
    elif kind == "dusk":
        el, sun, amb, tint = rng.uniform(1, 10), rng.uniform(0.2, 0.45), rng.uniform(0.08, 0.16), (1.0, 0.8, 0.6)
    else:
        el, sun, amb, tint = -10.0, 0.0, float(rng.uniform(0.01, 0.04)), (0.7, 0.8, 1.0)
        n = int(rng.integers(1, 4))
        picks = []
        for _ in range(n):
            x, y = common[int(rng.integers(len(common)))] + rng.normal(0, 2.0, 2)
            flood = rng.random() < 0.35
            hgt = rng.uniform(6, 10) if flood else rng.uniform(4, 6.5)
            picks.append(LampSpec((float(x), float(y), float(hgt)), float(rng.uniform(8.0, 30.0) * hgt**2 / 25),
                                  (1.0, float(rng.uniform(0.7, 0.95)), float(rng.uniform(0.45, 0.8))),
                                  float(rng.uniform(35, 60)) if flood else 90.0))
        lamps = tuple(picks)
        drift = 0.0
    draw.update(light=kind, sun_azimuth_deg=az, sun_elevation_deg=float(el), n_lamps=len(lamps), n_clouds=len(clouds),
                drift=drift)
    return LightSpec(sun_azimuth_deg=az, sun_elevation_deg=float(el), sun=float(sun), ambient=float(amb),
                     tint=tuple(float(v) for v in tint), lamps=lamps, clouds=clouds, drift=drift)


def _distractors(rng: np.random.Generator, common: np.ndarray, seconds: float, draw: dict
                 ) -> tuple[DistractorSpec, ...]:
    out = []
    kinds = ("flag", "bush", "vehicle", "bird")
    n = int(rng.integers(0, 4))
    for _ in range(n):
        k = kinds[int(rng.integers(4))]
        x, y = (float(v) for v in common[int(rng.integers(len(common)))] + rng.normal(0, 2.0, 2))
        y = max(y, 2.0)
        if k in ("flag", "bush"):
            out.append(DistractorSpec(k, xy_m=(x, y), size=float(rng.uniform(0.7, 1.3)), colour=_colour(rng)))
        elif k == "vehicle":
            lo, hi = common.min(axis=0), common.max(axis=0)
            yy = float(rng.uniform(lo[1], hi[1]) + 3.0)
            ends = ((float(lo[0] - 15), yy), (float(hi[0] + 15), yy))
            out.append(DistractorSpec(k, path_m=ends if rng.random() < 0.5 else ends[::-1],
                                      speed_mps=float(rng.uniform(2.0, 8.0)),
                                      start_s=float(rng.uniform(0, seconds / 2)), colour=_colour(rng)))
        else:
            # a bird crosses the view at least 3 m beyond the cameras' base and never at their height
            y = max(y, 3.0 + float(rng.uniform(0, 4)))
            a = (x - 15.0, y + abs(rng.normal(0, 2))), (x + 15.0, y + abs(rng.normal(0, 2)))
            path = tuple((float(p), float(q)) for p, q in (a if rng.random() < 0.5 else a[::-1]))
            out.append(DistractorSpec(k, path_m=path, speed_mps=float(rng.uniform(5.0, 12.0)),
                                      height_m=float(rng.uniform(2.5, 8.0)), start_s=float(rng.uniform(0, seconds / 2)),
                                      colour=_colour(rng)))
        draw[f"n_{k}"] = draw.get(f"n_{k}", 0) + 1
    return tuple(out)


def _occlude(rng: np.random.Generator, people: tuple[PersonSpec, ...], cams: tuple[CameraSpec, ...],
             world: WorldSpec, draw: dict) -> WorldSpec:
    """With probability 0.4 put a post between a camera and a point of the first walker's path (40–75 % of
    the way), so that someone walks behind an occluder in that view."""
    if rng.random() >= 0.4 or not people:
        draw["occluder_in_front"] = False
        return world
    wp = np.asarray(people[0].waypoints_m)
    p = wp[int(rng.integers(len(wp)))] if len(wp) > 2 else wp[0] + rng.uniform(0.3, 0.7) * (wp[1] - wp[0])
    cam = cams[int(rng.integers(len(cams)))]
    c = np.asarray(cam.centre_site_m[:2])
    s = rng.uniform(0.4, 0.75)
    xy = c + s * (p - c)
    pole = PoleSpec((float(xy[0]), float(max(xy[1], 1.0))), float(rng.uniform(0.05, 0.2)), float(rng.uniform(2.5, 6)))
    draw["occluder_in_front"] = True
    return replace(world, poles=world.poles + (pole,))


def _video(rng: np.random.Generator, draw: dict) -> VideoSpec:
    fps = FPS_CHOICES[int(rng.integers(len(FPS_CHOICES)))]
    seconds = float(np.clip(MAX_FRAMES / fps, 5.0, 12.0))
    codec = ("mjpg", "h264")[int(rng.integers(2))]
    quality = int(rng.integers(55, 96)) if codec == "mjpg" else int(rng.integers(16, 31))
    draw.update(fps=fps, seconds=seconds, codec=codec, quality=quality)
    return VideoSpec(fps=fps, seconds=seconds, codec=codec, quality=quality)


def draw_scene(rng: np.random.Generator, seed: int, name: str, kind: str = "standard", paper: bool = False,
               light_kind: str = "day", n_cameras: int = 2) -> SceneSpec:
    """One member of ``kind`` with ``n_cameras`` cameras (of the paper's class if ``paper``, under
    ``light_kind``): every other factor drawn from ``rng`` (see the module docstring). Rigs whose cameras
    share less than ``MIN_COMMON_M2`` of ground where a whole person is seen by all are redrawn (a stereo
    rig is installed to overlap); the number of redraws is recorded."""
    if n_cameras not in N_CAMERAS:
        raise InputError(f"ensemble member {name}: {n_cameras!r} cameras; choose {', '.join(map(str, N_CAMERAS))}")
    crowd = kind == "crowd"
    paper = paper and not crowd
    redraws = 0
    for redraws in range(200):  # noqa: B007 (the count is recorded)
        draw: dict = {"kind": kind, "paper_class": paper}
        cams = pair_cameras(rng, paper, crowd, draw)
        if n_cameras > 2:
            cams += extra_cameras(rng, cams, paper, n_cameras - 2, draw)
        common, seen = common_region(cams)
        if paper:
            mid = np.array([0.0, 0.0])
            common = common[np.linalg.norm(common - mid, axis=1) <= 10.0]
        if len(common) * 0.0625 >= MIN_COMMON_M2:
            break
    else:
        raise InputError(f"ensemble member {name}: no rig with a common view in 200 draws (seed {seed})")
    draw["rig_redraws"] = redraws
    if n_cameras > 2:
        cams = free_clocks(rng, cams, draw)
        draw["n_cameras"] = n_cameras
    video = _video(rng, draw)
    if n_cameras > 2:
        video = replace(video, timestamps=False)
    light = _light(rng, common, light_kind, draw)
    world, _ = _world(rng, common, cams, light.lamps != (), draw)
    gnss_on = bool(rng.random() < 0.8)
    people = _people(rng, common, seen, [view_of(c) for c in cams], world.ground, video.seconds, crowd, gnss_on, draw)
    world = _occlude(rng, people, cams, world, draw)
    if light.lamps:
        world = replace(world, poles=world.poles + tuple(PoleSpec((lp.position_m[0], lp.position_m[1] + 0.3), 0.08,
                                                                  lp.position_m[2]) for lp in light.lamps))
    distractors = _distractors(rng, common, video.seconds, draw)
    gnss = GnssSpec(enabled=gnss_on, offset_s=float(rng.uniform(-2.0, 2.0)),
                    rate_hz=float(rng.choice([1.0, 5.0, 10.0])),
                    sigma_h_m=float(rng.uniform(0.008, 0.02)), sigma_v_m=float(rng.uniform(0.012, 0.03)))
    draw.update(gnss=gnss_on, gnss_rate_hz=gnss.rate_hz, common_area_m2=len(common) * 0.0625)
    origin = (float(rng.uniform(36.5, 40.5)), float(rng.uniform(21.0, 25.5)), float(rng.uniform(30.0, 900.0)))
    heading = float(rng.uniform(0.0, 360.0))
    description = (f"ensemble member {name}: {draw['n_people']} people, {light_kind}, "
                   f"{draw['width_px']}x{draw['height_px']} at {video.fps:g} fps, base {draw['base_m']:.1f} m, "
                   f"height {draw['camera_height_m']:.1f} m"
                   + (f", {n_cameras} cameras on free-running clocks" if n_cameras > 2 else ""))
    return SceneSpec(name=name, description=description, seed=int(seed), cameras=cams, people=people, world=world,
                     heading_deg=heading, origin_deg_m=origin, distractors=distractors, light=light, video=video,
                     gnss=gnss, supersample=2, extra={"draw": _plain(draw)})


def _plain(draw: dict) -> dict:
    """The draw with numpy scalars turned into Python numbers (JSON-ready)."""
    def conv(v):
        if isinstance(v, list):
            return [conv(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v
    return {k: conv(v) for k, v in draw.items()}


def paper_class(spec: SceneSpec) -> bool:
    """Whether the member drew the paper's class (base ≥ 2 m, ≥ 1024×768, people within 10 m)."""
    return bool(spec.extra.get("draw", {}).get("paper_class", False))


def reduced(spec: SceneSpec, max_width_px: int, max_seconds: float, supersample: int = 1) -> SceneSpec:
    """A cheaper twin of a member for smoke runs: the same rig, people, world and light, the image scaled
    to at most ``max_width_px`` wide (focal length and principal point scale with it, so every ray is the
    same), the clip cut to ``max_seconds`` and ``supersample`` rays per pixel side. Its name says so."""
    w = spec.cameras[0].size_px[0]
    s = min(1.0, max_width_px / w)
    cams = []
    for c in spec.cameras:
        W, H = (int(round(v * s)) for v in c.size_px)
        cx, cy = ((p + 0.5) * s - 0.5 for p in c.principal_px)
        cams.append(replace(c, size_px=(W, H), f_px=c.f_px * s, principal_px=(cx, cy)))
    video = replace(spec.video, seconds=min(spec.video.seconds, float(max_seconds)))
    W, H = cams[0].size_px
    return replace(spec, name=f"{spec.name}-reduced", cameras=tuple(cams), video=video, supersample=int(supersample),
                   description=f"{spec.description} (reduced to {W}x{H}, {video.seconds:g} s, supersample "
                   f"{int(supersample)})")
