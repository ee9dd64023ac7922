"""Render a preset into a folder holding exactly what a user would have, plus the truth.

Layout (relative to the folder): ``project.toml``, ``board.txt``, ``calib/left/*.png``,
``calib/right/*.png``, ``calib/stereo/{left,right}_NN.png``, ``video/{left,right}.avi``,
``video/timestamps.csv``, ``gcp/gcp_{wgs84,egsa87,enu}.csv``, ``gcp/gcp_pixels.csv``, ``rtk/rtk.nmea``,
``truth/*`` (see ``photogrammetry.scene.truth``) and ``scene.json`` (what was rendered, with which options).
The folder is built under a temporary name beside ``out_dir`` and renamed into place when complete.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.scene import calib_views, geo, gnss, world
from photogrammetry.scene.body import Capsules
from photogrammetry.scene.presets import Preset, get_preset
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import (
    NOMINAL_SIZE_PX,
    PAPER_LEFT,
    PAPER_RIGHT,
    PIXEL_PITCH_MM,
    T_site_world,
    camera_from_paper,
    rig_poses_site,
)
from photogrammetry.scene.truth import MASK_COLUMNS, TRAJECTORY_COLUMNS, cameras_json, write_csv
from photogrammetry.scene.video import CameraRenderer, SensorNoise, encode

SCENE_VERSION = 2
CODECS = {"mjpg": ("MJPG", ".avi"), "ffv1": ("FFV1", ".avi")}
CAMERAS = ("left", "right")
N_SINGLE_VIEWS = 24
N_STEREO_PAIRS = 12
MARK_SIGMA_PX = 0.2
CALIB_NOISE_DN = 1.0
RTK_SIGMA_H_M, RTK_SIGMA_V_M = 0.01, 0.015
RTK_RATE_HZ = 10.0
GCP_SIGMA_XY_M, GCP_SIGMA_Z_M = 0.005, 0.008
VIDEO_START_UTC = datetime(2014, 6, 12, 10, 0, 0, tzinfo=UTC)
BOARD = calib_views.BoardSpec(13, 9, 0.05)


@dataclass(frozen=True)
class SceneFolder:
    """A rendered scene folder and what produced it (paths are absolute); usable wherever a path is."""

    root: Path
    preset: str
    seed: int

    def __fspath__(self) -> str:
        return str(self.root)

    @property
    def project_toml(self) -> Path:
        return self.root / "project.toml"

    @property
    def truth_dir(self) -> Path:
        return self.root / "truth"

    def video(self, camera: str) -> Path:
        return self.root / "video" / f"{camera}.avi"

    @property
    def timestamps(self) -> Path:
        return self.root / "video" / "timestamps.csv"


def scene_cameras(preset: str, size: tuple[int, int] | None = None
                  ) -> tuple[CameraModel, CameraModel, np.ndarray, np.ndarray]:
    """True (left, right, T_cam_world_left, T_cam_world_right) of a preset's rig (world = local ENU)."""
    p = get_preset(preset)
    size = size or (1024, 768)
    left, right = camera_from_paper("left", PAPER_LEFT, size), camera_from_paper("right", PAPER_RIGHT, size)
    Tl, Tr = rig_poses_site(p.rig)
    Tsw = T_site_world(p.rig.heading_deg)
    return left, right, Tl @ Tsw, Tr @ Tsw


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(stream)])


def render_scene(preset: str, seed: int, seconds: float, out_dir: Path | str, supersample: int = 2,
                 codec: str = "mjpg", size: tuple[int, int] | None = None,
                 progress: Callable[[str], None] | None = None) -> SceneFolder:
    """Render ``preset`` for ``seconds`` with ``seed`` into ``out_dir`` (replaced if it is a scene folder).

    ``supersample`` K: K x K rays per pixel; ``codec``: ``mjpg`` or ``ffv1`` (lossless); ``size``: (W, H)
    with the 4:3 aspect (intrinsics scale with it). Raises InputError on bad options or a foreign folder.
    """
    p = get_preset(preset)
    if not (0 < float(seconds) <= 600):
        raise InputError(f"seconds must be in (0, 600], got {seconds!r}")
    if codec not in CODECS:
        raise InputError(f"codec {codec!r}: choose one of {', '.join(CODECS)}")
    if int(supersample) != supersample or not 1 <= supersample <= 8:
        raise InputError(f"supersample must be an integer in 1..8, got {supersample!r}")
    scene_cameras(p.name, size)  # validates the size
    out = Path(out_dir).resolve()
    if out.exists() and any(out.iterdir()) and not (out / "scene.json").is_file():
        raise InputError(f"{out}: exists and is not a scene folder; choose a new or empty folder")
    say = progress or (lambda _msg: None)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        _render_into(tmp, p, int(seed), float(seconds), int(supersample), codec, size, say)
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SceneFolder(out, p.name, int(seed))


def _render_into(root: Path, p: Preset, seed: int, seconds: float, k: int, codec: str,
                 size: tuple[int, int] | None, say: Callable[[str], None]) -> None:
    started = time.perf_counter()
    cams = dict(zip(CAMERAS, scene_cameras(p.name, size)[:2]))
    T_site = dict(zip(CAMERAS, rig_poses_site(p.rig)))
    Tsw = T_site_world(p.rig.heading_deg)
    T_world_site = np.linalg.inv(Tsw)
    T_world = {c: T_site[c] @ Tsw for c in CAMERAS}
    scene = world.courtyard(seed)
    light = Lighting()
    for sub in ("calib/left", "calib/right", "calib/stereo", "video", "gcp", "rtk", "truth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    say("casting the static scene")
    with ThreadPoolExecutor(max_workers=2) as pool:
        renderers = dict(zip(CAMERAS, pool.map(lambda c: CameraRenderer(cams[c], T_site[c], k, scene, light),
                                               CAMERAS)))
        say("calibration views")
        board_poses = _write_calibration(root, cams, renderers, T_site, T_world_site, seed, pool)
        (root / "board.txt").write_text(BOARD.spec + "\n", encoding="utf-8")
        say("video")
        n_frames = max(1, int(round(seconds * p.fps)))
        walkers = [w.build(i + 1, seconds) for i, w in enumerate(p.walkers)]
        fourcc, ext = CODECS[codec]
        writers = {}
        for c in CAMERAS:
            w = cv2.VideoWriter(str(root / "video" / f"{c}{ext}"), cv2.VideoWriter_fourcc(*fourcc), p.fps,
                                cams[c].size)
            if not w.isOpened():
                raise InputError(f"codec {codec!r} ({fourcc}) is not available in this OpenCV build; "
                                 "use --codec mjpg")
            writers[c] = w
        jobs = [pool.submit(_render_video, c, p, seed, renderers[c], writers[c], walkers, n_frames, T_world_site,
                            say if c == CAMERAS[0] else None) for c in CAMERAS]
        results = [j.result() for j in jobs]
    traj_rows, mask_rows, crops = [], [], {}
    order = {c: i for i, c in enumerate(CAMERAS)}
    for traj, masks, crop in results:
        traj_rows += traj
        mask_rows += masks
        crops.update(crop)
    traj_rows.sort(key=lambda r: (r[0], order[r[1]], r[3]))
    mask_rows.sort(key=lambda r: (r[0], order[r[1]], r[3]))
    ts_rows = [(f, f / p.fps, f / p.fps + p.right_offset_s) for f in range(n_frames)]
    write_csv(root / "video" / "timestamps.csv", ("frame", "t_left", "t_right"), ts_rows,
              (f"start_utc: {VIDEO_START_UTC.isoformat().replace('+00:00', 'Z')} (video clock, seconds)",))

    say("control points, marks, RTK log, truth")
    origin = geo.GeoOrigin()
    marks = _write_control(root, scene, cams, T_site, T_world_site, origin, seed)
    _write_rtk(root, p, walkers[0], T_world_site, origin, seed, seconds)
    extra = {
        "geo_origin": asdict(origin),
        "geo_definition": origin.pipeline,
        "fps": p.fps,
        "clock": {"right_offset_s": p.right_offset_s, "gnss_offset_s": p.gnss_offset_s,
                  "video_start_utc": VIDEO_START_UTC.isoformat().replace("+00:00", "Z")},
        "T_world_site": T_world_site.tolist(),
        "mask_definition": ("coverage of a pixel = fraction of its KxK supersample rays whose first hit is the "
                            "object; centroid = coverage-weighted mean (u, v) in distorted px (OpenCV pixel "
                            "centres); bbox = pixels with coverage > 0; visible_fraction = visible coverage / "
                            "coverage with nothing in front (inside the image)"),
        "reference_points": {"centroid": "volume-weighted centroid of the body capsules",
                             "feet": "midpoint of the two ankle joints projected onto the ground (u = 0)",
                             "head_top": "top of the head sphere", "antenna": "antenna phase centre, 3 cm above "
                             "the head top (the RTK log's point)"},
    }
    board_truth = {"board": BOARD.spec, "frames": "T_cam_board for calib/<camera>/*, T_world_board (world = local "
                   "ENU) for the stereo pairs; board frame as photogrammetry.scene.calib_views", "poses": board_poses}
    (root / "truth" / "board_poses.json").write_text(json.dumps(board_truth, indent=1), encoding="utf-8")
    (root / "truth" / "cameras.json").write_text(json.dumps(cameras_json(cams, T_world, extra), indent=1),
                                                 encoding="utf-8")
    write_csv(root / "truth" / "trajectory.csv", TRAJECTORY_COLUMNS, traj_rows)
    write_csv(root / "truth" / "masks.csv", MASK_COLUMNS, mask_rows)
    write_csv(root / "truth" / "targets.csv", ("id", "camera", "u", "v", "visible"), marks)
    np.savez_compressed(root / "truth" / "masks.npz", **crops)
    _write_project(root, p, codec, cams["left"].width_px)
    manifest = {"preset": p.name, "seed": seed, "seconds": seconds, "supersample": k, "codec": codec,
                "size": list(cams["left"].size), "frames": n_frames, "version": SCENE_VERSION,
                "source": source_digest(),
                "render_s": round(time.perf_counter() - started, 2)}
    (root / "scene.json").write_text(json.dumps(manifest, indent=1), encoding="utf-8")


def _render_video(c: str, p: Preset, seed: int, renderer: CameraRenderer, writer, walkers, n_frames: int,
                  T_world_site: np.ndarray, say: Callable[[str], None] | None) -> tuple[list, list, dict]:
    """Render and write every frame of camera ``c``; returns its (trajectory rows, mask rows, mask crops)."""
    noise = SensorNoise(_rng(seed, 10 + CAMERAS.index(c)), renderer.camera.height_px, renderer.camera.width_px,
                        p.noise_dn)
    extras = [o for o in (p.bush(seed), p.flag()) if o is not None]
    varying_light = p.cloud is not None or bool(p.drift)
    R, t0 = T_world_site[:3, :3], T_world_site[:3, 3]
    traj_rows, mask_rows, crops = [], [], {}
    try:
        for f in range(n_frames):
            t = f / p.fps + (p.right_offset_s if c == "right" else 0.0)
            objects: list[Capsules] = []
            for wk in walkers:
                caps, refs = wk.pose(t)
                objects.append(caps)
                traj_rows.append((f, c, t, wk.track_id) + tuple(
                    float(x) for name in ("centroid", "feet", "head_top", "antenna") for x in R @ refs[name] + t0))
            lin, coverage, regions = renderer.render(objects + [o.pose(t) for o in extras])
            if varying_light:
                frame = encode(_lighting_effects(p, renderer, lin, t), noise.field())
            else:
                frame = noise.frame(renderer, lin, regions)
            writer.write(np.ascontiguousarray(frame[..., ::-1]))
            for wk, cov in zip(walkers, coverage[:len(walkers)]):
                x, y, bw, bh = cov.bbox()
                u, v = cov.centroid()
                vf = cov.visible_fraction
                mask_rows.append((f, c, t, wk.track_id, x, y, bw, bh, u, v, cov.area_px, vf, int(cov.clipped),
                                  int(cov.area_px > 0 and vf < 0.999)))
                if cov.area_px > 0:
                    key = f"{c}_{f}_{wk.track_id}"
                    crops[key] = np.round(cov.mask * 255).astype(np.uint8)
                    crops[key + "_xy"] = np.array([cov.x0, cov.y0])
            if say is not None and f % 50 == 0:
                say(f"frame {f}/{n_frames}")
    finally:
        writer.release()
    return traj_rows, mask_rows, crops


def _lighting_effects(p: Preset, r: CameraRenderer, lin: np.ndarray, t: float) -> np.ndarray:
    """Apply the preset's illumination drift and passing cloud shadow to a linear frame."""
    if p.cloud is not None:
        dark = p.cloud.darkness(r.ground_xy, t)
        lin = lin * (1.0 - dark * (1.0 - r.static_fac))[..., None]
    g = p.gain(t)
    return lin * g if g != 1.0 else lin


def _write_calibration(root: Path, cams, renderers, T_site, T_world_site, seed: int,
                       pool: ThreadPoolExecutor) -> dict[str, list]:
    """Write the single-camera views and the stereo pairs; returns the true board poses by file name
    (``T_cam_board`` for single views, ``T_world_board`` for stereo pairs; 4x4 lists)."""
    H, W = cams["left"].height_px, cams["left"].width_px
    poses: dict[str, list] = {}

    def single(c: str) -> dict[str, list]:
        rng = _rng(seed, 20 + CAMERAS.index(c))
        noise = SensorNoise(rng, H, W, CALIB_NOISE_DN)
        grid = renderers[c].grid
        background = calib_views.backdrop(grid, seed)
        out = {}
        for i, T in enumerate(calib_views.single_camera_poses(cams[c], BOARD, N_SINGLE_VIEWS, rng)):
            lin = calib_views.render_board_view(grid, T, BOARD, background)
            name = f"calib/{c}/{c}_{i:02d}.png"
            _imwrite(root / name, encode(lin[..., None], noise.field()[..., :1])[..., 0])
            out[name] = T.tolist()
        return out

    for got in pool.map(single, CAMERAS):
        poses.update(got)
    rng = _rng(seed, 2)
    stereo = calib_views.stereo_poses((cams["left"], cams["right"]), (T_site["left"], T_site["right"]), BOARD,
                                      N_STEREO_PAIRS, rng)

    def pairs(c: str) -> None:
        r = renderers[c]
        noise = SensorNoise(_rng(seed, 30 + CAMERAS.index(c)), H, W, CALIB_NOISE_DN)
        for i, T in enumerate(stereo):
            lin = calib_views.composite_board(r.grid, r.t_static, r.rgb_static, r.static_linear, T_site[c] @ T, BOARD)
            _imwrite(root / "calib" / "stereo" / f"{c}_{i:02d}.png", encode(lin, noise.field()))

    list(pool.map(pairs, CAMERAS))
    for i, T in enumerate(stereo):
        poses[f"calib/stereo/*_{i:02d}.png"] = (T_world_site @ T).tolist()
    return poses


def _imwrite(path: Path, img: np.ndarray) -> None:
    """Write an 8-bit grey (H, W) or RGB (H, W, 3) image as PNG."""
    data = img if img.ndim == 2 else img[..., ::-1]
    if not cv2.imwrite(str(path), np.ascontiguousarray(data), [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise OSError(f"could not write {path}")


def target_pixels(scene: world.StaticWorld, camera: CameraModel,
                  T_cam_site: np.ndarray) -> list[tuple[str, float, float, bool]]:
    """(id, u, v, visible) of each target centre: exact projection; visible = inside the image (3 px margin),
    facing the camera and not hidden by a static object."""
    out = []
    centre = -T_cam_site[:3, :3].T @ T_cam_site[:3, 3]
    for tg in scene.targets:
        c = np.asarray(tg.centre)
        pc = T_cam_site[:3, :3] @ c + T_cam_site[:3, 3]
        u, v = camera.project(pc[None, :])[0]
        inside = 3 <= u <= camera.width_px - 4 and 3 <= v <= camera.height_px - 4 and pc[2] > 0
        facing = float(tg.normal @ (centre - c)) > 0
        dist = float(np.linalg.norm(c - centre))
        t_hit, _, _ = world.intersect_static(scene, centre, ((c - centre) / dist)[None, :])
        unhidden = abs(float(t_hit[0]) - dist) < 1e-3
        out.append((tg.id, float(u), float(v), bool(inside and facing and unhidden)))
    return out


def _write_control(root: Path, scene, cams, T_site, T_world_site, origin, seed: int) -> list[tuple]:
    rng = _rng(seed, 3)
    ids = [t.id for t in scene.targets]
    site = np.array([t.centre for t in scene.targets])
    enu = site @ T_world_site[:3, :3].T + T_world_site[:3, 3]
    lonlath = geo.wgs84_from_enu(origin, enu)
    grid = geo.grid_from_wgs84(lonlath)
    roles = [t.role for t in scene.targets]
    tail = (GCP_SIGMA_XY_M, GCP_SIGMA_Z_M)
    write_csv(root / "gcp" / "gcp_wgs84.csv", ("id", "lat", "lon", "h", "sigma_xy", "sigma_z", "role"),
              [(i, f"{q[1]:.11f}", f"{q[0]:.11f}", f"{q[2]:.5f}", *tail, r) for i, q, r in zip(ids, lonlath, roles)],
              ("crs: EPSG:4979 (WGS84 latitude, longitude in degrees, ellipsoidal height in metres)",))
    write_csv(root / "gcp" / "gcp_egsa87.csv", ("id", "e", "n", "h", "sigma_xy", "sigma_z", "role"),
              [(i, f"{q[0]:.5f}", f"{q[1]:.5f}", f"{q[2]:.5f}", *tail, r) for i, q, r in zip(ids, grid, roles)],
              ("crs: EPSG:2100 (GGRS87 / Greek Grid, 3D: h is the ellipsoidal height on GRS80/GGRS87)",))
    write_csv(root / "gcp" / "gcp_enu.csv", ("id", "e", "n", "u", "sigma_xy", "sigma_z", "role"),
              [(i, f"{q[0]:.5f}", f"{q[1]:.5f}", f"{q[2]:.5f}", *tail, r) for i, q, r in zip(ids, enu, roles)],
              (f"crs: local-enu, origin WGS84 lat {origin.lat_deg} lon {origin.lon_deg} h_ell {origin.h_ell_m}",))
    truth_rows, mark_rows = [], []
    for c in CAMERAS:
        for tid, u, v, visible in target_pixels(scene, cams[c], T_site[c]):
            truth_rows.append((tid, c, u, v, int(visible)))
            if visible:
                du, dv = rng.normal(0.0, MARK_SIGMA_PX, 2)
                mark_rows.append((tid, c, f"{u + du:.3f}", f"{v + dv:.3f}", -1, MARK_SIGMA_PX))
    write_csv(root / "gcp" / "gcp_pixels.csv", ("id", "camera", "u", "v", "frame", "sigma_px"), mark_rows)
    return truth_rows


def _write_rtk(root: Path, p: Preset, walker, T_world_site, origin, seed: int, seconds: float) -> None:
    rng = _rng(seed, 4)
    n = int(np.floor((seconds + p.gnss_offset_s) * RTK_RATE_HZ)) + 1
    epochs = gnss.utc_epochs(VIDEO_START_UTC, RTK_RATE_HZ, n)
    t_video = np.arange(n) / RTK_RATE_HZ - p.gnss_offset_s
    ant = np.array([walker.pose(t)[1]["antenna"] for t in t_video])
    enu = ant @ T_world_site[:3, :3].T + T_world_site[:3, 3]
    vel = np.gradient(enu[:, :2], 1.0 / RTK_RATE_HZ, axis=0) if n > 1 else np.zeros((n, 2))
    noisy = enu + rng.normal(0.0, 1.0, (n, 3)) * [RTK_SIGMA_H_M, RTK_SIGMA_H_M, RTK_SIGMA_V_M]
    lonlath = geo.wgs84_from_enu(origin, noisy)
    speed = np.linalg.norm(vel, axis=1)
    course = np.degrees(np.arctan2(vel[:, 0], vel[:, 1]))
    lines = gnss.nmea_lines(epochs, lonlath, speed, course)
    (root / "rtk" / "rtk.nmea").write_text("\r\n".join(lines) + "\r\n", encoding="ascii")


def _write_project(root: Path, p: Preset, codec: str, width_px: int) -> None:
    ext = CODECS[codec][1]
    pitch_mm = PIXEL_PITCH_MM * NOMINAL_SIZE_PX[0] / width_px  # the sensor keeps its size
    text = f"""# stereotrack project for the rendered demo scene {p.name!r}: {p.description}
[project]
name = "{p.name}"
output = "out"

[board]
spec = "{BOARD.spec}"

[cameras.left]
video = "video/left{ext}"
calibration = "calib/left/*.png"
pixel_pitch_mm = {pitch_mm!r}

[cameras.right]
video = "video/right{ext}"
calibration = "calib/right/*.png"
pixel_pitch_mm = {pitch_mm!r}

[stereo]
pairs_left = "calib/stereo/left_*.png"
pairs_right = "calib/stereo/right_*.png"
timestamps = "video/timestamps.csv"

[control]
points = "gcp/gcp_wgs84.csv"
crs = "EPSG:4979"
marks = "gcp/gcp_pixels.csv"

[gnss]
log = "rtk/rtk.nmea"

[output]
crs = "EPSG:2100"
"""
    (root / "project.toml").write_text(text, encoding="utf-8")


def source_digest() -> str:
    """Short hash of the scene package's source: part of the cache key, so a changed renderer re-renders."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:10]


def default_cache_dir() -> Path:
    """``$STEREOTRACK_CACHE/scenes`` if set, else ``~/.cache/stereotrack/scenes``."""
    base = os.environ.get("STEREOTRACK_CACHE")
    return (Path(base) if base else Path.home() / ".cache" / "stereotrack") / "scenes"


def cached_render(preset: str, seed: int, seconds: float, supersample: int = 2, codec: str = "mjpg",
                  size: tuple[int, int] | None = None, cache_dir: Path | str | None = None,
                  progress: Callable[[str], None] | None = None) -> SceneFolder:
    """``render_scene`` into a cache folder keyed by every option and the renderer's source digest; reuses
    a complete earlier render (one with ``scene.json``)."""
    w, h = size or (1024, 768)
    key = (f"{preset}-seed{seed}-{float(seconds):g}s-{w}x{h}-ss{supersample}-{codec}-v{SCENE_VERSION}-"
           f"{source_digest()}")
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    folder = root / key
    manifest = folder / "scene.json"
    if manifest.is_file():
        return SceneFolder(folder.resolve(), preset, int(seed))
    return render_scene(preset, seed, seconds, folder, supersample, codec, size, progress)
