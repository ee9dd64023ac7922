"""Scenes with one, three and four cameras: drifting free-running clocks in the timestamps and the truth,
projects without timestamps, the synchronised twin, the presets' specs and the ensemble's N-camera members.

Synthetic ground truth: the clock model ``t_k = (k / fps) * (1 + ppm * 1e-6) + offset`` is recomputed here from
the spec's numbers (not from the renderer's function) and compared with what the render wrote.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.config import load_config
from photogrammetry.errors import InputError
from photogrammetry.scene import load_truth, preset_spec, render_spec
from photogrammetry.scene.cameras import T_cam_site, camera_model, capture_slots, frame_times, synchronised
from photogrammetry.scene.ensemble import member_seed, member_spec
from photogrammetry.scene.member_cameras import CLOCK_DRIFT_MAX_PPM, CLOCK_OFFSET_MAX_S
from photogrammetry.scene.members import member_specs
from photogrammetry.scene.render import N_STEREO_PAIRS
from photogrammetry.scene.spec import CameraSpec, spec_from_json
from photogrammetry.scene.truth import read_csv
from photogrammetry.scene.visibility import person_visible, seen_long_enough, view_of
from photogrammetry.scene.world import build_world

SMALL = (160, 120)


def _nominal(k: np.ndarray, fps: float, offset_s: float, ppm: float) -> np.ndarray:
    return k / fps * (1.0 + ppm * 1e-6) + offset_s


def test_frame_times_follow_offset_drift_and_dropped_slots() -> None:
    cam = CameraSpec("c", (64, 48), 50.0, (31.5, 23.5), (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 3.0), 0.0, 20.0,
                     clock_offset_s=-0.061, clock_drift_ppm=20.0, dropped_slots=(3, 4))
    t = frame_times(cam, 10.0, 6000)  # 10 minutes: 20 ppm make 12 ms
    slots = np.concatenate([np.arange(3), np.arange(5, 6002)])
    np.testing.assert_allclose(t, _nominal(slots, 10.0, -0.061, 20.0), rtol=0, atol=1e-12)
    assert t[-1] - (slots[-1] / 10.0 - 0.061) == pytest.approx(600.1 * 20e-6, abs=1e-9)
    still = replace(cam, clock_drift_ppm=0.0, clock_offset_s=0.0)
    assert np.array_equal(frame_times(still, 10.0, 50), capture_slots(still, 50) / 10.0)  # bit-identical


def _marks_spread(spec, camera: CameraSpec) -> tuple[int, float]:
    """(number of visible control marks, convex-hull area of their pixels / image area)."""
    from photogrammetry.scene.control import target_pixels

    px = np.array([(u, v) for _, u, v, vis in target_pixels(spec.world.targets, build_world(spec.world, 0),
                                                            camera_model(camera), T_cam_site(camera)) if vis],
                  np.float32)
    w, h = camera.size_px
    return len(px), (float(cv2.contourArea(cv2.convexHull(px))) / (w * h) if len(px) >= 3 else 0.0)


def test_presets_three_cameras_and_one_camera() -> None:
    three = preset_spec("three-cameras", 0, 2.0)
    assert [c.name for c in three.cameras] == ["left", "right", "third"]
    assert [c.clock_offset_s for c in three.cameras] == [0.0, 0.037, -0.061]
    assert [c.clock_drift_ppm for c in three.cameras] == [0.0, 0.0, 20.0]
    assert not three.video.timestamps and preset_spec("three-cameras", 0, 2.0, timestamps=True).video.timestamps
    third = three.camera("third")
    assert 3.0 <= third.centre_site_m[0] - three.camera("right").centre_site_m[0] <= 4.0
    views = [view_of(c) for c in three.cameras]
    track = np.column_stack([np.linspace(-4.5, 4.5, 37), np.full(37, 10.0)])
    assert person_visible(views, track).all(axis=1).sum() >= 10  # >= 2.5 m of the track in all three views
    one = preset_spec("one-camera", 0, 2.0)
    assert [c.name for c in one.cameras] == ["left"] and one.camera("left") == three.camera("left")
    for spec in (three, one):
        for cam in spec.cameras:
            n, share = _marks_spread(spec, cam)
            # a resection needs >= 4 marks spread over the image, not bunched in one corner
            assert n >= 4 and share >= 0.1, (spec.name, cam.name, n, share)


def test_synchronised_twin_differs_only_in_its_clocks() -> None:
    for spec in (preset_spec("three-cameras", 3, 2.0), member_spec("train", 1, n_cameras=3)):
        twin = synchronised(spec)
        assert all(c.clock_offset_s == 0.0 and c.clock_drift_ppm == 0.0 for c in twin.cameras)
        assert twin.video.timestamps and twin.seed == spec.seed and twin.name == f"{spec.name}-sync"
        back = replace(twin, name=spec.name, description=spec.description, video=spec.video,
                       cameras=tuple(replace(t, clock_offset_s=c.clock_offset_s, clock_drift_ppm=c.clock_drift_ppm)
                                     for t, c in zip(twin.cameras, spec.cameras)))
        assert back == spec
    assert [s.name for s in member_specs("train", 2, 0, n_cameras=3, sync=True)] == ["train-3cam-000-sync",
                                                                                        "train-3cam-001-sync"]


def test_n_camera_members_run_on_free_clocks_and_see_the_people() -> None:
    seeds = set()
    for n in (3, 4):
        for i in range(6):
            s = member_spec("train", i, n_cameras=n)
            assert len(s.cameras) == n and s.name == f"train-{n}cam-{i:03d}" and not s.video.timestamps
            assert spec_from_json(s.to_json()) == s
            ref, *others = s.cameras
            assert ref.clock_offset_s == 0.0 and ref.clock_drift_ppm == 0.0
            for c in others:
                assert abs(c.clock_offset_s) <= CLOCK_OFFSET_MAX_S and abs(c.clock_drift_ppm) <= CLOCK_DRIFT_MAX_PPM
                assert s.extra["draw"][f"{c.name}_clock_offset_s"] == c.clock_offset_s
            assert all(c.dropped_slots == () for c in s.cameras)
            views = [view_of(c) for c in s.cameras]
            assert any(seen_long_enough(p, views, s.video.seconds) for p in s.people), s.name
            targets = np.array([t.centre_m[:2] for t in s.world.targets])
            seen = person_visible(views, targets, height_m=0.0)
            assert (seen.sum(axis=0) >= 4).all(), (s.name, seen.sum(axis=0))
            seeds.add(s.seed)
    two = {member_seed("train", i) for i in range(6)}
    assert len(seeds) == 12 and not seeds & two
    with pytest.raises(InputError):
        member_spec("train", 0, n_cameras=5)


BEFORE = {("train", 0, "standard"): "263d64603e7f03f6", ("train", 1, "standard"): "ef8f9243ebb2fb52",
          ("train", 7, "standard"): "7ec3be0b16273a08", ("test", 0, "standard"): "eceacb5dbb3e8b44",
          ("test", 3, "standard"): "1b725b84eea84700", ("test", 11, "standard"): "87907c19867d9ff1",
          ("test", 0, "crowd"): "025dd5234fbc5981"}
"""SHA-256 prefixes of two-camera members' specs drawn before the clock-drift and N-camera options existed
(commit cee3a9f), with the fields those options added left out where they hold their defaults: the
ensemble's splits, the held-back test split above all, must not change under a new option."""
_ADDED = {"clock_drift_ppm": 0.0, "timestamps": True}


def _without_added(o):
    if isinstance(o, dict):
        return {k: _without_added(v) for k, v in o.items() if not (k in _ADDED and v == _ADDED[k])}
    if isinstance(o, list):
        return [_without_added(v) for v in o]
    return o


def test_two_camera_members_are_drawn_as_before() -> None:
    for (split, index, kind), digest in BEFORE.items():
        spec = member_spec(split, index, kind)
        text = json.dumps(_without_added(spec.to_json()), sort_keys=True).encode()
        assert hashlib.sha256(text).hexdigest()[:16] == digest, (split, index, kind)
        assert spec == member_spec(split, index, kind, n_cameras=2)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("scene_n")
    specs = {"three": preset_spec("three-cameras", 2, 1.0, supersample=1, size=SMALL),
             "one": preset_spec("one-camera", 2, 1.0, supersample=1, size=SMALL)}
    specs["sync"] = synchronised(specs["three"])
    return {k: render_spec(s, out / k).root for k, s in specs.items()}


def test_free_clocks_in_truth_and_a_project_without_timestamps(rendered) -> None:
    root = rendered["three"]
    spec = spec_from_json(json.loads((root / "scene.json").read_text())["spec"])
    assert not (root / "video" / "timestamps.csv").exists()
    ts = read_csv(root / "truth" / "timestamps.csv")
    truth = load_truth(root)
    for c in spec.cameras:
        expected = _nominal(ts["frame"].astype(float), spec.video.fps, c.clock_offset_s, c.clock_drift_ppm)
        np.testing.assert_allclose(ts[f"t_{c.name}"], expected, atol=1e-6)
        assert truth.clock_offsets_s[c.name] == c.clock_offset_s and truth.clock_drifts_ppm[c.name] == c.clock_drift_ppm
        rows = truth.trajectory["camera"] == c.name
        frames = truth.trajectory["frame"][rows]
        np.testing.assert_allclose(truth.trajectory["t_s"][rows], expected[frames], atol=1e-6)
        marks = read_csv(root / "gcp" / "gcp_pixels.csv")
        assert np.count_nonzero(marks["camera"] == c.name) >= 4
    assert truth.right_offset_s == pytest.approx(0.037)
    config = load_config(root / "project.toml")
    assert config.camera_names == ("left", "right", "third")
    assert config.stereo.timestamps is None and config.stereo.estimate_time_offset
    assert Path(config.stereo.pairs_left).name == "left_*.png" and Path(config.stereo.pairs_right).name == "right_*.png"
    pairs = sorted(p.name[:5] for p in (root / "calib" / "stereo").iterdir())
    assert pairs == ["left_"] * N_STEREO_PAIRS + ["right"] * N_STEREO_PAIRS
    assert len(list((root / "calib" / "third").glob("*.png"))) > 0


def test_the_synchronised_twin_states_its_timestamps(rendered) -> None:
    root = rendered["sync"]
    truth = load_truth(root)
    assert set(truth.clock_offsets_s.values()) == {0.0} and set(truth.clock_drifts_ppm.values()) == {0.0}
    config = load_config(root / "project.toml")
    assert config.stereo.timestamps == root / "video" / "timestamps.csv"
    ts = read_csv(config.stereo.timestamps)
    for name in ("left", "right", "third"):
        np.testing.assert_allclose(ts[f"t_{name}"], ts["frame"] / truth.fps, atol=1e-6)
    # the same scene: the static calibration views, which no clock touches, are the same images
    a, b = rendered["three"] / "calib" / "third", root / "calib" / "third"
    assert all((a / p.name).read_bytes() == p.read_bytes() for p in b.iterdir())


def test_one_camera_scene_has_no_stereo_section(rendered) -> None:
    root = rendered["one"]
    text = (root / "project.toml").read_text()
    assert "[stereo]" not in text and "[cameras.left]" in text and "[cameras.right]" not in text
    config = load_config(root / "project.toml")
    assert config.camera_names == ("left",) and config.stereo.pairs_left is None
    assert not (root / "calib" / "stereo").exists()
    marks = read_csv(root / "gcp" / "gcp_pixels.csv")
    assert set(marks["camera"]) == {"left"} and len(marks["camera"]) >= 4
    assert load_truth(root).right_offset_s is None
