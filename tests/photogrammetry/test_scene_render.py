"""Demo scene: folder layout, project file, geodesy files, target truth, masks vs projection, determinism."""

from __future__ import annotations

import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest

from georef.crs import make_transform
from photogrammetry.errors import InputError
from photogrammetry.scene import get_preset, load_truth, render_scene, scene_cameras
from photogrammetry.scene.rig import T_site_world, rig_poses_site
from photogrammetry.scene.truth import read_csv

GRID = make_transform("EPSG:4979", "EPSG:2100")

SIZE = (320, 240)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("scene") / "track1"
    render_scene("paper-track1", 3, 1.0, out, supersample=1, size=SIZE)
    return out


def test_layout_and_project_file(folder: Path) -> None:
    for rel in ("board.txt", "video/left.avi", "video/right.avi", "video/timestamps.csv", "gcp/gcp_wgs84.csv",
                "gcp/gcp_egsa87.csv", "gcp/gcp_enu.csv", "gcp/gcp_pixels.csv", "rtk/rtk.nmea",
                "truth/cameras.json", "truth/trajectory.csv", "truth/masks.csv", "truth/targets.csv",
                "truth/masks.npz", "truth/board_poses.json", "scene.json"):
        assert (folder / rel).is_file(), rel
    assert len(list((folder / "calib/left").glob("*.png"))) >= 15
    assert len(list((folder / "calib/right").glob("*.png"))) >= 15
    assert len(list((folder / "calib/stereo").glob("left_*.png"))) >= 8
    assert len(list((folder / "calib/stereo").glob("right_*.png"))) == len(list((folder / "calib/stereo").glob(
        "left_*.png")))
    proj = tomllib.loads((folder / "project.toml").read_text())
    assert set(proj) == {"project", "board", "cameras", "stereo", "control", "gnss", "output"}
    assert proj["board"]["spec"] == (folder / "board.txt").read_text().strip()
    assert proj["control"]["crs"] == "EPSG:4979" and proj["output"]["crs"] == "EPSG:2100"
    for key in ("video", "calibration"):
        assert set(proj["cameras"]) == {"left", "right"} and key in proj["cameras"]["left"]
    assert (folder / proj["cameras"]["left"]["video"]).is_file()
    ts = read_csv(folder / "video/timestamps.csv")
    assert ts["frame"].tolist() == list(range(10))
    np.testing.assert_allclose(ts["t_right"] - ts["t_left"], get_preset("paper-track1").right_offset_s)
    cap = cv2.VideoCapture(str(folder / "video/left.avi"))
    ok, frame = cap.read()
    assert ok and frame.shape == (SIZE[1], SIZE[0], 3)


def test_geodesy_files_agree_to_a_millimetre(folder: Path) -> None:
    truth = load_truth(folder)
    wgs, grid, enu = (read_csv(folder / f"gcp/gcp_{n}.csv") for n in ("wgs84", "egsa87", "enu"))
    assert wgs["id"].tolist() == grid["id"].tolist() == enu["id"].tolist()
    lonlath = np.stack([wgs["lon"], wgs["lat"], wgs["h"]], axis=1)
    enu_xyz = np.stack([enu["e"], enu["n"], enu["u"]], axis=1)
    grid_xyz = np.stack([grid["e"], grid["n"], grid["h"]], axis=1)
    np.testing.assert_allclose(truth.origin.enu_from_geodetic(lonlath), enu_xyz, atol=1e-3)
    np.testing.assert_allclose(GRID.forward(lonlath), grid_xyz, atol=1e-3)
    np.testing.assert_allclose(truth.origin.enu_from_geodetic(GRID.inverse(grid_xyz)), enu_xyz, atol=1e-3)
    assert set(wgs["role"]) == {"control", "check"} and len(wgs["id"]) >= 8
    assert 37.9 < wgs["lat"].mean() < 38.1 and 23.7 < wgs["lon"].mean() < 23.9


def test_true_target_pixels_triangulate_to_control_enu(folder: Path) -> None:
    truth = load_truth(folder)
    enu = read_csv(folder / "gcp/gcp_enu.csv")
    tg = truth.targets
    P, xy = {}, {}
    for cam in ("left", "right"):
        sel = (tg["camera"] == cam) & (tg["visible"] == 1)
        ids = tg["id"][sel]
        uv = np.stack([tg["u"][sel], tg["v"][sel]], axis=1)
        xy[cam] = dict(zip(ids, truth.cameras[cam].normalized_from_pixels(uv)))
        P[cam] = truth.T_cam_world[cam][:3]
    common = sorted(set(xy["left"]) & set(xy["right"]))
    assert len(common) >= 8
    a = np.array([xy["left"][i] for i in common]).T
    b = np.array([xy["right"][i] for i in common]).T
    X = cv2.triangulatePoints(P["left"], P["right"], a, b)
    X = (X[:3] / X[3]).T
    ref = {i: np.array([e, n, u]) for i, e, n, u in zip(enu["id"], enu["e"], enu["n"], enu["u"])}
    np.testing.assert_allclose(X, np.array([ref[i] for i in common]), atol=1e-3)


def test_marks_are_noisy_true_projections(folder: Path) -> None:
    truth = load_truth(folder)
    marks = read_csv(folder / "gcp/gcp_pixels.csv")
    tg = truth.targets
    exact = {(i, c): (u, v) for i, c, u, v in zip(tg["id"], tg["camera"], tg["u"], tg["v"])}
    d = np.array([np.subtract((u, v), exact[(i, c)]) for i, c, u, v in zip(marks["id"], marks["camera"],
                                                                            marks["u"], marks["v"])])
    assert 0.05 < np.sqrt((d**2).mean()) < 0.5 and np.abs(d).max() < 1.5
    assert np.all(marks["frame"] == -1)


def test_scene_cameras_match_truth(folder: Path) -> None:
    truth = load_truth(folder)
    left, right, Tl, Tr = scene_cameras("paper-track1", SIZE)
    np.testing.assert_allclose(truth.cameras["left"].K, left.K)
    np.testing.assert_allclose(truth.cameras["right"].dist, right.dist)
    np.testing.assert_allclose(truth.T_cam_world["left"], Tl)
    np.testing.assert_allclose(truth.T_cam_world["right"], Tr)
    # base 2 m, 20 degrees convergence, intrinsics differ
    centres = [-T[:3, :3].T @ T[:3, 3] for T in (Tl, Tr)]
    assert np.linalg.norm(centres[0] - centres[1]) == pytest.approx(2.0)
    axis = [T[2, :3] for T in (Tl, Tr)]
    horiz = [a[:2] / np.linalg.norm(a[:2]) for a in axis]
    assert np.degrees(np.arccos(horiz[0] @ horiz[1])) == pytest.approx(20.0)
    assert left.fx != right.fx and left.cx != right.cx
    full_l, full_r, _, _ = scene_cameras("paper-track1")
    assert 1250 < full_l.fx < 1350 and 1250 < full_r.fx < 1350


def test_rtk_log_follows_the_antenna(folder: Path) -> None:
    import pynmea2

    truth = load_truth(folder)
    lines = (folder / "rtk/rtk.nmea").read_text().split()
    gga = [pynmea2.parse(line) for line in lines if line.startswith("$GPGGA")]
    assert all(int(m.gps_qual) == 4 for m in gga)
    lonlath = np.array([[m.longitude, m.latitude, m.altitude + float(m.geo_sep)] for m in gga])
    enu = truth.origin.enu_from_geodetic(lonlath)
    t_gnss = np.array([m.timestamp.second + m.timestamp.microsecond / 1e6 for m in gga])
    t_video = t_gnss - truth.gnss_offset_s
    frames, ant = truth.points("left", "antenna")
    t_left = frames / truth.fps
    inside = (t_video >= 0) & (t_video <= t_left[-1])
    expected = np.stack([np.interp(t_video[inside], t_left, ant[:, k]) for k in range(3)], axis=1)
    err = enu[inside] - expected
    assert 0.003 < np.sqrt((err[:, :2] ** 2).mean()) < 0.03
    assert np.abs(err[:, 2]).max() < 0.08


def test_bad_options_raise_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown scene preset"):
        render_scene("nope", 0, 1.0, tmp_path / "a")
    with pytest.raises(InputError, match="codec"):
        render_scene("paper-track1", 0, 1.0, tmp_path / "a", codec="h265")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="not a scene folder"):
        render_scene("paper-track1", 0, 1.0, foreign)
    assert (foreign / "keep.txt").is_file()
    with pytest.raises(InputError, match="size"):
        scene_cameras("paper-track1", (0, 300))


def test_site_frame_is_a_rotation_of_enu() -> None:
    T = T_site_world(32.0)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    # the site's forward axis (+y) points to azimuth 32 degrees
    fwd_enu = T[:3, :3].T @ np.array([0.0, 1.0, 0.0])
    assert np.degrees(np.arctan2(fwd_enu[0], fwd_enu[1])) == pytest.approx(32.0)
    left, right = rig_poses_site(get_preset("paper-track1").rig)
    assert left[:3, 3].shape == (3,)


def test_ray_grid_reprojects_to_the_sample_positions() -> None:
    from photogrammetry.scene.rig import PAPER_RIGHT, camera_from_paper, ray_grid

    cam = camera_from_paper("right", PAPER_RIGHT, (256, 192))
    grid = ray_grid(cam, 3)
    uv = cam.project(grid.dirs_cam.reshape(-1, 3).astype(np.float64))
    offs = (np.arange(3) + 0.5) / 3 - 0.5
    us = (np.arange(256)[:, None] + offs).ravel()
    vs = (np.arange(192)[:, None] + offs).ravel()
    U, V = np.meshgrid(us, vs)
    assert np.abs(uv - np.stack([U.ravel(), V.ravel()], axis=1)).max() < 1e-3
    with pytest.raises(InputError, match="supersample"):
        ray_grid(cam, 0)


def test_rendered_targets_sit_at_their_true_pixels() -> None:
    """cornerSubPix on the rendered background (sun off: no shadow edges) finds every visible target's X corner
    at its true projection, within the detector's own sub-pixel error on these small plates."""
    from photogrammetry.scene.control import target_pixels
    from photogrammetry.scene.raycast import Lighting
    from photogrammetry.scene.video import CameraRenderer, encode
    from photogrammetry.scene.world import build_world, courtyard_spec

    size = (800, 600)
    preset = get_preset("paper-track1")
    scene = build_world(courtyard_spec(), 1)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    for cam, T in zip(scene_cameras("paper-track1", size)[:2], rig_poses_site(preset.rig)):
        r = CameraRenderer(cam, T, 2, scene, Lighting(sun=0.0, ambient=1.0))
        grey = cv2.cvtColor(encode(r.static_linear, None), cv2.COLOR_RGB2GRAY)
        errors = []
        for _tid, u, v, visible in target_pixels(courtyard_spec().targets, scene, cam, T):
            if visible:
                got = cv2.cornerSubPix(grey, np.array([[[u + 0.6, v - 0.5]]], np.float32), (3, 3), (-1, -1), crit)
                errors.append(np.hypot(*(got.ravel() - [u, v])))
        assert len(errors) >= 12
        assert np.median(errors) < 0.25 and max(errors) < 0.6


def test_cached_render_reuses_a_complete_render(tmp_path: Path, monkeypatch) -> None:
    from photogrammetry.scene import cached_render, default_cache_dir

    monkeypatch.setenv("STEREOTRACK_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "scenes"
    first = cached_render("stop-and-go", 1, 0.2, supersample=1, size=(160, 120))
    stamp = (first.root / "scene.json").stat().st_mtime_ns
    second = cached_render("stop-and-go", 1, 0.2, supersample=1, size=(160, 120))
    assert second.root == first.root and (second.root / "scene.json").stat().st_mtime_ns == stamp
    assert first.root.parent == tmp_path / "scenes" and load_truth(second).fps == 10.0


def test_cli_renders_and_rejects_bad_options(tmp_path: Path, capsys) -> None:
    from photogrammetry.cli import main

    out = tmp_path / "cli"
    assert main(["scene", "render", "--preset", "distractors", "--seconds", "0.2", "--size", "160x120",
                 "--supersample", "1", "--codec", "ffv1", "--out", str(out)]) == 0
    assert (out / "project.toml").is_file() and cv2.VideoCapture(str(out / "video/right.avi")).read()[0]
    assert main(["scene", "render", "--size", "12", "--out", str(tmp_path / "x")]) == 2
    assert "--size" in capsys.readouterr().err
    assert main(["scene", "list"]) == 0


def test_board_poses_put_the_board_inside_each_view(folder: Path) -> None:
    import json

    from photogrammetry.scene.calib_views import parse_board

    truth = load_truth(folder)
    data = json.loads((folder / "truth/board_poses.json").read_text())
    board = parse_board(data["board"])
    assert data["board"] == (folder / "board.txt").read_text().strip()
    names = [n for n in data["poses"] if n.startswith("calib/left/")]
    assert len(names) == len(list((folder / "calib/left").glob("*.png")))
    for name in names:
        T = np.array(data["poses"][name])
        uv = truth.cameras["left"].project(board.object_points() @ T[:3, :3].T + T[:3, 3])
        assert np.all(uv >= 0) and np.all(uv < SIZE)
    stereo = [np.array(v) for n, v in data["poses"].items() if n.startswith("calib/stereo/")]
    for T_world_board in stereo:
        for cam in ("left", "right"):
            T = truth.T_cam_world[cam] @ T_world_board
            uv = truth.cameras[cam].project(board.object_points() @ T[:3, :3].T + T[:3, 3])
            assert np.all(uv >= 0) and np.all(uv < SIZE)


def test_mjpg_quality_is_honoured_and_h264_needs_pyav(tmp_path: Path, monkeypatch) -> None:
    import sys

    from photogrammetry.scene.encoding import open_video
    from photogrammetry.scene.spec import VideoSpec

    rng = np.random.default_rng(0)
    frames = [cv2.GaussianBlur(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), (5, 5), 0) for _ in range(4)]
    sizes = {}
    for quality in (40, 95):
        path, sink = open_video(tmp_path / f"q{quality}", VideoSpec(codec="mjpg", quality=quality), (160, 120))
        for f in frames:
            sink.write(f)
        sink.close()
        sizes[quality] = path.stat().st_size
    assert sizes[40] < 0.8 * sizes[95]
    with pytest.raises(InputError, match="quality"):
        open_video(tmp_path / "bad", VideoSpec(codec="h264", quality=95), (160, 120))
    monkeypatch.setitem(sys.modules, "av", None)
    with pytest.raises(InputError, match="pip install av"):
        open_video(tmp_path / "noav", VideoSpec(codec="h264", quality=20), (160, 120))


def test_without_an_antenna_there_is_no_rtk_log(tmp_path: Path) -> None:
    from dataclasses import replace

    from photogrammetry.config import load_config
    from photogrammetry.scene import preset_spec, render_spec

    spec = preset_spec("two-people", 2, 0.3, supersample=1, size=(160, 120))
    spec = replace(spec, people=tuple(replace(p, antenna=False) for p in spec.people))
    folder = render_spec(spec, tmp_path / "no_antenna")
    assert not (folder.root / "rtk").exists()
    assert "gnss" not in tomllib.loads(folder.project_toml.read_text())
    assert load_config(folder.project_toml).gnss.log is None
    assert len(set(read_csv(folder.root / "truth/trajectory.csv")["track_id"])) == 2
