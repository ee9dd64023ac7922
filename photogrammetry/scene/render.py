"""Render a ``SceneSpec`` into a folder holding exactly what a user would have, plus the truth.

Layout (relative to the folder): ``project.toml``, ``board.txt``, ``calib/<camera>/*.png``,
``calib/stereo/<camera>_NN.png`` (the first two cameras, the stereo pair), ``video/<camera>.avi|.mp4``,
``video/timestamps.csv`` (``truth/timestamps.csv`` when the recorder stamps no frames: ``VideoSpec.timestamps``),
``gcp/gcp_{wgs84,egsa87,enu}.csv``, ``gcp/gcp_pixels.csv``, ``rtk/rtk.nmea`` (when someone carries the
antenna), ``truth/*`` (see ``photogrammetry.scene.truth``) and ``scene.json`` (the spec and what it gave).
Every file is a function of the spec and the renderer's source: two renders are byte-identical. The folder
is built under a temporary name beside ``out_dir`` and renamed into place when complete.

Clock: frame f of camera c shows capture slot ``capture_slots(c)[f]`` at
``(slot / fps) * (1 + clock_drift_ppm * 1e-6) + clock_offset_s`` (``cameras.frame_times``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.errors import InputError
from photogrammetry.scene import cameras as cams
from photogrammetry.scene import control, distractors, files, gnss, lighting, project
from photogrammetry.scene.body import walker_from_spec
from photogrammetry.scene.calib_rig import plan_board
from photogrammetry.scene.calibration import scene_rng, write_calibration
from photogrammetry.scene.encoding import EXTENSIONS, check_video
from photogrammetry.scene.frames import render_camera
from photogrammetry.scene.spec import SceneSpec
from photogrammetry.scene.truth import MASK_COLUMNS, TRAJECTORY_COLUMNS
from photogrammetry.scene.video import CameraRenderer
from photogrammetry.scene.world import build_world

SCENE_VERSION = 3
N_STEREO_PAIRS = 12
VIDEO_START_UTC = datetime(2014, 6, 12, 10, 0, 0, tzinfo=UTC)
MASK_DEFINITION = ("coverage of a pixel = fraction of its KxK supersample rays whose first hit is the object; "
                   "centroid = coverage-weighted mean (u, v) in distorted px (OpenCV pixel centres); bbox = pixels "
                   "with coverage > 0; visible_fraction = visible coverage / coverage with nothing in front (inside "
                   "the image)")
REFERENCE_POINTS = {"centroid": "volume-weighted centroid of the body capsules",
                    "feet": "midpoint of the two ankle joints projected onto the ground (u = 0)",
                    "head_top": "top of the head sphere",
                    "antenna": "antenna phase centre, 3 cm above the head top (the RTK log's point)"}


@dataclass(frozen=True)
class SceneFolder:
    """A rendered scene folder and what produced it (paths are absolute); usable wherever a path is.

    Attributes: root; preset: the spec's name; seed; ext: the videos' file extension."""

    root: Path
    preset: str
    seed: int
    ext: str = ".avi"

    def __fspath__(self) -> str:
        return str(self.root)

    @property
    def project_toml(self) -> Path:
        return self.root / "project.toml"

    @property
    def truth_dir(self) -> Path:
        return self.root / "truth"

    def video(self, camera: str) -> Path:
        return self.root / "video" / f"{camera}{self.ext}"

    @property
    def timestamps(self) -> Path:
        return self.root / "video" / "timestamps.csv"

    @staticmethod
    def of(root: Path, spec: SceneSpec) -> SceneFolder:
        """The SceneFolder of ``spec`` rendered at ``root``."""
        return SceneFolder(Path(root), spec.name, int(spec.seed), EXTENSIONS[spec.video.codec])


def n_frames(spec: SceneSpec) -> int:
    """Frames per video: ``round(seconds * fps)``, at least 1."""
    return max(1, int(round(spec.video.seconds * spec.video.fps)))


def check_spec(spec: SceneSpec) -> None:
    """Raise InputError unless ``spec`` can be rendered: ≥ 1 camera, distinct names, a valid video,
    seconds in (0, 600], supersample 1..8, at most one antenna, valid camera models."""
    names = [c.name for c in spec.cameras]
    if not names or len(set(names)) != len(names):
        raise InputError(f"scene {spec.name!r}: needs one or more cameras with distinct names, got {names}")
    check_video(spec.video)
    if not (0 < float(spec.video.seconds) <= 600):
        raise InputError(f"seconds must be in (0, 600], got {spec.video.seconds!r}")
    if int(spec.supersample) != spec.supersample or not 1 <= spec.supersample <= 8:
        raise InputError(f"supersample must be an integer in 1..8, got {spec.supersample!r}")
    if sum(p.antenna for p in spec.people) > 1:
        raise InputError(f"scene {spec.name!r}: at most one person may carry the GNSS antenna")
    for c in spec.cameras:
        cams.camera_model(c)


def render_spec(spec: SceneSpec, out_dir: Path | str, progress: Callable[[str], None] | None = None) -> SceneFolder:
    """Render ``spec`` into ``out_dir`` (replaced if it is a scene folder; see the module docstring).

    Raises InputError on a spec that cannot be rendered or a foreign, non-empty ``out_dir``.
    """
    check_spec(spec)
    out = Path(out_dir).resolve()
    if out.exists() and any(out.iterdir()) and not (out / "scene.json").is_file():
        raise InputError(f"{out}: exists and is not a scene folder; choose a new or empty folder")
    say = progress or (lambda _msg: None)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        _render_into(tmp, spec, say)
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SceneFolder.of(out, spec)


def stereo_pair(spec: SceneSpec) -> tuple[str, ...]:
    """Names of the cameras that see the stereo calibration pairs: the first two (the installed stereo rig;
    further cameras are oriented from the control points), none for a single camera."""
    return tuple(c.name for c in spec.cameras[:2]) if len(spec.cameras) >= 2 else ()


def _render_into(root: Path, spec: SceneSpec, say: Callable[[str], None]) -> None:
    names = [c.name for c in spec.cameras]
    models = {c.name: cams.camera_model(c) for c in spec.cameras}
    T_site = {c.name: cams.T_cam_site(c) for c in spec.cameras}
    T_world_site = cams.T_world_site(spec)
    n = n_frames(spec)
    times = {c.name: cams.frame_times(c, spec.video.fps, n) for c in spec.cameras}
    t_end = max(float(spec.video.seconds), *(float(t[-1]) for t in times.values()))
    scene = build_world(spec.world, spec.seed)
    light = lighting.lighting_from_spec(spec.light)
    pair = stereo_pair(spec)
    for sub in [f"calib/{c}" for c in names] + (["calib/stereo"] if pair else []) + ["video", "gcp", "truth"]:
        (root / sub).mkdir(parents=True, exist_ok=True)
    say("casting the static scene")
    with ThreadPoolExecutor(max_workers=2) as pool:
        renderers = dict(zip(names, pool.map(
            lambda c: CameraRenderer(models[c], T_site[c], spec.supersample, scene, light), names)))
        board_cams = pair or names
        board, stereo = plan_board(tuple(models[c] for c in board_cams), tuple(T_site[c] for c in board_cams),
                                   N_STEREO_PAIRS if pair else 0, scene_rng(spec.seed, 2), scene)
        say("calibration views")
        board_poses = write_calibration(root, renderers, board, stereo, pair, spec.seed, T_world_site, pool)
        say("video")
        walkers = [walker_from_spec(p, i + 1, t_end) for i, p in enumerate(spec.people)]
        movers = distractors.build_distractors(spec.distractors, spec.seed)
        jobs = [pool.submit(render_camera, root / "video" / c.name, spec, renderers[c.name],
                            scene_rng(spec.seed, 10 + i), times[c.name], walkers, movers, T_world_site,
                            say if i == 0 else None) for i, c in enumerate(spec.cameras)]
        results = [j.result() for j in jobs]
    order = {c: i for i, c in enumerate(names)}
    traj_rows = sorted((r for res in results for r in res.trajectory), key=lambda r: (r[0], order[r[1]], r[3]))
    mask_rows = sorted((r for res in results for r in res.masks), key=lambda r: (r[0], order[r[1]], r[3]))
    files.write_timestamps(root / ("video" if spec.video.timestamps else "truth") / "timestamps.csv", times,
                           VIDEO_START_UTC)

    say("control points, marks, RTK log, truth")
    frame = LocalFrame(*spec.origin_deg_m)
    control.write_gcp_files(root / "gcp", spec.world.targets, T_world_site, frame)
    marks = [(tid, c, u, v, vis) for c in names
             for tid, u, v, vis in control.target_pixels(spec.world.targets, scene, models[c], T_site[c])]
    control.write_marks(root / "gcp" / "gcp_pixels.csv", marks, scene_rng(spec.seed, 3))
    rtk = _write_rtk(root, spec, walkers, T_world_site, frame)
    (root / "board.txt").write_text(board.spec + "\n", encoding="utf-8")
    _write_truth(root, spec, models, T_site, T_world_site, frame, board, board_poses, traj_rows, mask_rows, marks,
                 {k: v for res in results for k, v in res.crops.items()})
    videos = {c: res.path for c, res in zip(names, results)}
    project.write_project(project.scene_project(root, spec, board, videos, rtk, pair, spec.video.timestamps),
                          spec.description)
    files.write_json(root / "scene.json", {
        "spec": spec.to_json(), "preset": spec.name, "seed": int(spec.seed), "seconds": float(spec.video.seconds),
        "supersample": int(spec.supersample), "codec": spec.video.codec, "size": list(spec.cameras[0].size_px),
        "frames": n, "version": SCENE_VERSION, "source": source_digest()})


def _write_rtk(root: Path, spec: SceneSpec, walkers: list, T_world_site: np.ndarray, frame: LocalFrame) -> Path | None:
    """``rtk/rtk.nmea`` of the antenna person (None and no log when nobody carries it or GNSS is off)."""
    carriers = [w for p, w in zip(spec.people, walkers) if p.antenna]
    if not spec.gnss.enabled or not carriers:
        return None
    (root / "rtk").mkdir(exist_ok=True)
    path = root / "rtk" / "rtk.nmea"
    gnss.write_rtk_log(path, lambda t: carriers[0].pose(t)[1]["antenna"], spec.gnss, T_world_site, frame,
                       float(spec.video.seconds), VIDEO_START_UTC, scene_rng(spec.seed, 4))
    return path


def _write_truth(root: Path, spec: SceneSpec, models, T_site, T_world_site, frame: LocalFrame, board, board_poses,
                 traj_rows, mask_rows, marks, crops) -> None:
    """Everything in ``truth/`` (see ``photogrammetry.scene.truth``)."""
    offsets = {c.name: float(c.clock_offset_s) for c in spec.cameras}
    clock: dict = {"offsets_s": offsets}
    if any(c.clock_drift_ppm for c in spec.cameras):
        clock["drifts_ppm"] = {c.name: float(c.clock_drift_ppm) for c in spec.cameras}
    if len(spec.cameras) >= 2:
        first, second = (c.name for c in spec.cameras[:2])
        clock["right_offset_s"] = offsets[second] - offsets[first]
    clock |= {"gnss_offset_s": float(spec.gnss.offset_s), "video_start_utc": files.iso_utc(VIDEO_START_UTC)}
    extra = {
        "geo_origin": frame.to_dict(),
        "fps": float(spec.video.fps),
        "clock": clock,
        "T_world_site": T_world_site.tolist(),
        "mask_definition": MASK_DEFINITION,
        "reference_points": REFERENCE_POINTS,
    }
    T_site_world = np.linalg.inv(T_world_site)
    T_world = {c: T_site[c] @ T_site_world for c in models}
    truth = root / "truth"
    files.write_json(truth / "board_poses.json", {
        "board": board.spec, "frames": "T_cam_board for calib/<camera>/*, T_world_board (world = local ENU) for "
        "the stereo pairs; board frame as photogrammetry.scene.calib_views", "poses": board_poses})
    files.write_json(truth / "cameras.json", files.cameras_json(models, T_world, extra))
    files.write_csv(truth / "trajectory.csv", TRAJECTORY_COLUMNS, traj_rows)
    files.write_csv(truth / "masks.csv", MASK_COLUMNS, mask_rows)
    files.write_csv(truth / "targets.csv", ("id", "camera", "u", "v", "visible"),
                    [(tid, c, u, v, int(vis)) for tid, c, u, v, vis in marks])
    files.write_npz(truth / "masks.npz", crops)


def source_digest() -> str:
    """Short hash of the scene package's source: part of the cache key, so a changed renderer re-renders."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:10]
