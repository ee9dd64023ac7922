"""What the marking page shows and writes: a project's cameras, control points and marks, and a run's review.

Every coordinate the page exchanges is a pixel of a camera's shown frame (distorted, origin at the top-left
pixel's centre, u right, v down: OpenCV's convention, as the marks file), or a local ENU coordinate (m) of the
job's local frame (``photogrammetry.pipeline.site.control_points_local``: anchored at the control points' mean,
as every stage's outputs). Nothing is written but by ``save`` (the marks CSV, atomically, in the format
``georef.control_io.read_marks_csv`` reads) and ``save_boxes``, and never outside the project's folder.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from georef.control_io import read_control_csv, read_marks_csv
from photogrammetry.atomic import atomic_write_text
from photogrammetry.calibration.io_json import load_calibration
from photogrammetry.camera import CameraModel
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.marking.predict import marks_needed, predict_points
from photogrammetry.marking.refine import refine_click
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.site import control_points_local
from photogrammetry.table_io import read_observations, read_trajectories

log = logging.getLogger("stereotrack.mark")

MEDIAN_FRAMES = 15  # frames of the temporal median shown (the empty scene where people move)
DEFAULT_SIGMA_PX = 0.5  # σ written for a manual mark (a click at the zoom a user marks at)
REFINED_SIGMA_PX = 0.2  # σ written for a refined target centre
TRAJECTORY_POINTS = 400  # trajectory epochs drawn in the review (evenly chosen)


@dataclass(frozen=True)
class CameraView:
    """One camera as the page shows it: the frame (BGR uint8 and PNG bytes), its grey image and its calibration."""

    name: str
    image: np.ndarray
    png: bytes
    gray: np.ndarray
    camera: CameraModel | None

    @property
    def size_wh(self) -> tuple[int, int]:
        return int(self.image.shape[1]), int(self.image.shape[0])


def shown_frame(video: Path, frame: int | None) -> np.ndarray:
    """(H, W, 3) uint8: frame ``frame`` of the video, or the temporal median of ``MEDIAN_FRAMES`` frames."""
    from tracking.human.background import median_of_video
    from tracking.video import iter_frames

    if frame is None:
        return median_of_video(video, MEDIAN_FRAMES)
    for f in iter_frames(video, start=frame):
        return f.image
    raise InputError(f"{video}: no frame {frame} (the video is shorter); give a smaller --frame")


def camera_view(name: str, image: np.ndarray, camera: CameraModel | None) -> CameraView:
    ok, png = cv2.imencode(".png", image)
    if not ok:
        raise InputError(f"camera {name!r}: the frame could not be encoded as PNG")
    return CameraView(name, image, png.tobytes(), cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), camera)


class MarkingSession:
    """A project's marking state (module docstring). ``output``: the run folder (default the project's)."""

    def __init__(self, config: ProjectConfig, output: Path | None = None, frame: int | None = None):
        if config.control is None:
            raise InputError(f"{config.source}: no [control] section; add points, crs and marks (the marks file is "
                             "what this page writes)")
        self.config = config
        self.project_dir = config.source.parent.resolve()
        self.output = Path(output).resolve() if output is not None else Path(config.project.output).resolve()
        self.marks_path = Path(config.control.marks).resolve()
        points, _, _ = control_points_local(config, log)
        self.points = {p.id: p for p in points}
        self.surveyed = {p.id: p for p in read_control_csv(config.control.points, config.control.crs)}
        self.views: dict[str, CameraView] = {}
        for name, section in config.cameras.items():
            cal = self.output / "calibrate" / artifacts.CALIBRATION.format(camera=name)
            camera = load_calibration(cal).camera if cal.is_file() else None
            self.views[name] = camera_view(name, shown_frame(section.video, frame), camera)
        self.marks = self._read_marks()

    def _read_marks(self) -> list[dict]:
        if not self.marks_path.is_file():
            return []
        return [{"id": m.id, "camera": m.camera, "u": float(m.uv_px[0]), "v": float(m.uv_px[1]),
                 "sigma_px": m.sigma_px, "frame": m.frame} for m in read_marks_csv(self.marks_path, DEFAULT_SIGMA_PX)]

    def state(self) -> dict:
        """The page's starting state: cameras, points (local ENU m), saved marks, where they are written."""
        return {
            "project": self.config.project.name,
            "cameras": [{"name": v.name, "width": v.size_wh[0], "height": v.size_wh[1],
                         "calibrated": v.camera is not None, "marks_needed": marks_needed(v.camera is not None)}
                        for v in self.views.values()],
            "points": [{"id": p.id, "role": p.role, "enu_m": [float(x) for x in p.coords],
                        "surveyed": [float(x) for x in self.surveyed[p.id].coords], "crs": self.surveyed[p.id].crs}
                       for p in self.points.values()],
            "marks": self.marks,
            "marks_file": str(self.marks_path.relative_to(self.project_dir))
            if self.marks_path.is_relative_to(self.project_dir) else str(self.marks_path),
            "mode": "marks",
            "review": self.review_available(),
            "refined_sigma_px": REFINED_SIGMA_PX,
            "manual_sigma_px": DEFAULT_SIGMA_PX,
        }

    def view(self, camera: str) -> CameraView:
        if camera not in self.views:
            raise InputError(f"no camera {camera!r} in {self.config.source}; cameras: {', '.join(self.views)}")
        return self.views[camera]

    def check_inside(self, camera: str, u: float, v: float) -> None:
        """Refuse a pixel outside camera ``camera``'s image (InputError)."""
        w, h = self.view(camera).size_wh
        if not (np.isfinite(u) and np.isfinite(v) and -0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5):
            raise InputError(f"({u:.1f}, {v:.1f}) px is outside camera {camera!r}'s image ({w}×{h}): not marked")

    def refine(self, camera: str, u: float, v: float) -> dict:
        self.check_inside(camera, u, v)
        return refine_click(self.view(camera).gray, u, v).to_dict()

    def predict(self, camera: str, marks: list[dict]) -> dict:
        """Where camera ``camera``'s points should be, from ``marks`` (its marks so far: id, u, v, sigma_px)."""
        view = self.view(camera)
        mine = {m["id"]: (float(m["u"]), float(m["v"])) for m in marks if m["id"] in self.points}
        sigma = {m["id"]: float(m.get("sigma_px", DEFAULT_SIGMA_PX)) for m in marks}
        xyz = {i: p.coords for i, p in self.points.items()}
        pred = predict_points(xyz, mine, sigma, view.size_wh, view.camera)
        if pred is None:
            return {"needed": marks_needed(view.camera is not None), "have": len(mine)}
        return pred.to_dict()

    def save(self, marks: list[dict], path: str | None = None) -> Path:
        """Write ``marks`` (id, camera, u, v, sigma_px[, frame]) to the marks file (or ``path``, relative to the
        project folder), atomically; refuses unknown ids or cameras, pixels outside the image, a path outside
        the project folder. Returns the path written."""
        target = self.marks_path if path is None else (self.project_dir / path).resolve()
        if not target.is_relative_to(self.project_dir):
            raise InputError(f"{path}: outside the project folder {self.project_dir}; marks are written inside it")
        rows = []
        for m in marks:
            if m.get("id") not in self.points:
                raise InputError(f"mark of {m.get('id')!r}: no such control point in {self.config.control.points}")
            u, v, sigma = float(m["u"]), float(m["v"]), float(m.get("sigma_px", DEFAULT_SIGMA_PX))
            self.check_inside(m.get("camera"), u, v)
            if not sigma > 0:
                raise InputError(f"mark of {m['id']!r} in {m['camera']!r}: sigma_px must be > 0")
            rows.append((m["id"], m["camera"], u, v, int(m.get("frame", -1)), sigma))
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(["id", "camera", "u", "v", "frame", "sigma_px"])
        for i, cam, u, v, frame, sigma in sorted(rows, key=lambda r: (r[1], r[0])):
            writer.writerow([i, cam, f"{u:.3f}", f"{v:.3f}", frame, f"{sigma:.3f}"])
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(target, buf.getvalue())
        self.marks = [{"id": r[0], "camera": r[1], "u": r[2], "v": r[3], "frame": r[4], "sigma_px": r[5]}
                      for r in rows] if target == self.marks_path else self.marks
        log.info("%d marks written to %s", len(rows), target)
        return target

    def review_available(self) -> bool:
        return all((self.output / "adjust" / name).is_file() for name in (artifacts.POSES, artifacts.POINTS)) and \
            (self.output / "observe" / artifacts.OBSERVATIONS).is_file()

    def review(self) -> dict:
        """A finished run's adjustment over the frames: per camera each mark's residual (px: mark − the adjusted
        point through the adjusted camera) and the trajectory's image; the plan view's cameras, points and
        trajectory (local ENU m); the points' 3D residuals (adjusted − surveyed, m)."""
        if not self.review_available():
            return {"available": False, "why": f"no finished run in {self.output} (run `stereotrack run` first)"}
        poses = json.loads((self.output / "adjust" / artifacts.POSES).read_text(encoding="utf-8"))["cameras"]
        with (self.output / "adjust" / artifacts.POINTS).open(encoding="utf-8") as handle:
            points = {r["id"]: r for r in csv.DictReader(handle)}
        obs = read_observations(self.output / "observe" / artifacts.OBSERVATIONS)
        traj_path = self.output / "adjust" / artifacts.TRAJECTORY_LOCAL
        traj = np.concatenate([t.xyz_m for t in read_trajectories(traj_path)]) if traj_path.is_file() else \
            np.zeros((0, 3))
        if len(traj) > TRAJECTORY_POINTS:
            traj = traj[np.linspace(0, len(traj) - 1, TRAJECTORY_POINTS).astype(int)]
        cameras = {}
        for c, name in enumerate(obs.camera_names):
            view = self.views.get(name)
            if view is None or view.camera is None or name not in poses:
                continue
            T = np.array(poses[name]["T_cam_world"], float)
            rows = np.flatnonzero((obs.camera == c) & np.isin(obs.kind, ("control", "check")))
            residuals = []
            for r in rows.tolist():
                pid = str(obs.point_id[r])
                if pid not in points:
                    continue
                X = np.array([[float(points[pid][k]) for k in ("e_m", "n_m", "u_m")]])
                proj = _project(view.camera, T, X)[0]
                residuals.append({"id": pid, "role": points[pid]["role"], "u": float(obs.uv_px[r, 0]),
                                  "v": float(obs.uv_px[r, 1]), "du": float(obs.uv_px[r, 0] - proj[0]),
                                  "dv": float(obs.uv_px[r, 1] - proj[1])})
            cameras[name] = {"residuals": residuals, "trajectory_px": _project(view.camera, T, traj).tolist()
                             if len(traj) else [], "centre_m": poses[name]["centre_m"]}
        plan_points = [{"id": i, "role": r["role"], "e": float(r["e_m"]), "n": float(r["n_m"]),
                        "de_m": _float(r.get("de_m")), "dn_m": _float(r.get("dn_m")), "du_m": _float(r.get("du_m"))}
                       for i, r in points.items() if r["role"] in ("control", "check")]
        return {"available": True, "cameras": cameras, "points": plan_points, "trajectory_en_m": traj[:, :2].tolist()}


class BoxSession:
    """The page's box mode: draw eval-trackers' initial boxes on one frame of a video (``--start``'s), written
    to ``out`` (x, y, w, h px, one line per object: ``stereotrack eval-trackers VIDEO --bbox @FILE``)."""

    def __init__(self, video: Path, frame: int, out: Path):
        self.video, self.frame = Path(video), frame
        self.out = Path(out).resolve()
        self.shown = camera_view(self.video.stem, shown_frame(self.video, frame), None)

    def state(self) -> dict:
        w, h = self.shown.size_wh
        return {"mode": "box", "video": str(self.video), "frame": self.frame, "out": str(self.out),
                "cameras": [{"name": self.shown.name, "width": w, "height": h, "calibrated": False}]}

    def view(self, camera: str) -> CameraView:
        return self.shown

    def review(self) -> dict:
        return {"available": False, "why": "box mode draws boxes for eval-trackers; there is no run to review"}

    def save_boxes(self, boxes: list[list[float]]) -> Path:
        """Write the boxes atomically; each must lie inside the frame and be at least 1 px each way."""
        w_img, h_img = self.shown.size_wh
        lines = []
        for box in boxes:
            x, y, w, h = (round(float(b)) for b in box)
            if not (w >= 1 and h >= 1 and x >= 0 and y >= 0 and x + w <= w_img and y + h <= h_img):
                raise InputError(f"box {box}: not inside the {w_img}×{h_img} frame with width and height >= 1 px")
            lines.append(f"{x},{y},{w},{h}")
        if not lines:
            raise InputError("no box drawn: drag one over the object first")
        atomic_write_text(self.out, "\n".join(lines) + "\n")
        return self.out


def _float(text) -> float | None:
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _project(camera: CameraModel, T_cam_world: np.ndarray, X: np.ndarray) -> np.ndarray:
    rvec, _ = cv2.Rodrigues(T_cam_world[:3, :3])
    proj, _ = cv2.projectPoints(np.ascontiguousarray(X, float).reshape(-1, 1, 3), rvec, T_cam_world[:3, 3],
                                camera.K, camera.dist)
    return proj.reshape(-1, 2)
