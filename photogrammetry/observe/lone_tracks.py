"""Is a track that only one camera sees a person? Its body height, measured over the ground plane from its box.

No second view tests such a track, so a shadow, a light pool or a moving branch that the tracker confirmed
would reach the trajectory through the height prior alone. One view still measures a height: the ray through the
box's bottom centre meets the ground plane of the control points at the feet; the ray through the top centre,
followed to the feet's horizontal position, gives the head's height above them (single-view metrology over a
known plane). A person's height lies in ``PersonGeometry.body_height_m``; its σ comes from the box edges
(``box_edge_sigma_px`` per edge plus ``box_rel_sigma`` of the box height, as in the one-person tests). A row
is consistent when the height lies within ``LONE_K_SIGMA`` σ of the band; a box touching the image border is
clipped and tests nothing, nor does a row whose feet ray does not reach the ground in front of the camera. A
track is a person when at least ``min_consistent_fraction`` of its testable rows are consistent (a track with
none testable is kept: nothing says it is not).
"""

from __future__ import annotations

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.observe.jumps import ground_points
from photogrammetry.observe.one_person import PersonGeometry

LONE_K_SIGMA = 3.0


def box_body_height_m(camera: CameraModel, T_world_cam: np.ndarray, plane: tuple[float, float, float],
                      box_xywh_px: np.ndarray) -> np.ndarray:
    """(N,) height (m) of the box's top above the ground point under its bottom centre, NaN where the feet ray
    misses the ground in front of the camera. World = the control points' frame (local ENU, m)."""
    box = np.asarray(box_xywh_px, dtype=float).reshape(-1, 4)
    cx = box[:, 0] + 0.5 * box[:, 2]
    a, b, c = plane
    feet = ground_points(camera, T_world_cam, plane, np.column_stack([cx, box[:, 1] + box[:, 3]]), 0.0)
    top, s, _ = ray_above(camera, T_world_cam, np.column_stack([cx, box[:, 1]]), feet)
    height = top[:, 2] - (a * feet[:, 0] + b * feet[:, 1] + c)
    return np.where(s > 0, height, np.nan)


def ray_above(camera: CameraModel, T_world_cam: np.ndarray, top_px: np.ndarray, ground_m: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each pixel's ray followed to where it passes horizontally over ``ground_m`` (N, 2; world e, n): the
    (N, 3) points there, the (N,) ray parameters (> 0: in front of the camera) and the (N, 3) ray directions
    (world, per unit depth). NaN where the ray is vertical."""
    R, C = T_world_cam[:3, :3], T_world_cam[:3, 3]
    d = np.column_stack([camera.normalized_from_pixels(np.asarray(top_px, float).reshape(-1, 2)),
                         np.ones(len(ground_m))]) @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sum((ground_m - C[:2]) * d[:, :2], axis=1) / np.sum(d[:, :2] ** 2, axis=1)
    return C + s[:, None] * d, s, d


def clipped_boxes(box_xywh_px: np.ndarray, camera: CameraModel, border_px: float) -> np.ndarray:
    """(N,) whether each box lies within ``border_px`` of the image border: its top or bottom may not be the
    person's."""
    box, m = np.asarray(box_xywh_px, dtype=float).reshape(-1, 4), border_px
    return ((box[:, 0] <= m) | (box[:, 1] <= m) | (box[:, 0] + box[:, 2] >= camera.width_px - m)
            | (box[:, 1] + box[:, 3] >= camera.height_px - m))


def lone_track_is_person(camera: CameraModel, T_world_cam: np.ndarray, geometry: PersonGeometry,
                         box_xywh_px: np.ndarray) -> tuple[bool, float, int]:
    """(is a person, consistent fraction, testable rows) of one track's boxes (module docstring)."""
    box = np.asarray(box_xywh_px, dtype=float).reshape(-1, 4)
    clipped = clipped_boxes(box, camera, geometry.border_px)
    H = box_body_height_m(camera, T_world_cam, geometry.ground_plane, box)
    testable = ~clipped & np.isfinite(H) & (box[:, 3] > 0)
    if not testable.any():
        return True, float("nan"), 0
    H, h = H[testable], box[testable, 3]
    sigma = np.abs(H) * np.hypot(np.sqrt(2.0) * geometry.box_edge_sigma_px / h, geometry.box_rel_sigma)
    lo, hi = geometry.body_height_m
    outside = np.maximum(lo - H, 0.0) + np.maximum(H - hi, 0.0)
    fraction = float(np.mean(outside <= LONE_K_SIGMA * sigma))
    return fraction >= geometry.min_consistent_fraction, fraction, int(testable.sum())


def lone_track_records(tracks, camera: CameraModel, T_world_cam: np.ndarray, geometry: PersonGeometry,
                       skip: set[int] = frozenset()) -> list[dict]:
    """One record per track of ``tracks`` (``association.CameraTracks`` with boxes) not in ``skip``: camera,
    track, rows, testable rows, consistent fraction and whether it is a person (``lone_track_is_person``)."""
    records = []
    for tid in np.unique(tracks.track_id).tolist():
        if tid in skip:
            continue
        rows = tracks.track_id == tid
        person, fraction, n = lone_track_is_person(camera, T_world_cam, geometry, tracks.box_xywh_px[rows])
        records.append({"camera": tracks.camera, "track": int(tid), "rows": int(rows.sum()), "testable": n,
                        "consistent_fraction": fraction, "person": person})
    return records
