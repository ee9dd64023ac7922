"""The frame loop of one camera: pose every mover at the frame's capture time, render, encode, record truth.

Times are the camera's own capture times (s, video clock; ``photogrammetry.scene.cameras.frame_times``);
truth positions go out in the world frame (local ENU, m), mask statistics in the camera's distorted pixels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from photogrammetry.scene import lighting
from photogrammetry.scene.encoding import open_video
from photogrammetry.scene.spec import SceneSpec
from photogrammetry.scene.truth import REFERENCE_POINTS
from photogrammetry.scene.video import CameraRenderer, SensorNoise, encode

PROGRESS_EVERY = 50


@dataclass(frozen=True)
class CameraTake:
    """What one camera recorded: its video file, truth rows (``truth.TRAJECTORY_COLUMNS`` and
    ``truth.MASK_COLUMNS``) and mask crops (``{camera}_{frame}_{track_id}`` + ``_xy`` offsets)."""

    path: Path
    trajectory: list[tuple]
    masks: list[tuple]
    crops: dict[str, np.ndarray]


def render_camera(stem: Path, spec: SceneSpec, renderer: CameraRenderer, rng: np.random.Generator,
                  times: np.ndarray, walkers: list, movers: list, T_world_site: np.ndarray,
                  say: Callable[[str], None] | None = None) -> CameraTake:
    """Render and encode every frame of ``renderer``'s camera at capture ``times`` (s) into ``stem`` + the
    codec's extension; people are ``walkers`` (their truth rows, track ids from the walkers), ``movers``
    the distractors (``.pose(t) -> Capsules``). Sensor noise σ from the camera's spec."""
    cam = renderer.camera
    c = cam.name
    noise = SensorNoise(rng, cam.height_px, cam.width_px, spec.camera(c).noise_dn)
    varying = lighting.varies(spec.light)
    R, t0 = T_world_site[:3, :3], T_world_site[:3, 3]
    traj, masks, crops = [], [], {}
    path, sink = open_video(stem, spec.video, cam.size)
    try:
        for f, t in enumerate(float(v) for v in times):
            objects = []
            for wk in walkers:
                caps, refs = wk.pose(t)
                objects.append(caps)
                traj.append((f, c, t, wk.track_id) + tuple(
                    float(x) for name in REFERENCE_POINTS for x in R @ refs[name] + t0))
            lin, coverage, regions = renderer.render(objects + [m.pose(t) for m in movers])
            if varying:
                frame = encode(lighting.apply_light_variation(spec.light, renderer, lin, t), noise.field())
            else:
                frame = noise.frame(renderer, lin, regions)
            sink.write(frame)
            for wk, cov in zip(walkers, coverage[:len(walkers)]):
                x, y, bw, bh = cov.bbox()
                u, v = cov.centroid()
                vf = cov.visible_fraction
                masks.append((f, c, t, wk.track_id, x, y, bw, bh, u, v, cov.area_px, vf, int(cov.clipped),
                              int(cov.area_px > 0 and vf < 0.999)))
                if cov.area_px > 0:
                    key = f"{c}_{f}_{wk.track_id}"
                    crops[key] = np.round(cov.mask * 255).astype(np.uint8)
                    crops[key + "_xy"] = np.array([cov.x0, cov.y0])
            if say is not None and f % PROGRESS_EVERY == 0:
                say(f"frame {f}/{len(times)}")
    finally:
        sink.close()
    return CameraTake(path, traj, masks, crops)
