"""The calibration images of a scene folder: single-camera board views and stereo pairs, with true poses.

``calib/<camera>/<camera>_NN.png``: a hand-held board close to one camera (grey, in front of a textured
wall); ``calib/stereo/<camera>_NN.png``: the board held up in the courtyard where both cameras of the stereo
pair see it (colour, composited into the camera's static scene). Sensor noise σ ``CALIB_NOISE_DN``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.scene import calib_views
from photogrammetry.scene.calib_views import BoardSpec
from photogrammetry.scene.video import CameraRenderer, SensorNoise, encode

N_SINGLE_VIEWS = 24
CALIB_NOISE_DN = 1.0


def scene_rng(seed: int, stream: int) -> np.random.Generator:
    """The generator of one random stream of a scene (streams keep draws independent of each other)."""
    return np.random.default_rng([int(seed), int(stream)])


def write_calibration(root: Path, renderers: dict[str, CameraRenderer], board: BoardSpec, stereo: list[np.ndarray],
                      pair: tuple[str, ...], seed: int, T_world_site: np.ndarray, pool: ThreadPoolExecutor
                      ) -> dict[str, list]:
    """Write every camera's single views and, for the cameras ``pair``, the stereo pairs at board poses
    ``stereo`` (``T_site_board``, see ``calib_rig.plan_board``); returns the true board poses by file name
    (``T_cam_board`` for single views, ``T_world_board`` for stereo pairs, world = local ENU; 4x4 lists)."""
    names = list(renderers)
    poses: dict[str, list] = {}

    def single(i: int) -> dict[str, list]:
        c = names[i]
        r = renderers[c]
        rng = scene_rng(seed, 20 + i)
        noise = SensorNoise(rng, r.camera.height_px, r.camera.width_px, CALIB_NOISE_DN)
        background = calib_views.backdrop(r.grid, seed)
        out = {}
        for k, T in enumerate(calib_views.single_camera_poses(r.camera, board, N_SINGLE_VIEWS, rng)):
            lin = calib_views.render_board_view(r.grid, T, board, background)
            name = f"calib/{c}/{c}_{k:02d}.png"
            imwrite(root / name, encode(lin[..., None], noise.field()[..., :1])[..., 0])
            out[name] = T.tolist()
        return out

    for got in pool.map(single, range(len(names))):
        poses.update(got)

    def pairs(i: int) -> None:
        c = names[i]
        r = renderers[c]
        noise = SensorNoise(scene_rng(seed, 30 + i), r.camera.height_px, r.camera.width_px, CALIB_NOISE_DN)
        for k, T in enumerate(stereo):
            lin = calib_views.composite_board(r.grid, r.t_static, r.rgb_static, r.static_linear, r.T_cam_site @ T,
                                              board)
            imwrite(root / "calib" / "stereo" / f"{c}_{k:02d}.png", encode(lin, noise.field()))

    list(pool.map(pairs, [names.index(c) for c in pair]))
    for k, T in enumerate(stereo):
        poses[f"calib/stereo/*_{k:02d}.png"] = (T_world_site @ T).tolist()
    return poses


def imwrite(path: Path, img: np.ndarray) -> None:
    """Write an 8-bit grey (H, W) or RGB (H, W, 3) image as PNG; raises OSError when OpenCV cannot."""
    data = img if img.ndim == 2 else img[..., ::-1]
    if not cv2.imwrite(str(path), np.ascontiguousarray(data), [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise OSError(f"could not write {path}")
