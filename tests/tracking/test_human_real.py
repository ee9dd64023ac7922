"""tracking.human on the thesis's real robot clips, compared with its Simple-background reference tracker."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracking.human.tracker import robot_settings, track_video
from tracking.video import iter_frames
from tracking.zoo.simple_background import SimpleBackgroundTracker

CLIPS = {"robot.avi": ("empty.jpg", (239, 202, 147, 139))}


def _agreement(folder, clip: str, stop: int | None):
    bg_name, bbox = CLIPS[clip]
    # the thesis's reference: box centre of the Simple-background tracker (opening removes the painted line,
    # which moved by a pixel between the empty-scene photo and the video)
    ref = SimpleBackgroundTracker(cv2.imread(str(folder / bg_name)), open_px=5)
    centres = {}
    for f in iter_frames(folder / clip, stop=stop):
        if f.index == 0:
            ok, box = ref.init(f.image, bbox), bbox
        else:
            ok, box = ref.update(f.image)
        if ok and box is not None:
            centres[f.index] = (box[0] + box[2] / 2, box[1] + box[3] / 2)
    table, reader = track_video(folder / clip, robot_settings(), stop=stop)
    conf = table.select(table.state == "confirmed")
    d = np.array([np.hypot(*(b[:2] + b[2:] / 2 - centres[k])) for k, b in zip(conf.frame, conf.bbox_xywh_px)
                  if k in centres])
    return conf, reader, d


@pytest.mark.shared_data
def test_robot_clip_is_tracked_and_agrees_with_simple_background(shared_data):
    conf, reader, d = _agreement(shared_data / "thesis_tracker_videos", "robot.avi", stop=300)
    assert conf.track_ids() == [1]
    assert len(conf) >= 0.95 * reader.frames_read
    assert np.median(d) < 5.0 and np.mean(d) < 10.0


@pytest.mark.slow
@pytest.mark.shared_data
def test_robot_clip_whole(shared_data):
    conf, reader, d = _agreement(shared_data / "thesis_tracker_videos", "robot.avi", stop=None)
    assert conf.track_ids() == [1] and len(conf) >= 0.97 * reader.frames_read
    assert np.median(d) < 5.0 and np.mean(d) < 10.0
