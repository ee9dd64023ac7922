"""Stage ``observe``: everything the adjustment measures, in one ``Observations`` table, plus the local frame.

- control points → local ENU (``georef``; anchored at their mean), sanity-checked; their pixel marks;
- tracks → target epochs, left/right associated by time and epipolar geometry (``association``), of the point
  ``[adjustment] target_point`` names: the head centre (default; ``observe.head``) or the silhouette centroid;
- static background → tie points matched left↔right and followed over several frames (``tiepoints``).

Artifacts: ``observations.csv``, ``control_enu.csv`` (id, role, e, n, u, σ), ``frame.json`` (the local
frame's WGS84 origin), ``association.json``.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from pathlib import Path

import numpy as np

from georef.control_io import read_marks_csv
from georef.local_frame import LocalFrame
from georef.sanity import Finding
from photogrammetry.association import CameraTracks
from photogrammetry.atomic import atomic_write_text
from photogrammetry.calibration.swap import swap_test
from photogrammetry.camera import CameraModel, StereoCalibration
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.observe.clock_lag import clock_text
from photogrammetry.observe.control import marked_person_geometry, resected_poses, stereo_from_poses
from photogrammetry.observe.many_cameras import associate_cameras, single_camera_targets
from photogrammetry.observe.one_person import PersonGeometry
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.pipeline.site import check_site_in_output_crs, control_points_local
from photogrammetry.pipeline.timestamps import frame_times
from photogrammetry.points import ControlPoint
from photogrammetry.table_io import write_observations
from photogrammetry.tiepoints import tie_observations

log = logging.getLogger("stereotrack.observe")
TIE_SIGMA_PX = 1.0  # floor of a tie point σ: left-right SIFT correspondence error at 20° convergence (measured)
MEASURED_STATES = ("confirmed",)


def inputs(config: ProjectConfig) -> dict[str, Path]:
    files = {"timestamps": config.stereo.timestamps} if config.stereo.timestamps is not None else {}
    if config.control is not None:
        files |= {"control_points": config.control.points, "control_marks": config.control.marks}
    return files


def settings(config: ProjectConfig) -> dict:
    return {"crs": config.control.crs if config.control else None, "tie_sigma_px": TIE_SIGMA_PX,
            "target_point": config.adjustment.target_point,
            "estimate_time_offset": config.stereo.estimate_time_offset and config.stereo.timestamps is None,
            "time_offsets_s": {n: c.time_offset_s for n, c in config.cameras.items() if c.time_offset_s is not None}}


def build(ctx: StageContext, out: Path) -> dict:
    config = ctx.config
    calibrations, stereo = artifacts.calibrations(ctx)
    names = config.camera_names
    parts: list[Observations] = []
    summary: dict = {}
    control: list[ControlPoint] = []
    frame: LocalFrame | None = None
    findings: list[Finding] = []
    if config.control is not None:
        control, frame, findings = control_points_local(config, log)
        if frame is not None:  # swapped lat/lon columns put the site elsewhere: say so before adjusting
            check_site_in_output_crs(config, frame)
        marks = _control_marks(config, names, {cp.id for cp in control})
        parts.append(marks)
        summary["control"] = {"points": len(control), "marks": len(marks)}
    stereos = _pair_poses(config, names, calibrations, stereo, control, marks if control else None)
    ties = _tie_points(ctx, names, stereos)
    if stereos:
        _check_not_swapped(config, stereos[0], ties, names)  # before the targets: a swap pairs no person
    geometry = (marked_person_geometry(control, marks, calibrations[names[0]].camera) if control
                else PersonGeometry())
    targets, assoc = _targets(ctx, names, stereos, geometry, calibrations[names[0]].camera)
    parts.append(targets)
    summary["targets"] = assoc
    parts.append(ties)
    summary["tie_points"] = int(len(ties.point_ids()))
    obs = Observations.concat([p for p in parts if len(p)] or [Observations.empty(names)])
    write_observations(out / artifacts.OBSERVATIONS, obs)
    _write_control(out / artifacts.CONTROL, control)
    (out / artifacts.FRAME).write_text(json.dumps(frame.to_dict() if frame else None))
    (out / artifacts.ASSOCIATION).write_text(json.dumps(assoc, indent=1))
    artifacts.write_findings(out / artifacts.SANITY, findings)
    summary["observations"] = len(obs)
    return summary


def _control_marks(config: ProjectConfig, names: tuple[str, ...], known: set[str]) -> Observations:
    marks = read_marks_csv(config.control.marks)
    unknown_cams = sorted({m.camera for m in marks} - set(names))
    if unknown_cams:
        raise InputError(f"{config.control.marks}: camera(s) {unknown_cams} are not in [cameras] ({list(names)}); "
                         "rename them in the marks file or add a [cameras.NAME] section")
    unknown_ids = sorted({m.id for m in marks} - known)
    if unknown_ids:
        raise InputError(f"{config.control.marks}: mark(s) of {unknown_ids} have no surveyed point in "
                         f"{config.control.points}; fix the ids or add the points")
    rows = [(m.camera, m.frame, 0.0, m.id, "control", float(m.uv_px[0]), float(m.uv_px[1]), m.sigma_px)
            for m in marks]
    return Observations.from_rows(names, rows)


def _pair_poses(config: ProjectConfig, names: tuple[str, ...], calibrations: dict,
                stereo: StereoCalibration | None, control: list[ControlPoint], marks: Observations | None
                ) -> list[StereoCalibration]:
    """The relative pose of each pair (first camera, camera j), j = 1 … N − 1: the stereo calibration for the
    first two cameras when there is one, else both cameras resected on their control marks. Raises InputError
    naming the cameras that have neither."""
    resected = [j for j in range(1, len(names)) if not (j == 1 and stereo is not None)]
    for j in resected:
        pair = (names[0], names[j])
        have = {n: 0 if marks is None else int(np.sum(np.isin(marks.of_camera(n).point_id,
                                                             [cp.id for cp in control]))) for n in pair}
        short = [n for n, k in have.items() if k < 4]
        if short:
            how = "add [stereo] calibration pairs or " if j == 1 else ""
            where = config.control.marks if config.control else "[control] marks"
            raise InputError(f"{config.source}: the pose of camera {names[j]!r} relative to {names[0]!r} must come "
                             f"from >= 4 control points marked in each; {', '.join(map(repr, short))} "
                             f"{'has' if len(short) == 1 else 'have'} {min(have[n] for n in short)}: {how}"
                             f"mark more control points in {where}")
    poses = resected_poses(control, marks, calibrations, [names[0]] + [names[j] for j in resected]) if resected \
        else {}
    return [stereo if j not in resected else
            stereo_from_poses(calibrations[names[0]], calibrations[names[j]], poses[names[0]], poses[names[j]])
            for j in range(1, len(names))]


def _targets(ctx: StageContext, names: tuple[str, ...], stereos: list[StereoCalibration],
             geometry: PersonGeometry | None, reference: CameraModel) -> tuple[Observations, dict]:
    tables = artifacts.tracks(ctx)
    point = ctx.config.adjustment.target_point
    if point == "head" and any(len(t) for t in tables.values()) and not any(
            np.isfinite(t.head_px).any() for t in tables.values()):
        log.warning("the tracks tables measure no head (written before the head columns existed): using the "
                    "silhouette centroids; re-run the track stage for head points")
        point = "centroid"
    per_cam = []
    for name in names:
        table = tables[name]
        keep = np.isin(table.state.astype(str), MEASURED_STATES)
        info = artifacts.video_info(ctx, name)
        t_of_frame = frame_times(ctx.config, name, info["frames"], info["fps"], info.get("container_times_s"))
        t_of_frame = t_of_frame + (ctx.config.cameras[name].time_offset_s or 0.0)  # a known clock offset
        uv, cov = table.uv_px, table.cov_px2
        if point == "head":  # rows without a measured head (cut by the image border) measure no head centre
            keep &= np.all(np.isfinite(table.head_px), axis=1)
            uv, cov = table.head_px, table.head_cov_px2
        frames = table.frame[keep]
        per_cam.append(CameraTracks(name, frames, t_of_frame[frames], table.track_id[keep], uv[keep], cov[keep],
                                    table.bbox_xywh_px[keep]))
    stereo_cfg = ctx.config.stereo  # without timestamps each camera's times are its own frame / fps
    estimate = stereo_cfg.estimate_time_offset and stereo_cfg.timestamps is None
    if len(names) == 1:
        obs, summary = single_camera_targets(per_cam[0], geometry, point, reference)
    else:
        flags = [estimate and ctx.config.cameras[n].time_offset_s is None for n in names[1:]]
        obs, summary = associate_cameras(per_cam, stereos, geometry, point, estimate_clock=flags)
    if len(names) > 1:
        summary.setdefault("clocks", {names[1]: summary.get("clock")})
    for name, clock in (summary.get("clocks") or {}).items():
        given = ctx.config.cameras[name].time_offset_s
        if given is not None:
            log.info("%s camera clock: %+.1f ms given ([cameras.%s] time_offset_s), not estimated", name,
                     1e3 * given, name)
        _log_clock(name, clock, name in (summary.get("untimed_cameras") or ()))
    summary["rows"] = {n: int(len(c.frame)) for n, c in zip(names, per_cam)}
    one = summary.get("one_person") or {}
    if one.get("rejected_pairs") or one.get("inconsistent_epochs"):
        log.info("one-person tests: %d track pairs rejected, %d epochs split (%s)", len(one["rejected_pairs"]),
                 one["inconsistent_epochs"], one["inconsistent_reasons"])
    return obs, summary


def _log_clock(camera: str, clock: dict | None, left_out: bool = False) -> None:
    text = clock_text(clock, camera, left_out)
    if text:
        (log.warning if text.startswith("ATTENTION") else log.info)(text)


def _tie_points(ctx: StageContext, names: tuple[str, ...], stereos: list[StereoCalibration]) -> Observations:
    """Tie points of each pair (first camera, camera j) (``tiepoints``; ids ``tie<n>`` of the first pair,
    ``tie-<camera j>-<n>`` of the others)."""
    parts = [Observations.empty(names)]
    for stereo in stereos:
        pair = (stereo.left.camera.name, stereo.right.camera.name)
        frames = [artifacts.tie_frames(ctx, name) for name in pair]  # sampled by the track stage
        n = min(len(frames[0]), len(frames[1]))
        if n == 0:
            continue
        features = (artifacts.tie_features(ctx, pair[0]), artifacts.tie_features(ctx, pair[1]))
        j = names.index(pair[1])
        try:
            ties = tie_observations(frames[0][:n], frames[1][:n], camera_names=pair, min_sigma_px=TIE_SIGMA_PX,
                                    id_prefix="tie" if j == 1 else f"tie-{pair[1]}-", features=features)
        except InputError as exc:
            log.warning("no tie points of %s and %s: %s", *pair, exc)
            continue
        parts.append(ties.on_cameras(names))
    return Observations.concat(parts)


def _check_not_swapped(config: ProjectConfig, stereo: StereoCalibration, ties: Observations,
                       names: tuple[str, ...]) -> None:
    """Refuse videos that are the wrong way round for the stereo geometry (``calibration.swap``)."""
    first = ties.select(ties.frame == ties.frame.min()) if len(ties) else ties
    uv: list[dict[str, np.ndarray]] = [{}, {}]
    for cam, pid, xy in zip(first.camera.tolist(), first.point_id.tolist(), first.uv_px):
        if cam < 2:
            uv[cam][pid] = xy
    common = sorted(set(uv[0]) & set(uv[1]))
    if not common:
        return
    test = swap_test(stereo, np.array([uv[0][p] for p in common]), np.array([uv[1][p] for p in common]))
    log.info("swap test: epipolar median %.2f px as given, %.2f px exchanged; in front %.0f %% / %.0f %% (%d ties)",
             test.given_px, test.exchanged_px, 100 * test.front_given, 100 * test.front_exchanged, test.n)
    if test.swapped:
        raise InputError(f"{config.source}: {test.message(names[0], names[1])}")


def _write_control(path: Path, control: list[ControlPoint]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["id", "role", "e_m", "n_m", "u_m", "sigma_e_m", "sigma_n_m", "sigma_u_m"])
    for cp in control:
        w.writerow([cp.id, cp.role, *(repr(float(v)) for v in cp.coords), *(repr(float(v)) for v in cp.sigma_m)])
    atomic_write_text(path, buf.getvalue())
