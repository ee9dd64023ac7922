"""Demo scene truth against independent computations: forward-projected silhouettes, visibility along
the whole track, determinism, and cv2.calibrateCamera on the rendered chessboard views (slow)."""

from __future__ import annotations

import filecmp
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.scene import get_preset, load_truth, preset_spec, render_scene, render_spec, scene_cameras
from photogrammetry.scene.body import Capsules, walker_from_spec
from photogrammetry.scene.cameras import T_cam_site, paper_rig
from photogrammetry.scene.lighting import lighting_from_spec
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import PAPER_LEFT, PAPER_RIGHT, RigGeometry, camera_from_paper, rig_poses_site
from photogrammetry.scene.truth import read_csv
from photogrammetry.scene.video import CameraRenderer
from photogrammetry.scene.world import build_world, courtyard

SIZE = (320, 240)


def _fib_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


def projected_coverage(camera, T_cam_site: np.ndarray, caps: Capsules, scale: int = 32) -> tuple[float, float, float]:
    """(centroid u, centroid v, area px) of the union of the capsules' forward projections (each capsule's
    projected outline = convex hull of projected surface samples), rasterised at 1/scale px."""
    sphere = _fib_sphere(600)
    hulls = []
    for a, b, r in zip(caps.a, caps.b, caps.r):
        pts = np.concatenate([a + r * sphere, b + r * sphere] + [a + s * (b - a) + r * sphere for s in (0.25, 0.5,
                                                                                                    0.75)])
        pc = pts @ T_cam_site[:3, :3].T + T_cam_site[:3, 3]
        uv = camera.project(pc)
        hulls.append(cv2.convexHull(((uv + 0.5) * scale - 0.5).astype(np.float32)))
    allpts = np.concatenate([h.reshape(-1, 2) for h in hulls])
    x0, y0 = np.floor(allpts.min(axis=0)).astype(int) - 2
    x1, y1 = np.ceil(allpts.max(axis=0)).astype(int) + 2
    canvas = np.zeros((y1 - y0, x1 - x0), np.uint8)
    for h in hulls:
        pts = np.round((h.reshape(-1, 2) - [x0, y0]) * 16).astype(np.int32)
        cv2.fillConvexPoly(canvas, pts, 1, lineType=cv2.LINE_8, shift=4)
    vv, uu = np.nonzero(canvas)
    u = (uu + x0 + 0.5) / scale - 0.5
    v = (vv + y0 + 0.5) / scale - 0.5
    return float(u.mean()), float(v.mean()), float(uu.size) / scale**2


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("scene_truth") / "track1"
    render_scene("paper-track1", 5, 3.0, out, supersample=3, size=SIZE)
    return out


def _check_masks_against_projection(folder: Path, spec, min_rows: int) -> None:
    """Every wholly visible, unclipped truth mask of person 1: centroid within 0.15 px of the forward
    projection of the body at that row's time (no bias above 0.04 px), area within 1.5 %."""
    truth = load_truth(folder)
    walker = walker_from_spec(spec.people[0], 1, spec.video.seconds)
    T_site = {c.name: T_cam_site(c) for c in spec.cameras}
    m = truth.masks
    rows = np.nonzero((m["visible_fraction"] > 0.999) & (m["clipped"] == 0) & (m["track_id"] == 1))[0]
    assert rows.size >= min_rows
    diffs = []
    for i in rows:
        cam = str(m["camera"][i])
        caps, _ = walker.pose(float(m["t_s"][i]))
        u, v, area = projected_coverage(truth.cameras[cam], T_site[cam], caps)
        diffs.append((m["centroid_u"][i] - u, m["centroid_v"][i] - v, m["area_px"][i] / area - 1))
        x0, y0, crop = truth.mask_crop(cam, int(m["frame"][i]))
        assert crop.sum() == pytest.approx(m["area_px"][i], rel=0.01)
        assert x0 == m["bbox_x"][i] or crop[:, 0].max() == 0
    d = np.array(diffs)
    assert np.abs(d[:, :2]).max() < 0.15  # px: supersampling quantisation of a ~60 px tall person
    assert np.abs(d[:, :2].mean(axis=0)).max() < 0.04  # no bias
    assert np.abs(d[:, 2]).max() < 0.015


def test_mask_centroids_match_forward_projection(folder: Path) -> None:
    _check_masks_against_projection(folder, preset_spec("paper-track1", 5, 3.0, 3, size=SIZE), 6)


def rolled_wide_spec(seconds: float = 1.0):
    """A person crossing the middle of a 16:9 rig's view (320 x 180) at 7 m, with mounting roll, clock
    offsets and dropped slots, H.264."""
    left, right = paper_rig(RigGeometry(), (320, 180))
    left = replace(left, roll_deg=4.0, clock_offset_s=0.013, dropped_slots=(3, 4))
    right = replace(right, roll_deg=-3.0, clock_offset_s=0.031, dropped_slots=(7,))
    base = preset_spec("paper-track2", 4, seconds, supersample=3, codec="h264")
    person = replace(base.people[0], waypoints_m=((-1.0, 7.0), (1.5, 7.4)))
    return replace(base, cameras=(left, right), people=(person,), video=replace(base.video, quality=18))


@pytest.fixture(scope="module")
def rolled(tmp_path_factory):
    spec = rolled_wide_spec()
    return render_spec(spec, tmp_path_factory.mktemp("rolled") / "scene"), spec


def test_rolled_wide_camera_masks_match_forward_projection(rolled) -> None:
    folder, spec = rolled
    assert load_truth(folder).cameras["left"].size == (320, 180)
    _check_masks_against_projection(folder.root, spec, 8)


def test_dropped_slots_and_clock_offsets_in_timestamps_and_truth(rolled) -> None:
    """Each video has round(seconds * fps) frames; frame f of a camera is its f-th kept slot, at
    slot / fps + offset, in timestamps.csv and in every truth row; the pipeline's timestamp rules hold."""
    folder, spec = rolled
    fps = spec.video.fps
    ts = read_csv(folder.root / "video/timestamps.csv")
    assert ts["frame"].tolist() == list(range(10))
    expected = {"left": [0, 1, 2, 5, 6, 7, 8, 9, 10, 11], "right": [0, 1, 2, 3, 4, 5, 6, 8, 9, 10]}
    offsets = {"left": 0.013, "right": 0.031}
    truth = load_truth(folder)
    assert truth.clock_offsets_s == offsets
    for cam, slots in expected.items():
        t = ts[f"t_{cam}"]
        np.testing.assert_allclose(t, np.array(slots) / fps + offsets[cam], atol=1e-6)
        assert np.all(np.diff(t) > 0) and abs(np.median(np.diff(t)) * fps - 1) < 0.2
        for table in (truth.trajectory, truth.masks):
            sel = table["camera"] == cam
            np.testing.assert_allclose(table["t_s"][sel], t[table["frame"][sel]], atol=1e-6)


def test_h264_video_reads_back_through_opencv(rolled) -> None:
    folder, spec = rolled
    for cam in ("left", "right"):
        path = folder.video(cam)
        assert path.suffix == ".mp4" and path.is_file()
        cap = cv2.VideoCapture(str(path))
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(spec.video.fps)
        frames = []
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            frames.append(frame)
        assert len(frames) == 10 and frames[0].shape == (180, 320, 3)


def test_project_file_loads_and_the_folder_moves(rolled, tmp_path: Path) -> None:
    """The project file loads through load_config with every path relative to the folder: a moved copy
    still loads and points into the copy; pixel pitch comes from the camera spec."""
    import shutil

    from photogrammetry.config import load_config

    folder, spec = rolled
    moved = tmp_path / "moved"
    shutil.copytree(folder.root, moved)
    config = load_config(moved / "project.toml")
    assert config.cameras["left"].video == moved / "video/left.mp4"
    assert config.cameras["right"].pixel_pitch_mm == pytest.approx(spec.cameras[1].pixel_pitch_mm)
    assert config.stereo.timestamps == moved / "video/timestamps.csv"
    assert config.gnss.log == moved / "rtk/rtk.nmea" and config.control.points.parent == moved / "gcp"
    assert str(folder.root) not in (moved / "project.toml").read_text()


def test_roll_turns_the_image_about_the_optical_axis() -> None:
    """A point right of the axis moves up in the image of a camera rolled clockwise as seen from behind it
    (the scene turns counter-clockwise in the image)."""
    left, _ = paper_rig(RigGeometry(), (320, 180))
    level, rolled_ = T_cam_site(left), T_cam_site(replace(left, roll_deg=10.0))
    np.testing.assert_allclose(level[2, :3], rolled_[2, :3], atol=1e-12)  # same optical axis
    p = -level[:3, :3].T @ level[:3, 3] + 10.0 * level[2, :3] + 2.0 * level[0, :3]  # 2 m right of the axis
    pl, pr = (T[:3, :3] @ p + T[:3, 3] for T in (level, rolled_))
    assert pl[1] == pytest.approx(0.0, abs=1e-9) and pr[1] == pytest.approx(-2.0 * np.sin(np.radians(10.0)))


def test_video_frames_show_the_person_where_the_truth_says(folder: Path) -> None:
    truth = load_truth(folder)
    m = truth.masks
    left_rows = np.nonzero(m["camera"] == "left")[0]
    row = left_rows[np.argmax(m["area_px"][left_rows])]
    cap = cv2.VideoCapture(str(folder / "video/left.avi"))
    for _ in range(int(m["frame"][row]) + 1):
        ok, frame = cap.read()
    assert ok
    # the static background seen by the same renderer without the person
    spec = preset_spec("paper-track1", 5, 3.0, 3, size=SIZE)
    left, _, _, _ = scene_cameras("paper-track1", SIZE)
    r = CameraRenderer(left, T_cam_site(spec.cameras[0]), 3, build_world(spec.world, 5), lighting_from_spec(spec.light))
    background = np.clip(255.0 * r.static_linear ** (1 / 2.2) + 0.5, 0, 255).astype(np.uint8)[..., ::-1]
    diff = np.abs(frame.astype(int) - background.astype(int)).max(axis=2) > 40
    x, y, w, h = (int(m[k][row]) for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h"))
    inside = diff[y:y + h, x:x + w].sum()
    assert inside > 0.5 * m["area_px"][row]
    vv, uu = np.nonzero(diff[y:y + h, x:x + w])
    assert uu.mean() + x == pytest.approx(m["centroid_u"][row], abs=3.0)


@pytest.mark.parametrize("preset,y", [("paper-track1", 10.0), ("paper-track2", 6.0)])
def test_person_visible_in_both_views_across_the_common_field(preset: str, y: float) -> None:
    """Along a full 9 m pass: wherever the walker's centroid projects into both images the rendered person
    is visible in both; the common part of the pass is at least 4 m (6 m range) / 5.5 m (10 m)."""
    size = (256, 192)
    p = get_preset(preset)
    walker = walker_from_spec(preset_spec(preset, 0, 8.0).people[0], 1, 8.0)
    cams = {"left": camera_from_paper("left", PAPER_LEFT, size), "right": camera_from_paper("right", PAPER_RIGHT,
                                                                                            size)}
    T = dict(zip(("left", "right"), rig_poses_site(p.rig)))
    renderers = {c: CameraRenderer(cams[c], T[c], 1, courtyard(0), Lighting()) for c in cams}
    common_x, both_visible = [], []
    for t in np.arange(0.0, 7.5, 0.4):
        caps, refs = walker.pose(t)
        inside = []
        for c in cams:
            pc = T[c][:3, :3] @ refs["centroid"] + T[c][:3, 3]
            u, v = cams[c].project(pc[None])[0]
            inside.append(0 <= u < size[0] and 0 <= v < size[1])
        if all(inside):
            common_x.append(refs["centroid"][0])
            both_visible.append(all(renderers[c].render([caps])[1][0].area_px > 20 for c in cams))
    assert all(both_visible)
    assert max(common_x) - min(common_x) > (5.5 if y > 8 else 4.0)


@pytest.mark.parametrize("codec", ["mjpg", "h264"])
def test_renders_are_byte_identical_for_a_seed(tmp_path: Path, codec: str) -> None:
    """Every file of two renders of the same spec is byte-identical (scene.json included); another seed
    gives another video."""
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 7), (b, 7), (c, 8)):
        render_scene("two-people", seed, 1.0, out, supersample=1, codec=codec, size=SIZE)
    files = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    assert files == sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file()) and len(files) > 40
    match, mismatch, errors = filecmp.cmpfiles(a, b, files, shallow=False)
    assert not mismatch and not errors
    ext = ".mp4" if codec == "h264" else ".avi"
    assert not filecmp.cmp(a / f"video/left{ext}", c / f"video/left{ext}", shallow=False)
    assert read_csv(a / "truth/masks.csv")["track_id"].max() == 2


@pytest.mark.slow
def test_calibrate_camera_recovers_true_intrinsics(tmp_path: Path) -> None:
    """Full-size render: cv2.calibrateCamera on each camera's views (fx, fy within 0.3 %, cx, cy within
    1 px, RMS < 0.3 px); the stereo pairs are detected in both images."""
    folder = render_scene("paper-track1", 0, 0.1, tmp_path / "full", supersample=2).root
    truth = load_truth(folder)
    cols, rows = (int(v) for v in (folder / "board.txt").read_text().split(":")[1].split("x"))
    square = float((folder / "board.txt").read_text().split(":")[2].strip()[:-2]) / 1000
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE

    def corners(path: Path):
        g = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(g, (cols, rows), flags=flags)
        return cv2.cornerSubPix(g, c, (5, 5), (-1, -1), crit) if ok else None

    for cam in ("left", "right"):
        found = [c for c in (corners(p) for p in sorted((folder / "calib" / cam).glob("*.png"))) if c is not None]
        assert len(found) >= 15
        rms, K, dist, _, _ = cv2.calibrateCamera([obj] * len(found), found, truth.cameras[cam].size, None, None)
        true = truth.cameras[cam]
        assert rms < 0.3
        assert K[0, 0] == pytest.approx(true.fx, rel=0.003) and K[1, 1] == pytest.approx(true.fy, rel=0.003)
        assert abs(K[0, 2] - true.cx) < 1.0 and abs(K[1, 2] - true.cy) < 1.0
    pairs = 0
    for left in sorted((folder / "calib/stereo").glob("left_*.png")):
        right = left.with_name(left.name.replace("left_", "right_"))
        pairs += corners(left) is not None and corners(right) is not None
    assert pairs >= 8
