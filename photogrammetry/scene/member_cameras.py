"""The cameras of an ensemble member: the stereo pair, further cameras around its common view, their clocks.

Ranges and the principle of each draw are in ``photogrammetry.scene.ensemble``'s module docstring. Site
frame as ``photogrammetry.scene.spec`` (x along the base, y forward, z up, metres); angles in degrees.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from photogrammetry.scene.spec import CameraSpec
from photogrammetry.scene.visibility import common_region, person_visible, view_of

SIZES = ((640, 480), (800, 600), (1024, 768), (1280, 720), (1280, 960), (1920, 1080))
MAX_FRAMES = 150
"""Frames per camera at most: the clip is ``min(12 s, MAX_FRAMES / fps)`` long, at least 5 s, so that a
member renders and runs in about a minute on 2 cores whatever its frame rate."""
N_CAMERAS = (2, 3, 4)
EXTRA_NAMES = ("third", "fourth")
CLOCK_OFFSET_MAX_S = 0.08
CLOCK_DRIFT_MAX_PPM = 30.0
"""Free-running clocks of members with more than two cameras: offset and drift drawn uniformly within ±."""
MIN_EXTRA_SHARE = 0.5
"""A further camera sees at least this share of the pair's common ground (else it is redrawn)."""


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _distortion(rng: np.random.Generator, corner_r: float) -> tuple[float, float, float, float]:
    """OpenCV (k1, k2, p1, p2) of a realistic surveillance lens: barrel or mild pincushion radial terms and
    decentring below 1e-3, halved until the radial mapping r -> r (1 + k1 r² + k2 r⁴) stays monotonic with
    slope ≥ 0.3 out to the image corner (``corner_r``, normalised): a real lens never folds the image."""
    k1, k2 = rng.uniform(-0.35, 0.08), rng.uniform(-0.05, 0.15)
    p1, p2 = rng.normal(0.0, 4e-4, 2)
    r = np.linspace(0.0, corner_r, 200)
    for _ in range(8):
        if np.all(1 + 3 * k1 * r**2 + 5 * k2 * r**4 >= 0.3):
            break
        k1, k2 = k1 / 2, k2 / 2
    return float(k1), float(k2), float(p1), float(p2)


def pair_cameras(rng: np.random.Generator, paper: bool, crowd: bool, draw: dict) -> tuple[CameraSpec, ...]:
    """Both cameras of the rig (ranges in ``photogrammetry.scene.ensemble``)."""
    if crowd:
        size = SIZES[3]
        height = rng.uniform(6.0, 15.0)
        base = _log_uniform(rng, 2.0, 8.0)
    else:
        sizes = SIZES[2:] if paper else SIZES
        size = sizes[int(rng.integers(len(sizes)))]
        height = rng.uniform(3.0, 15.0) if not paper else rng.uniform(3.0, 9.0)
        base = _log_uniform(rng, 2.0, 8.0) if paper else _log_uniform(rng, 1.0, 8.0)
    conv = rng.uniform(0.0, 45.0)
    hfov = rng.uniform(40.0, 85.0)
    w, h = size
    f_px = (w / 2) / math.tan(math.radians(hfov / 2))
    r_aim = rng.uniform(5.0, 9.5) if paper else rng.uniform(max(4.0, 0.5 * height), max(12.0, 2.2 * height))
    pitch = math.degrees(math.atan2(height - 1.0, r_aim))
    corner_r = math.hypot(w / 2, h / 2) / f_px
    cams = []
    for name, side in (("left", -1.0), ("right", +1.0)):
        dist = _distortion(rng, corner_r)
        pp = (w / 2 - 0.5 + rng.normal(0, 0.01 * w), h / 2 - 0.5 + rng.normal(0, 0.01 * h))
        roll, dpitch, dyaw = rng.normal(0.0, 1.5), rng.normal(0.0, 1.0), rng.normal(0.0, 1.0)
        drops = ()
        if rng.random() < 0.3:
            rate = rng.uniform(0.005, 0.03)
            drops = tuple(int(k) for k in np.flatnonzero(rng.random(MAX_FRAMES * 2) < rate) if k > 0)
        cams.append(CameraSpec(
            name=name, size_px=size, f_px=float(f_px), principal_px=(float(pp[0]), float(pp[1])), dist=dist,
            centre_site_m=(side * base / 2, 0.0, float(height)), yaw_deg=float(-side * conv / 2 + dyaw),
            pitch_deg=float(pitch + dpitch), roll_deg=float(roll), noise_dn=float(rng.uniform(0.8, 4.0)),
            clock_offset_s=0.0 if name == "left" else float(rng.uniform(-0.05, 0.05)), dropped_slots=drops,
            pixel_pitch_mm=float(rng.uniform(0.0014, 0.006))))
        draw[f"{name}_roll_deg"], draw[f"{name}_pitch_error_deg"], draw[f"{name}_yaw_error_deg"] = roll, dpitch, dyaw
        draw[f"{name}_k1"], draw[f"{name}_k2"], draw[f"{name}_p1"], draw[f"{name}_p2"] = dist
        draw[f"{name}_dropped"] = len(drops)
    draw.update(width_px=w, height_px=h, camera_height_m=height, base_m=base, convergence_deg=conv, hfov_deg=hfov,
                f_px=f_px, aim_range_m=r_aim, noise_dn=cams[0].noise_dn)
    return tuple(cams)


def extra_cameras(rng: np.random.Generator, pair: tuple[CameraSpec, ...], paper: bool, n: int, draw: dict
                   ) -> tuple[CameraSpec, ...]:
    """``n`` cameras beyond the pair (see ``photogrammetry.scene.ensemble``): around the middle ``m`` of the pair's
    common view, at ``U(0.7, 1.3)`` times the pair's horizontal distance from it, turned 25–90° from the
    pair's direction (the k-th on alternate sides), at the pair's height range, aimed at a point of the view
    1 m above the ground with the pair's mounting errors, the pair's image size and field-of-view range.
    Each is redrawn (up to 100 times) until it sees ``MIN_EXTRA_SHARE`` of the pair's common ground."""
    common, _ = common_region(pair)
    if len(common) == 0:
        return ()
    m = common.mean(axis=0)
    rig = np.mean([c.centre_site_m[:2] for c in pair], axis=0)
    d0 = float(np.linalg.norm(rig - m))
    back = math.atan2(rig[1] - m[1], rig[0] - m[0])
    w, h = pair[0].size_px
    first_side = float(rng.choice([-1.0, 1.0]))
    out = []
    for k in range(n):
        name = EXTRA_NAMES[k]
        side = first_side * (-1.0) ** k
        for _try in range(100):
            height = rng.uniform(3.0, 9.0) if paper else rng.uniform(3.0, 15.0)
            turn = side * math.radians(rng.uniform(25.0, 90.0))
            dist = d0 * rng.uniform(0.7, 1.3)
            xy = m + dist * np.array([math.cos(back + turn), math.sin(back + turn)])
            aim = m + rng.normal(0.0, 0.1 * d0, 2)
            hfov = rng.uniform(40.0, 85.0)
            f_px = (w / 2) / math.tan(math.radians(hfov / 2))
            roll, dpitch, dyaw = rng.normal(0.0, 1.5), rng.normal(0.0, 1.0), rng.normal(0.0, 1.0)
            dx, dy = aim - xy
            pp = (float(w / 2 - 0.5 + rng.normal(0, 0.01 * w)), float(h / 2 - 0.5 + rng.normal(0, 0.01 * h)))
            cam = CameraSpec(
                name=name, size_px=(w, h), f_px=float(f_px), principal_px=pp,
                dist=_distortion(rng, math.hypot(w / 2, h / 2) / f_px),
                centre_site_m=(float(xy[0]), float(xy[1]), float(height)),
                yaw_deg=float(math.degrees(math.atan2(dx, dy)) + dyaw),
                pitch_deg=float(math.degrees(math.atan2(height - 1.0, math.hypot(dx, dy))) + dpitch),
                roll_deg=float(roll), noise_dn=float(rng.uniform(0.8, 4.0)),
                pixel_pitch_mm=float(rng.uniform(0.0014, 0.006)))
            share = float(person_visible([view_of(cam)], common).mean())
            if share >= MIN_EXTRA_SHARE:
                break
        out.append(cam)
        draw.update({f"{name}_height_m": height, f"{name}_turn_deg": math.degrees(turn), f"{name}_hfov_deg": hfov,
                     f"{name}_distance_ratio": dist / d0, f"{name}_common_share": share, f"{name}_roll_deg": roll,
                     f"{name}_k1": cam.dist[0], f"{name}_k2": cam.dist[1]})
    return tuple(out)


def free_clocks(rng: np.random.Generator, cams: tuple[CameraSpec, ...], draw: dict) -> tuple[CameraSpec, ...]:
    """Every camera but the first (the video clock) on its own clock: offset within ±``CLOCK_OFFSET_MAX_S``,
    drift within ±``CLOCK_DRIFT_MAX_PPM``; no dropped slots (see ``photogrammetry.scene.ensemble``)."""
    out = [replace(cams[0], clock_offset_s=0.0, clock_drift_ppm=0.0, dropped_slots=())]
    for c in cams[1:]:
        offset = float(rng.uniform(-CLOCK_OFFSET_MAX_S, CLOCK_OFFSET_MAX_S))
        drift = float(rng.uniform(-CLOCK_DRIFT_MAX_PPM, CLOCK_DRIFT_MAX_PPM))
        out.append(replace(c, clock_offset_s=offset, clock_drift_ppm=drift, dropped_slots=()))
        draw[f"{c.name}_clock_offset_s"], draw[f"{c.name}_clock_drift_ppm"] = offset, drift
    for c in cams:
        draw[f"{c.name}_dropped"] = 0
    return tuple(out)
