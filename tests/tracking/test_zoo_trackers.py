"""Built-in, OpenCV and dlib trackers of the zoo on a synthetic moving square with known boxes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.tracking._zoo_helpers import SIZE_PX, scene
from tracking.errors import InputError
from tracking.zoo import available_trackers, bbox_centre, create_tracker, tracker_names
from tracking.zoo.hsv import HSVTracker, circular_mean_hue_deg
from tracking.zoo.opencv_trackers import OPENCV_FACTORIES, OpenCVTracker, probe_opencv
from tracking.zoo.pattern import PatternTracker
from tracking.zoo.simple_background import SimpleBackgroundTracker

SMALL = {"simple_background": {"min_area_px": 100}, "hsv": {"min_area_px": 100}}
MEDIAN_TOLERANCE_PX = {"mil": 10.0, "tld": 10.0}  # these two wobble by a few px on this scene


def _centre_errors(tracker, frames, boxes):
    assert tracker.init(frames[0], tuple(boxes[0]))
    errors = []
    for frame, box in zip(frames[1:], boxes[1:]):
        ok, got = tracker.update(frame)
        errors.append(np.hypot(*np.subtract(bbox_centre(got), bbox_centre(box))) if ok else np.inf)
    return np.array(errors)


@pytest.mark.parametrize("name", tracker_names())
def test_every_available_tracker_follows_the_square(name):
    cv2.setRNGSeed(0)  # MIL, Boosting and TLD sample with OpenCV's global RNG: earlier tests must not change them
    frames, boxes, bg = scene(n_frames=16)
    options = dict(SMALL.get(name, {}))
    if name in ("simple_background", "gmm_human"):
        options["background"] = bg
    errors = _centre_errors(create_tracker(name, **options), frames, boxes)
    # The square moves 2.2 px per frame; every tracker in the zoo keeps it within a few px.
    assert np.median(errors) < MEDIAN_TOLERANCE_PX.get(name, 4.0), errors
    assert np.all(errors < SIZE_PX / 2), errors


def test_detection_trackers_are_exact_and_report_loss():
    frames, boxes, bg = scene(n_frames=12, hidden=range(5, 8))
    for tracker in (SimpleBackgroundTracker(bg, min_area_px=100), HSVTracker(min_area_px=100)):
        tracker.init(frames[0], tuple(boxes[0]))
        for k in range(1, 12):
            ok, got = tracker.update(frames[k])
            if k in range(5, 8):
                assert not ok and got is None
            else:
                # The blur step of the background tracker grows the blob by up to 3 px per side.
                assert ok and np.abs(np.subtract(got, boxes[k])).max() <= 4.0, (k, got, boxes[k])
    # Pattern matching never reports a loss unless asked to.
    pattern = PatternTracker()
    pattern.init(frames[0], tuple(boxes[0]))
    assert pattern.update(frames[6])[0]
    strict = PatternTracker(max_mean_sqdiff=200.0)
    strict.init(frames[0], tuple(boxes[0]))
    assert not strict.update(frames[6])[0]
    ok, got = strict.update(frames[9])
    assert ok and np.abs(np.subtract(got, boxes[9])).max() <= 1.0


def test_reinit_moves_the_tracker_to_the_new_box():
    frames, boxes, bg = scene(n_frames=20)
    for name in ("pattern", "kcf", "mosse"):
        if name not in tracker_names():
            continue
        tracker = create_tracker(name)
        tracker.init(frames[0], tuple(boxes[0]))
        tracker.update(frames[1])
        assert tracker.init(frames[15], tuple(boxes[15]))
        ok, got = tracker.update(frames[16])
        assert ok and np.hypot(*np.subtract(bbox_centre(got), bbox_centre(boxes[16]))) < 3.0, (name, got)


def test_simple_background_opening_removes_thin_edges():
    frames, boxes, bg = scene(n_frames=3)
    shifted = frames[1].copy()
    shifted[100:105, 10:150] = 0  # a 5 px dark line absent from the background (survives the blur)
    shifted[40:100, 54:59] = 0  # joined to the object by another
    plain = SimpleBackgroundTracker(bg, min_area_px=50)
    opened = SimpleBackgroundTracker(bg, min_area_px=50, open_px=7)
    for t in (plain, opened):
        t.init(frames[0], tuple(boxes[0]))
    assert plain.update(shifted)[1][2] > 100  # the line wins or merges with the object
    ok, got = opened.update(shifted)
    # Only the stub of the joined line next to the object survives the opening.
    assert ok and np.hypot(*np.subtract(bbox_centre(got), bbox_centre(boxes[1]))) < 6.0, got
    assert got[2] < 1.5 * SIZE_PX and got[3] < 1.5 * SIZE_PX, got


def test_circular_hue_mean_wraps_around_red():
    assert circular_mean_hue_deg(np.array([15.0, 345.0])) == pytest.approx(0.0, abs=1e-9)
    assert circular_mean_hue_deg(np.array([350.0, 350.0, 20.0])) == pytest.approx(359.97, abs=0.1)
    assert circular_mean_hue_deg(np.array([100.0, 120.0])) == pytest.approx(110.0)
    with pytest.raises(InputError, match="cancel"):
        circular_mean_hue_deg(np.array([0.0, 180.0]))


def test_hsv_tracks_red_across_the_hue_seam():
    img = np.full((80, 100, 3), 120, np.uint8)
    red_warm = cv2.cvtColor(np.uint8([[[3, 220, 220]]]), cv2.COLOR_HSV2BGR)[0, 0]  # 6°
    red_cool = cv2.cvtColor(np.uint8([[[177, 220, 220]]]), cv2.COLOR_HSV2BGR)[0, 0]  # 354°
    img[10:30, 10:20], img[10:30, 20:30] = red_warm, red_cool
    tracker = HSVTracker(min_area_px=50)
    tracker.init(img, (10, 10, 20, 20))
    assert tracker.hue_deg == pytest.approx(0.0, abs=1.0) or tracker.hue_deg == pytest.approx(360.0, abs=1.0)
    moved = np.full_like(img, 120)
    moved[40:60, 50:60], moved[40:60, 60:70] = red_warm, red_cool
    ok, got = tracker.update(moved)
    assert ok and got == (50.0, 40.0, 20.0, 20.0)  # both halves, though the linear mean would be cyan


def test_missing_opencv_tracker_is_unavailable_not_a_crash(monkeypatch):
    # A build without MOSSE anywhere and with a KCF factory that fails.
    monkeypatch.delattr(cv2.legacy, "TrackerMOSSE_create", raising=False)
    monkeypatch.delattr(cv2, "TrackerMOSSE_create", raising=False)

    def broken():
        raise cv2.error("not built")

    monkeypatch.setattr(cv2, "TrackerKCF_create", broken)
    monkeypatch.setattr(cv2.legacy, "TrackerKCF_create", broken)
    info = {i.name: i for i in available_trackers()}
    assert not info["mosse"].available and "TrackerMOSSE_create" in info["mosse"].reason
    assert not info["kcf"].available and "not built" in info["kcf"].reason
    assert "mosse" not in tracker_names() and "pattern" in tracker_names()
    with pytest.raises(InputError, match=r"unavailable.*available: .*pattern"):
        create_tracker("mosse")
    with pytest.raises(InputError, match="unavailable"):
        OpenCVTracker("kcf")


def test_opencv_probe_finds_legacy_and_main_modules():
    found = {name: probe_opencv(name).module for name in OPENCV_FACTORIES}
    assert set(found.values()) <= {"cv2", "cv2.legacy", None}
    # The pip contrib wheel moved MOSSE/TLD/MedianFlow/Boosting to cv2.legacy; the probe must see them.
    if hasattr(cv2, "legacy") and hasattr(cv2.legacy, "TrackerMOSSE_create"):
        assert found["mosse"] == "cv2.legacy"


def test_bad_boxes_and_images_raise_input_error():
    frames, boxes, bg = scene(n_frames=2)
    for name in ("pattern", "hsv", "simple_background"):
        tracker = create_tracker(name)
        with pytest.raises(InputError, match="outside the 160x120 image"):
            tracker.init(frames[0], (150, 10, 20, 20))
        with pytest.raises(InputError, match="zero size"):
            tracker.init(frames[0], (10, 10, 0, 5))
    with pytest.raises(InputError, match="uint8"):
        PatternTracker().init(frames[0].astype(np.float32), (10, 10, 5, 5))
    with pytest.raises(InputError, match="init"):
        PatternTracker().update(frames[0])


def test_dlib_missing_is_reported(monkeypatch):
    import sys

    from tracking.zoo.dlib_tracker import DlibCorrelationTracker, dlib_availability

    monkeypatch.setitem(sys.modules, "dlib", None)  # makes ``import dlib`` raise ImportError
    assert "pip install dlib-bin" in dlib_availability()
    info = {i.name: i for i in available_trackers()}
    assert not info["dlib"].available
    with pytest.raises(InputError, match="dlib"):
        DlibCorrelationTracker()


def test_gmm_human_follows_the_silhouette_it_was_given_and_reports_loss():
    from tests.tracking._zoo_helpers import background, object_patch

    bg = background()
    a, b = object_patch(1), object_patch(7)
    frames, truth_b = [], []
    for k in range(24):
        img = bg.copy()
        img[10:10 + SIZE_PX, 10 + 3 * k:10 + 3 * k + SIZE_PX] = a  # top square, moving right
        if not 14 <= k < 17:  # bottom square hidden in frames 14-16
            img[80:80 + SIZE_PX, 120 - 3 * k:120 - 3 * k + SIZE_PX] = b
        frames.append(img)
        truth_b.append((120 - 3 * k + SIZE_PX / 2, 80 + SIZE_PX / 2))
    tracker = create_tracker("gmm_human", background=bg)
    assert tracker.init(frames[0], (120, 80, SIZE_PX, SIZE_PX))
    for k in range(1, 24):
        ok, got = tracker.update(frames[k])
        if 14 <= k < 17:
            assert not ok, k
        elif k > 2:
            assert ok and np.hypot(*np.subtract(bbox_centre(got), truth_b[k])) < 5.0, (k, got, truth_b[k])
