"""Demo scene truth against independent computations: forward-projected silhouettes, visibility along
the whole track, determinism, and cv2.calibrateCamera on the rendered chessboard views (slow)."""

from __future__ import annotations

import filecmp
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.scene import get_preset, load_truth, render_scene, scene_cameras
from photogrammetry.scene.body import Capsules
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import PAPER_LEFT, PAPER_RIGHT, camera_from_paper, rig_poses_site
from photogrammetry.scene.truth import read_csv
from photogrammetry.scene.video import CameraRenderer
from photogrammetry.scene.world import courtyard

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


def test_mask_centroids_match_forward_projection(folder: Path) -> None:
    truth = load_truth(folder)
    preset = get_preset("paper-track1")
    walker = preset.walkers[0].build(1, 3.0)
    T_site = dict(zip(("left", "right"), rig_poses_site(preset.rig)))
    m = truth.masks
    rows = np.nonzero((m["visible_fraction"] > 0.999) & (m["clipped"] == 0))[0]
    assert rows.size >= 6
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
    preset = get_preset("paper-track1")
    left, _, _, _ = scene_cameras("paper-track1", SIZE)
    r = CameraRenderer(left, rig_poses_site(preset.rig)[0], 3, courtyard(5), Lighting())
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
    walker = p.walkers[0].build(1, 8.0)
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


def test_renders_are_deterministic_for_a_seed(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 7), (b, 7), (c, 8)):
        render_scene("two-people", seed, 0.3, out, supersample=1, size=(160, 120))
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and p.name != "scene.json")
    assert len(files) > 40
    match, mismatch, errors = filecmp.cmpfiles(a, b, [str(f) for f in files], shallow=False)
    assert not mismatch and not errors
    assert not filecmp.cmp(a / "video/left.avi", c / "video/left.avi", shallow=False)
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
