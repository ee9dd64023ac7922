"""What live mode takes from a finished run of the project: the cameras, the site, and what the run learnt of it.

Live mode does not survey: the calibration (``calibrate``), the adjusted network (``adjust/poses.json``: the cameras'
poses in the local frame with their covariances), the control points and local frame (``observe``) and the
run's findings about the site (each camera's clock offset, the reference point's offset process, the target
point) come from ``stereotrack run PROJECT`` on a recording of the same cameras. Streams then only add people.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.adjustment.lens import four_coefficient_model, remove_extra_terms
from photogrammetry.adjustment.problem import AdjustmentSettings
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.observe.control import marked_person_geometry, stereo_from_poses
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.observe.targets import KnownModelError
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.pipeline.stage_adjust import trajectory_settings
from photogrammetry.points import ControlPoint
from photogrammetry.workspace import Workspace

NEEDED_STAGES = ("calibrate", "track", "observe", "adjust")


@dataclass(frozen=True)
class LiveSite:
    """The finished run's cameras and site (module docstring).

    Attributes: ``names`` the C cameras; ``calibrations`` per camera; ``models`` their working four-coefficient
    models; ``T_cam_world`` (C, 4, 4) adjusted poses (world → camera, m) and ``pose_cov`` (C, 6, 6); ``stereos``
    the pairs (first camera, camera j) from those poses; ``frame`` the local ENU frame (None when the control
    was local); ``control`` the control points in it; ``plane`` the ground plane (a, b, c) or None; ``geometry``
    the person geometry of the association; ``point`` "head" or "centroid"; ``settings`` the trajectory
    settings of the run (offset process, track heights); ``offsets_s`` each camera's clock offset (s, added to
    its frame times); ``fps`` and ``size_px`` per camera as the run read them; ``run_dir`` the run's folder;
    ``model_errors`` each pair's (first camera, camera j) gate and model error as the run measured them over the
    whole recording (``targets.KnownModelError``; None where it measured none): the site's, where a few seconds'
    window would give a noisy one (and measuring it costs half the association's time).
    """

    config: ProjectConfig
    run_dir: Path
    names: tuple[str, ...]
    calibrations: dict[str, Calibration]
    models: tuple[CameraModel, ...]
    T_cam_world: np.ndarray
    pose_cov: np.ndarray | None
    stereos: list[StereoCalibration]
    frame: LocalFrame | None
    control: list[ControlPoint]
    plane: tuple[float, float, float] | None
    geometry: PersonGeometry
    point: str
    settings: AdjustmentSettings
    offsets_s: dict[str, float]
    fps: dict[str, float]
    size_px: dict[str, tuple[int, int]]
    model_errors: tuple[KnownModelError | None, ...] = ()

    def working_pixels(self, camera: int, uv_px: np.ndarray, cov_px2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distorted pixels of ``camera`` → the working (Cal3DS2-equivalent) pixels the factors use."""
        uv, cov = remove_extra_terms(self.calibrations[self.names[camera]].camera, uv_px, cov_px2)
        return uv, 0.5 * (cov + np.swapaxes(cov, 1, 2))


def load_site(config: ProjectConfig, run_dir: Path | None = None) -> LiveSite:
    """The site of ``config``'s finished run in ``run_dir`` (default ``[project] output``). Raises InputError
    naming the folder and the command when a stage has not finished or the run was not georeferenced."""
    run_dir = Path(run_dir or config.project.output)
    workspace = Workspace(run_dir)
    missing = [s for s in NEEDED_STAGES if workspace.record(s) is None]
    if missing:
        raise InputError(f"{run_dir}: live mode needs a finished run of the project (stage(s) {', '.join(missing)} "
                         f"missing); run `stereotrack run {config.source}` on a recording of these cameras first")
    ctx = StageContext(config, workspace, show_progress=False)
    names = config.camera_names
    calibrations, _ = artifacts.calibrations(ctx)
    poses = json.loads(ctx.artifact("adjust", artifacts.POSES).read_text())
    if poses.get("frame") != "local-enu":
        raise InputError(f"{run_dir / 'adjust' / artifacts.POSES}: the run's cameras are in the {poses.get('frame')} "
                         "frame, not georeferenced; mark at least 3 non-collinear control points and rerun")
    T = np.array([poses["cameras"][n]["T_cam_world"] for n in names], dtype=float)
    cov = [poses["cameras"][n].get("pose_cov") for n in names]
    pose_cov = np.array(cov, dtype=float) if all(c is not None for c in cov) else None
    obs, control, frame = artifacts.observations(ctx)
    marks = obs.of_kind("control")
    geometry = marked_person_geometry(control, marks, calibrations[names[0]].camera) if control else PersonGeometry()
    point = artifacts.target_point(ctx)
    settings = trajectory_settings(config.adjustment, artifacts.centroid_offset(ctx), point, {})
    assoc = json.loads(ctx.artifact("observe", artifacts.ASSOCIATION).read_text())
    infos = {n: artifacts.video_info(ctx, n) for n in names}
    plane = fit_ground_plane(np.array([cp.coords for cp in control])) if len(control) >= 3 else None
    stereos = [stereo_from_poses(calibrations[names[0]], calibrations[n], T[0], T[j])
               for j, n in enumerate(names) if j > 0]
    return LiveSite(config, run_dir, names, calibrations, tuple(four_coefficient_model(calibrations[n].camera)
                                                                 for n in names),
                    T, pose_cov, stereos, frame, control, plane, geometry, point, settings,
                    clock_offsets(config, assoc), {n: float(infos[n]["fps"]) for n in names},
                    {n: (int(infos[n]["width_px"]), int(infos[n]["height_px"])) for n in names},
                    tuple(KnownModelError.from_summary((assoc.get("cameras") or {}).get(n, assoc if j == 1 else None))
                          for j, n in enumerate(names) if j > 0))


def clock_offsets(config: ProjectConfig, association: dict) -> dict[str, float]:
    """Each camera's clock offset (s): the project's ``[cameras.NAME] time_offset_s``, else the run's determined
    estimate (``association.json`` ``clocks``), else 0."""
    clocks = association.get("clocks") or {}
    out = {}
    for name, cam in config.cameras.items():
        clock = clocks.get(name) or {}
        if cam.time_offset_s is not None:
            out[name] = float(cam.time_offset_s)
        else:
            out[name] = float(clock["offset_s"]) if clock.get("determined") else 0.0
    return out
