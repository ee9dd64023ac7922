"""The adjustment's settings, its validated problem statement and its result (frozen values)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint, Trajectory

MODES = ("two-stage", "joint")
ROBUST = ("none", "huber", "cauchy")
INTRINSICS = ("fixed", "prior")
HEIGHT_PRIOR_ON = ("single", "all")
TARGET_ID = re.compile(r"^trk(-?\d+)@")


@dataclass(frozen=True)
class AdjustmentSettings:
    """How to adjust (every field has a unit in its name or is a choice).

    Attributes:
        mode: ``"two-stage"`` (network of cameras, control and tie points first, then the trajectory with the
            cameras frozen and their covariance propagated) or ``"joint"`` (the network and every epoch in one
            graph; with a motion prior the cameras of that graph without it, then the trajectory with it through
            them: ``trajectory.solve_joint``).
        robust: robust kernel of the image observations, ``"none" | "huber" | "cauchy"``.
        robust_k: kernel width on the norm of an observation's whitened 2D residual; 2.45 = √χ²₂(0.95), so
            95 % of clean observations keep full weight (1.345, the 1D choice, would down-weight 40 % of them).
        intrinsics: ``"fixed"`` (calibration held) or ``"prior"`` (self-calibration under priors from the
            calibration σ; k3 and higher stay fixed).
        motion_prior_sigma_a_m_s2: σ of the mean acceleration between consecutive epochs (m/s²) of a
            constant-velocity prior; None disables it.
        motion_max_gap_s: epochs further apart than this break the motion-prior chain (s).
        offset_sigma_m: σ per axis (m) of the time-correlated silhouette-centroid offset of each camera (a
            first-order Gauss–Markov process, ``photogrammetry.observe.centroid_offset``); None: no offset.
        offset_tau_s: its correlation time (s).
        reference_bias_sigma_m: σ per horizontal axis (m) of a constant offset of each camera's measured point over
            a track (the reference point's asymmetry, seen from each camera's side); None: none.
        height_prior_m: height of the tracked reference point above the ground surface fitted to the control
            points (m); None disables the height prior.
        height_prior_sigma_m: σ of that height (m).
        height_prior_on: ``"single"`` (only epochs seen by one camera) or ``"all"``.
        track_height_prior_m: ``(mean, σ)`` (m) of the tracked point's height above the ground plane as a
            property of each person: one height variable per track under this prior, every epoch's point at
            that height ± ``track_height_epoch_sigma_m`` (the person's shape in the graph, ``factors.
            add_track_heights``); None: no such variables. Needs the ground plane.
        track_height_epoch_sigma_m: how far (m) one epoch's point may sit from its track's height (the head
            bobs by about ±2.5 cm in the gait cycle and posture changes: 0.03 m).
        track_height_priors_m: track id → ``(mean, σ)`` (m) of that track's height measured beforehand (one view's
            metrology over the ground plane, ``photogrammetry.observe.track_height``): replaces
            ``track_height_prior_m`` for those tracks, which are then never held (``track_heights.held_tracks``);
            needs ``track_height_prior_m``. None or empty: none.
        stereo_baseline_prior: tie the two cameras' relative pose to the stereo calibration (needs ``stereo``).
        stereo_sigma_rad, stereo_sigma_m: σ of that prior when the calibration has no ``std``.
        max_iterations: Levenberg–Marquardt iteration limit.
        relative_tolerance: LM relative error decrease that stops the iterations.
        snooping_alpha: significance level of the data-snooping test per observation.
        max_snooping_rounds: rounds of (flag, remove, re-solve) in the network.
        min_control_spread_m: control points whose second principal spread is below this are collinear (m).
        covariances: compute per-epoch covariances.
    """

    mode: str = "two-stage"
    robust: str = "huber"
    robust_k: float = 2.45
    intrinsics: str = "fixed"
    motion_prior_sigma_a_m_s2: float | None = None
    motion_max_gap_s: float = 1.0
    offset_sigma_m: float | None = None
    offset_tau_s: float = 1.0
    reference_bias_sigma_m: float | None = None
    height_prior_m: float | None = None
    height_prior_sigma_m: float = 0.1
    height_prior_on: str = "single"
    track_height_prior_m: tuple[float, float] | None = None
    track_height_epoch_sigma_m: float = 0.03
    track_height_priors_m: Mapping[int, tuple[float, float]] | None = None
    stereo_baseline_prior: bool = False
    stereo_sigma_rad: float = 1e-3
    stereo_sigma_m: float = 5e-3
    max_iterations: int = 100
    relative_tolerance: float = 1e-6
    snooping_alpha: float = 0.001
    max_snooping_rounds: int = 10
    min_control_spread_m: float = 0.05
    covariances: bool = True

    def __post_init__(self) -> None:
        for name, allowed in (("mode", MODES), ("robust", ROBUST), ("intrinsics", INTRINSICS),
                              ("height_prior_on", HEIGHT_PRIOR_ON)):
            if getattr(self, name) not in allowed:
                raise InputError(f"AdjustmentSettings.{name}: expected one of {allowed}, got {getattr(self, name)!r}")
        positive = ("robust_k", "height_prior_sigma_m", "stereo_sigma_rad", "stereo_sigma_m", "relative_tolerance",
                    "motion_max_gap_s", "min_control_spread_m", "offset_tau_s", "track_height_epoch_sigma_m")
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"AdjustmentSettings.{name} must be > 0, got {getattr(self, name)!r}")
        if self.motion_prior_sigma_a_m_s2 is not None and not self.motion_prior_sigma_a_m_s2 > 0:
            raise InputError("AdjustmentSettings.motion_prior_sigma_a_m_s2 must be > 0 or None")
        if self.track_height_prior_m is not None and not (len(self.track_height_prior_m) == 2
                                                          and self.track_height_prior_m[1] > 0):
            raise InputError("AdjustmentSettings.track_height_prior_m must be (mean, sigma > 0) or None")
        if self.track_height_priors_m:
            object.__setattr__(self, "track_height_priors_m", _track_priors(self.track_height_priors_m,
                                                                            self.track_height_prior_m))
        if self.reference_bias_sigma_m is not None and not self.reference_bias_sigma_m >= 0:
            raise InputError("AdjustmentSettings.reference_bias_sigma_m must be >= 0 or None")
        if self.offset_sigma_m is not None and not self.offset_sigma_m >= 0:
            raise InputError("AdjustmentSettings.offset_sigma_m must be >= 0 or None")
        if not 0 < self.snooping_alpha < 1:
            raise InputError(f"AdjustmentSettings.snooping_alpha must be in (0, 1), got {self.snooping_alpha}")
        if self.max_iterations < 1 or self.max_snooping_rounds < 0:
            raise InputError("AdjustmentSettings: max_iterations >= 1 and max_snooping_rounds >= 0 required")


def _track_priors(priors: Mapping, default: tuple[float, float] | None) -> dict[int, tuple[float, float]]:
    """``track_height_priors_m`` as {int: (float, float)}; InputError naming the bad entry."""
    if default is None:
        raise InputError("AdjustmentSettings.track_height_priors_m needs track_height_prior_m (the track height "
                         "variables they are priors of)")
    out = {}
    for track, value in priors.items():
        try:
            mean, sigma = (float(v) for v in value)
            key = int(track)
        except (TypeError, ValueError):
            raise InputError(f"AdjustmentSettings.track_height_priors_m[{track!r}]: expected (mean_m, sigma_m), "
                             f"got {value!r}") from None
        if not (np.isfinite(mean) and sigma > 0 and np.isfinite(sigma)):
            raise InputError(f"AdjustmentSettings.track_height_priors_m[{track!r}]: mean must be finite and sigma "
                             f"> 0, got {value!r}")
        out[key] = (mean, sigma)
    return out


@dataclass(frozen=True)
class Epochs:
    """The target landmarks: one per (track, epoch) point id.

    Attributes:
        point_id: (E,) ids (``"trk<id>@..."``); track_id, t_s, frame: (E,) per epoch; n_views: (E,) cameras.
    """

    point_id: np.ndarray
    track_id: np.ndarray
    t_s: np.ndarray
    frame: np.ndarray
    n_views: np.ndarray


@dataclass(frozen=True)
class Problem:
    """A validated adjustment problem, everything in the working (Cal3DS2-equivalent) pixel space.

    Attributes:
        camera_names: C names; ``models``: their four-coefficient CameraModels; ``calibrations``: the inputs.
        observations: the working observations (k3+ removed, covariances propagated).
        control_points: points with role control/check that some camera observed, local ENU.
        T_cam_world0: (C, 4, 4) initial poses.
        gauge: ``"control"`` or ``"stereo"``; frame_label: ``"local-enu"`` or ``"stereo-left"``.
        ground_plane: (a, b, c) of ``u = a e + b n + c`` or None.
        epochs: the target epochs; settings; stereo; warnings raised while building.
    """

    camera_names: tuple[str, ...]
    models: tuple[CameraModel, ...]
    calibrations: tuple[Calibration, ...]
    observations: Observations
    control_points: tuple[ControlPoint, ...]
    T_cam_world0: np.ndarray
    gauge: str
    frame_label: str
    ground_plane: tuple[float, float, float] | None
    epochs: Epochs
    settings: AdjustmentSettings
    stereo: StereoCalibration | None
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class AdjustmentResult:
    """What the adjustment produced.

    Attributes:
        camera_names: C names.
        T_cam_world: (C, 4, 4) adjusted poses (map world → camera).
        pose_cov: (C, 6, 6) covariance of each pose in GTSAM's Pose3 tangent space of ``T_world_cam``
            (rotation rad then translation m, both in the camera frame).
        point_ids, point_role: (M,) ids and roles (``control``, ``check``, ``tie``) of the static points.
        point_xyz_m, point_cov_m2: (M, 3) adjusted coordinates and (M, 3, 3) covariances (frame below).
        point_residual_m: (M, 3) adjusted − surveyed (NaN for tie points).
        trajectories: one ``Trajectory`` per track (frame ``frame_label``).
        epochs_left_out: point ids of target epochs not solved (seen by one camera without priors).
        flagged: observations flagged as blunders, each a dict (camera, point_id, kind, frame, test, ...).
        qc: JSON-ready quality-control summary.
        frame_label: ``"local-enu"`` (georeferenced) or ``"stereo-left"`` (not georeferenced).
        warnings: human-readable warnings.
    """

    camera_names: tuple[str, ...]
    T_cam_world: np.ndarray
    pose_cov: np.ndarray
    point_ids: np.ndarray
    point_role: np.ndarray
    point_xyz_m: np.ndarray
    point_cov_m2: np.ndarray
    point_residual_m: np.ndarray
    trajectories: tuple[Trajectory, ...]
    epochs_left_out: tuple[str, ...]
    flagged: tuple[dict[str, Any], ...]
    qc: dict[str, Any] = field(default_factory=dict)
    frame_label: str = "local-enu"
    warnings: tuple[str, ...] = ()

    def trajectory(self, track_id: int) -> Trajectory:
        for tr in self.trajectories:
            if tr.track_id == track_id:
                return tr
        raise InputError(f"no trajectory for track {track_id}; have {[t.track_id for t in self.trajectories]}")


def parse_epochs(obs: Observations) -> Epochs:
    """Target epochs of an Observations table; raises InputError on ids not following ``trk<id>@...``."""
    tgt = obs.of_kind("target")
    ids = tgt.point_ids()
    pos = {p: i for i, p in enumerate(ids.tolist())}
    idx = np.array([pos[p] for p in tgt.point_id.tolist()], dtype=np.int64)
    track = np.empty(len(ids), dtype=np.int64)
    for i, pid in enumerate(ids.tolist()):
        m = TARGET_ID.match(pid)
        if m is None:
            raise InputError(f"target point id {pid!r} does not follow 'trk<track_id>@<epoch>' (see association.py)")
        track[i] = int(m.group(1))
    t = np.zeros(len(ids))
    np.add.at(t, idx, tgt.t_s)
    n_views = np.bincount(idx, minlength=len(ids))
    frame = np.full(len(ids), -1, dtype=np.int64)
    frame[idx[::-1]] = tgt.frame[::-1]
    cams = np.zeros((len(ids), len(obs.camera_names)), dtype=bool)
    cams[idx, tgt.camera] = True
    return Epochs(ids, track, t / np.maximum(n_views, 1), frame, cams.sum(axis=1))
