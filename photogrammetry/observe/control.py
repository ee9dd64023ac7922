"""What the control points tell the target observations: the cameras' relative pose by resection (without a
stereo calibration) and the one-person tests' ground plane and left-camera pose."""

from __future__ import annotations

import logging

import numpy as np

from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.observe.targets import person_geometry
from photogrammetry.points import ControlPoint
from photogrammetry.resection import resect

log = logging.getLogger("stereotrack.observe")


def marked_person_geometry(control: list[ControlPoint], marks: Observations,
                           reference: CameraModel) -> PersonGeometry:
    """The one-person tests' world from the reference (first, "left") camera's control marks
    (``targets.person_geometry``)."""
    xyz = {cp.id: cp.coords for cp in control}
    m = marks.of_camera(reference.name)
    m = m.select(np.isin(m.point_id, list(xyz)))
    return person_geometry(reference, np.array([cp.coords for cp in control]),
                           np.array([xyz[p] for p in m.point_id]).reshape(-1, 3), m.uv_px)


def resected_poses(control: list[ControlPoint], marks: Observations, calibrations: dict[str, Calibration],
                   names: list[str]) -> dict[str, np.ndarray]:
    """Camera name → T_cam_world (local ENU, m) of each of ``names`` resected once on its control marks."""
    xyz = {cp.id: cp.coords for cp in control}
    poses = {}
    for name in names:
        m = marks.of_camera(name)
        T, rms = resect(calibrations[name].camera, np.array([xyz[p] for p in m.point_id]), m.uv_px)
        log.info("camera %s resected on %d control marks, RMS %.2f px", name, len(m), rms)
        poses[name] = T
    return poses


def stereo_from_poses(first: Calibration, other: Calibration, T_first_world: np.ndarray,
                      T_other_world: np.ndarray) -> StereoCalibration:
    """The relative pose of two resected cameras as a StereoCalibration (``first`` its left camera), when no
    stereo calibration relates them; rms of the pair is not known (0)."""
    T_rl = T_other_world @ np.linalg.inv(T_first_world)
    return StereoCalibration(first, other, T_rl[:3, :3], T_rl[:3, 3], rms_px=0.0)
