"""Which one-camera epochs the adjustment keeps by their distance in time to a two-camera epoch."""

from __future__ import annotations

import numpy as np

from photogrammetry.adjustment.single_view import drop_far_single_view
from photogrammetry.association import target_id
from photogrammetry.observations import Observations


def _one_camera_rows(track: int, times: np.ndarray) -> Observations:
    rows = [("left", k, float(t), target_id(track, t), "target", 500.0 + k, 300.0, 0.5) for k, t in enumerate(times)]
    return Observations.from_rows(("left", "right"), rows)


def test_far_one_camera_epochs_are_dropped_unless_the_track_height_was_measured():
    t = np.arange(20) * 0.1
    obs = Observations.concat([_one_camera_rows(1, t), _one_camera_rows(2, t)])
    kept, dropped = drop_far_single_view(obs, 0.5)
    assert len(kept) == 0 and len(dropped) == 40  # no two-camera epoch at all: nothing interpolates
    kept, dropped = drop_far_single_view(obs, 0.5, measured={2})
    assert sorted({p.split("@")[0] for p in kept.point_id.tolist()}) == ["trk2"] and len(dropped) == 20
    kept, dropped = drop_far_single_view(obs, None)
    assert len(kept) == 40 and dropped == []
