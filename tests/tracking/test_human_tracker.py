"""tracking.human.tracker on synthetic videos with exact truth (walker, shadow, drift, bush, stop, crossing)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tracking.errors import InputError
from tracking.human.bootstrap import bootstrap_background
from tracking.human.tracker import HumanTracker, HumanTrackerSettings, track_video
from tracking.human.tracks_io import read_tracks_csv, write_tracks_csv
from tracking.video import Frame, iter_frames


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


H = _load("_human_helpers")
E = _load("_human_eval")


def _walker(**kw):
    return H.Walker((-10, 200), (35, -2), height_px=80, **kw)


@pytest.fixture(scope="module")
def plain():
    return H.render(H.SceneSpec(n_frames=80, walkers=[_walker()], seed=1))


def test_single_walker_accuracy_and_no_false_targets(plain):
    frames, truth = plain
    sc = E.score(E.run_tracker(frames), truth)
    assert sc["n_due"] > 60
    assert sc["detection_rate"] >= 0.97
    assert sc["median_px"] <= 0.4 and sc["p95_px"] <= 1.2
    assert sc["false_frames"] == 0 and sc["switches"] == [0]


def test_covariance_is_blob_derived_and_consistent(plain):
    frames, truth = plain
    rows = [r for r in E.run_tracker(frames) if r.state == "confirmed"]
    cen = truth["centroid"][0]
    z2 = []
    for r in rows:
        c = cen[r.frame]
        if truth["visible"][0, r.frame] >= 0.8:
            cov = np.array([[r.cov_uu_px2, r.cov_uv_px2], [r.cov_uv_px2, r.cov_vv_px2]])
            d = np.array(r.uv_px) - c
            z2.append(d @ np.linalg.solve(cov, d))
    sig = np.sqrt([r.cov_vv_px2 for r in rows])
    assert np.ptp(sig) > 0.01  # varies with the blob, not a constant
    # normalised squared error (2 for a consistent 2-D covariance): the default model is calibrated on the demo
    # scene's articulated walker (mean 1.9-2.2); this simple synthetic figure is segmented more precisely
    assert 0.03 < np.mean(z2) < 6.0


def test_shadow_and_illumination_drift_create_no_targets():
    frames, truth = H.render(H.SceneSpec(n_frames=80, walkers=[_walker()], shadow=True, illumination_ramp=0.25,
                                         seed=2))
    sc = E.score(E.run_tracker(frames), truth)
    assert sc["false_frames"] == 0 and sc["detection_rate"] >= 0.95
    assert sc["median_px"] <= 0.6


def test_swaying_bush_is_absorbed_not_tracked():
    frames, truth = H.render(H.SceneSpec(n_frames=90, walkers=[_walker()], bush=True, seed=3))
    rows = E.run_tracker(frames)
    sc = E.score(rows, truth)
    # the walker's head passes under the bush: at most one frame where the merged blob pulls the centroid away
    assert sc["false_frames"] <= 1 and sc["detection_rate"] >= 0.95
    assert {r.track_id for r in rows if r.state == "confirmed"} == {1}


def test_standing_person_is_kept_through_the_stop():
    walker = _walker(stop_from_s=4.0, stop_to_s=6.5)
    frames, truth = H.render(H.SceneSpec(n_frames=130, walkers=[walker], seed=4))
    rows = E.run_tracker(frames)
    sc = E.score(rows, truth)
    stop = range(42, 65)
    ids = [sc["ids"][0][k] for k in stop]
    assert ids == [1] * len(stop)
    assert sc["false_frames"] == 0 and sc["detection_rate"] >= 0.95


def test_two_people_crossing_keep_their_identities():
    walkers = [_walker(), H.Walker((330, 190), (-35, 0), height_px=75, color=(150, 80, 30))]
    frames, truth = H.render(H.SceneSpec(n_frames=100, walkers=walkers, seed=5))
    sc = E.score(E.run_tracker(frames), truth)
    assert sc["switches"] == [0, 0] and sc["false_frames"] == 0
    ids = [{i for i in s if i > 0} for s in sc["ids"]]
    assert len(ids[0]) == 1 and len(ids[1]) == 1 and ids[0] != ids[1]


def test_track_video_file_csv_and_truncation(tmp_path, plain):
    frames, truth = plain
    path = H.write_video(tmp_path / "walk.avi", frames)
    table, reader = track_video(path)
    assert not reader.truncated and len(table.track_ids()) == 1
    conf = table.select(table.state == "confirmed")
    err = np.hypot(*(conf.uv_px - truth["centroid"][0][conf.frame]).T)
    assert np.median(err) < 0.6  # MJPG compression on top of the noise
    out = write_tracks_csv(table, tmp_path / "tracks.csv")
    assert len(read_tracks_csv(out)) == len(table)
    cut = tmp_path / "cut.avi"
    cut.write_bytes(path.read_bytes()[: int(path.stat().st_size * 0.7)])
    table2, reader2 = track_video(cut)
    assert reader2.truncated and 0 < table2.frame.max() < 79


def test_tracker_rejects_bad_frames_and_settings():
    tracker = HumanTracker(320, 240)
    with pytest.raises(InputError, match="set up for"):
        tracker.process(Frame(0, 0.0, np.zeros((100, 100, 3), np.uint8)))
    with pytest.raises(InputError):
        HumanTrackerSettings(min_aspect=2.0, max_aspect=1.0)
    with pytest.raises(InputError):
        HumanTracker(40, 30)  # too small for the coarse level


def test_empty_scene_gives_empty_table(tmp_path):
    rng = np.random.default_rng(0)
    frames = [np.clip(120 + rng.normal(0, 2, (240, 320, 3)), 0, 255).astype(np.uint8) for _ in range(20)]
    table, _ = track_video(H.write_video(tmp_path / "empty.avi", frames))
    assert len(table) == 0


@pytest.mark.parametrize("fourcc", ["MJPG", "FFV1"])
def test_bootstrap_background_samples_like_the_decoder(tmp_path, plain, fourcc):
    """MJPG is sampled from undecoded packets (only the sampled frames decoded, by OpenCV's JPEG decoder), other
    codecs by decoding all: both give the temporal median of the same frames. The two JPEG decoders agree within
    a grey level in luma; their chroma upsampling differs on this pixel-scale colour noise."""
    frames, _ = plain
    path = H.write_video(tmp_path / f"walk_{fourcc}.avi", frames, fourcc=fourcc)
    settings = HumanTrackerSettings(bootstrap_frames=9)
    bg = bootstrap_background(path, settings.bootstrap_frames, settings.bootstrap_span_s)
    decoded = [f.image for f in iter_frames(path, step=len(frames) // 9)][:9]
    ref = np.median(np.stack(decoded), axis=0)
    assert bg.shape == frames[0].shape and bg.dtype == np.uint8
    luma = cv2.cvtColor(bg, cv2.COLOR_BGR2GRAY).astype(float) - cv2.cvtColor(ref.astype(np.uint8), cv2.COLOR_BGR2GRAY)
    assert np.mean(np.abs(luma)) < (1.5 if fourcc == "MJPG" else 1e-9)
    assert np.mean(np.abs(bg.astype(float) - ref)) < (5.0 if fourcc == "MJPG" else 1e-9)


def test_a_decoded_bootstrap_is_the_median_of_the_decoders_frames_for_mjpg_too(tmp_path, plain):
    """``decoded=True`` (live mode): the same image as the decoded frames' median, so the same frames in another
    container (a lossless recording of them) start the model from the same background."""
    frames, _ = plain
    mjpg = H.write_video(tmp_path / "walk.avi", frames, fourcc="MJPG")
    decoded = [f.image for f in iter_frames(mjpg)]
    lossless = H.write_video(tmp_path / "again.avi", decoded, fourcc="FFV1")
    a = bootstrap_background(mjpg, 9, 60.0, decoded=True)
    b = bootstrap_background(lossless, 9, 60.0)
    assert np.array_equal(a, b)


def test_a_partial_view_holds_the_persons_unoccluded_size():
    from tracking.human.multitarget import CONFIRMED, Track

    tracker = HumanTracker(320, 240)
    t = Track(key=0, x=np.array([160.0, 100.0, 0.0, 0.0]), P=np.eye(4), t_s=0.0, birth_t_s=0.0, state=CONFIRMED,
              full_wh_px=np.array([40.0, 120.0]), bbox_xywh_px=np.array([150.0, 70.0, 20.0, 60.0]))
    hold = tracker._hold_mask([t])  # upper body seen; the legs matched the background and must not be learned
    ys, xs = np.nonzero(hold)
    cs = tracker.settings.background.scale
    assert ys.max() * cs >= 70 + 60 + 30 and xs.min() * cs <= 150 - 20


def test_smallest_silhouette_is_the_smallest_whose_motion_can_be_confirmed():
    """min_area_px follows from motion confirmation (min_points corners min_distance_px apart at the motion scale),
    and the project's [tracking] default is that number."""
    from photogrammetry.config import TrackingSection
    from tracking.human.motion import MotionSettings

    s = HumanTrackerSettings()
    assert s.min_area_px == s.motion.min_points * (s.motion.min_distance_px * s.motion_scale) ** 2
    assert TrackingSection().min_area_px == s.min_area_px
    finer = HumanTrackerSettings(motion=MotionSettings(min_points=8), motion_scale=1)
    assert finer.min_area_px == 8 * s.motion.min_distance_px**2
    assert HumanTrackerSettings(min_area_px=500.0).min_area_px == 500.0


def test_the_pyramid_level_follows_the_cluster_height_and_the_image():
    """The coarsest level at which a cluster is still ``fine_min_height_px`` tall, at most the coarse scale's, and 0
    when the setting is 0 or the image size is no multiple of the level's factor."""
    from tracking.human.silhouette import pyramid_level

    assert [pyramid_level(h, 150.0, 4, (1920, 1080)) for h in (149, 299, 300, 599, 600, 5000)] == [0, 0, 1, 1, 2, 2]
    assert pyramid_level(1000, 0.0, 4, (1920, 1080)) == 0
    assert pyramid_level(1000, 150.0, 4, (1922, 1080)) == 1  # 1922 = 2 × 961: level 1, not 2
    assert pyramid_level(1000, 150.0, 4, (1921, 1080)) == 0


def test_a_tall_walker_segmented_on_a_pyramid_level_is_measured_as_at_full_resolution():
    """A walker 200 px tall in a 640×480 video: with ``fine_min_height_px`` 90 its silhouettes are segmented at half
    resolution (level 1, checked) and upsampled; the rows match the truth as closely as the full-resolution ones do
    (centroid median ≤ 0.5 px, p95 ≤ 1.5 px, every due frame detected, no false target) and the two runs' centroids
    agree to a pixel."""
    from dataclasses import replace

    from tracking.human import background

    frames, truth = H.render(H.SceneSpec(width_px=640, height_px=480, n_frames=60, seed=3,
                                         walkers=[H.Walker((-20, 420), (60, -3), height_px=200)]))
    levels = []
    real = background.SaliencyGMMBackground.fine_foreground

    def spy(self, frame, roi, mask, level=0):
        levels.append(level)
        return real(self, frame, roi, mask, level)

    full = E.run_tracker(frames, settings=replace(HumanTrackerSettings(), fine_min_height_px=0.0))
    background.SaliencyGMMBackground.fine_foreground = spy
    try:
        half = E.run_tracker(frames, settings=replace(HumanTrackerSettings(), fine_min_height_px=90.0))
    finally:
        background.SaliencyGMMBackground.fine_foreground = real
    assert levels and max(levels) == 1
    for rows in (full, half):
        sc = E.score(rows, truth)
        assert sc["n_due"] > 40 and sc["detection_rate"] >= 0.97 and sc["false_frames"] == 0
        assert sc["median_px"] <= 0.5 and sc["p95_px"] <= 1.5
    a = {r.frame: np.array(r.uv_px) for r in full if r.state == "confirmed"}
    b = {r.frame: np.array(r.uv_px) for r in half if r.state == "confirmed"}
    common = sorted(a.keys() & b.keys())
    assert len(common) > 40
    assert np.median([np.linalg.norm(a[k] - b[k]) for k in common]) < 1.0
