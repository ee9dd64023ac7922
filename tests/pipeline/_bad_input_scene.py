"""The bad-input tests' scene and job: a small rendered scene, its project table with absolute paths, a case's
folder (``Job``) and the snapshot that shows a failed run left every artifact as it was."""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.scene import cached_render
from tracking.video import iter_frames

PATH_KEYS = ("output", "video", "calibration", "pairs_left", "pairs_right", "timestamps", "points", "marks", "log")
REPO = Path(__file__).resolve().parents[2]


def render_scene() -> Path:
    """The small scene every bad-input case breaks (rendered once, cached)."""
    return Path(cached_render("paper-track2", 1, 5.0, supersample=1, size=(640, 480)).root).resolve()


def base_project(scene: Path) -> dict:
    """The scene's project table with every path absolute (and views without a detectable board skipped)."""
    data = tomllib.loads((scene / "project.toml").read_text())

    def resolve(table: dict) -> None:
        for key, value in table.items():
            if isinstance(value, dict):
                resolve(value)
            elif key in PATH_KEYS and isinstance(value, str):
                table[key] = str(scene / value)

    resolve(data)
    data["board"]["skip_missing"] = True
    return data


def dump_toml(data: dict) -> str:
    lines: list[str] = []

    def emit(header: str, table: dict) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if scalars or not any(isinstance(v, dict) for v in table.values()):
            lines.append(f"[{header}]")
            lines.extend(f"{k} = {json.dumps(v)}" for k, v in scalars.items())
        for k, v in table.items():
            if isinstance(v, dict):
                emit(f"{header}.{k}", v)

    for key, table in data.items():
        emit(key, table)
    return "\n".join(lines) + "\n"


def snapshot(out: Path) -> dict[str, str]:
    """SHA-256 of every file in ``out`` (the appended log file aside)."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file() and p.name != "stereotrack.log"}


@dataclass
class Job:
    """One case's folder, project table and run arguments, as the breaking function leaves them."""

    scene: Path
    folder: Path
    project: dict
    out: Path
    args: list[str]

    def put(self, rel: str, data: bytes | str) -> Path:
        path = self.folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data.encode() if isinstance(data, str) else data)
        return path

    def scene_text(self, rel: str) -> str:
        return (self.scene / rel).read_text()

    def edit(self, rel: str, change: Callable[[str], str]) -> str:
        """Write a changed copy of the scene file ``rel`` into the case folder; returns its path."""
        return str(self.put(rel, change(self.scene_text(rel))))

    def rows(self, rel: str, keep: Callable[[list[str]], list[str] | None]) -> str:
        """Copy of a CSV with each data row mapped through ``keep`` (None drops it)."""
        out = []
        header_seen = False
        for line in self.scene_text(rel).splitlines():
            if line.startswith("#") or not header_seen:
                header_seen = header_seen or not line.startswith("#")
                out.append(line)
                continue
            row = keep(line.split(","))
            if row is not None:
                out.append(",".join(row))
        return str(self.put(rel, "\n".join(out) + "\n"))


RNG_BYTES = np.random.default_rng(8).integers(0, 256, 200_000, dtype=np.uint8).tobytes()


def video_copy(job: Job, camera: str, frames: slice, fps: float) -> str:
    """Re-encode ``frames`` of the scene's video of ``camera`` at ``fps`` into the case folder."""
    images = [f.image for f in iter_frames(job.scene / "video" / f"{camera}.avi")]
    path = job.folder / "video" / f"{camera}.avi"
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    for img in images[frames]:
        writer.write(img)
    writer.release()
    return str(path)


def camera_change(camera: str, key: str, value) -> Callable[[Job], None]:
    """A change setting ``[cameras.camera] key`` to ``value`` (or ``value(job)``)."""
    def change(job: Job) -> None:
        job.project["cameras"][camera][key] = value(job) if callable(value) else value
    return change
