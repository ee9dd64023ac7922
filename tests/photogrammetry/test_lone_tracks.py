"""A track one camera sees: its box's height over the ground plane decides whether it is a person."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from photogrammetry.observe.lone_tracks import box_body_height_m, lone_track_is_person
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.poses import invert

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig  # noqa: E402

PLANE = (0.0, 0.0, 0.0)  # the rig's ground: u = 0


def _boxes(rig, camera: str, feet_xy: np.ndarray, height_m: float, width_px: float = 30.0) -> np.ndarray:
    feet = np.column_stack([feet_xy, np.zeros(len(feet_xy))])
    head = feet + [0.0, 0.0, height_m]
    (uf, okf), (uh, okh) = rig.project(camera, feet), rig.project(camera, head)
    assert okf.all() and okh.all()
    return np.column_stack([uf[:, 0] - width_px / 2, uh[:, 1], np.full(len(uf), width_px), uf[:, 1] - uh[:, 1]])


def test_single_view_height_over_the_ground_plane_is_the_body_height():
    rig = make_rig(n_epochs=10, seed=1)
    cam = rig.calibrations["left"].camera
    feet = np.array([[-1.5, 10.0], [0.0, 12.0], [1.0, 14.0]])
    H = box_body_height_m(cam, invert(rig.T_cam_world["left"]), PLANE, _boxes(rig, "left", feet, 1.75))
    np.testing.assert_allclose(H, 1.75, atol=0.01)


def test_a_person_passes_and_a_flat_blob_or_a_giant_does_not():
    rig = make_rig(n_epochs=10, seed=1)
    cam = rig.calibrations["right"].camera
    T = invert(rig.T_cam_world["right"])
    geometry = PersonGeometry(np.eye(4), PLANE)
    feet = np.column_stack([np.linspace(-1.5, 1.5, 20), np.linspace(10, 15, 20)])
    person, fraction, n = lone_track_is_person(cam, T, geometry, _boxes(rig, "right", feet, 1.7))
    assert person and fraction == 1.0 and n == 20
    for height in (0.3, 3.5):  # a shadow on the ground; something far too tall
        person, fraction, _ = lone_track_is_person(cam, T, geometry, _boxes(rig, "right", feet, height))
        assert not person and fraction < 0.5


def test_clipped_boxes_test_nothing():
    rig = make_rig(n_epochs=10, seed=1)
    cam = rig.calibrations["left"].camera
    boxes = _boxes(rig, "left", np.array([[0.0, 12.0]] * 5), 0.3)
    boxes[:, 0] = 0.0  # touching the left border
    person, fraction, n = lone_track_is_person(cam, invert(rig.T_cam_world["left"]),
                                               PersonGeometry(np.eye(4), PLANE), boxes)
    assert person and n == 0 and np.isnan(fraction)
