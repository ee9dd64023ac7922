"""The project file of a rendered scene, built as a ``ProjectConfig`` and written by the config code.

The file is ``photogrammetry.config.config_to_toml`` of the config (no second copy of the format), so it
loads with ``load_config``; every path in it is relative to the folder, which can therefore be moved.
The file states only what the scene knows: every other key and section (tracking, adjustment, GNSS
settings, a GNSS log when nobody carries the antenna) is None in the written config, which
``config_to_toml`` leaves out, so a job runs with the code's current defaults rather than frozen copies.
The config built here is therefore for writing; ``load_config`` of the file gives the runnable one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from photogrammetry.config import (
    BoardSection,
    CameraSection,
    ControlSection,
    GnssSection,
    OutputSection,
    ProjectConfig,
    ProjectSection,
    StereoSection,
    config_to_toml,
)
from photogrammetry.scene.calib_views import BoardSpec
from photogrammetry.scene.spec import SceneSpec

OUTPUT_CRS = "EPSG:2100"


def scene_project(root: Path, spec: SceneSpec, board: BoardSpec, videos: dict[str, Path],
                  rtk_log: Path | None, pair: tuple[str, ...], timestamps: bool = True) -> ProjectConfig:
    """The ``ProjectConfig`` of the scene folder ``root``: each camera's video and calibration views (pixel
    pitch from its CameraSpec, mm), the stereo pairs of the cameras ``pair`` (the first two; none for a
    single camera), the timestamps file when the recorder stamped the frames (``timestamps``; without it
    the pipeline estimates the cameras' clock offsets), the WGS84 control points with their marks, the
    RTK log if any, output also in ``OUTPUT_CRS``. A ``[stereo]`` section with nothing to say is left out.
    Calibration views where the detector misses the board are skipped and logged (``skip_missing``), as a
    user would run a real set: steep or small views of a rendered board fail like real ones."""
    cameras = {c.name: _stated(CameraSection, video=videos[c.name], calibration=str(root / "calib" / c.name / "*.png"),
                               pixel_pitch_mm=float(c.pixel_pitch_mm)) for c in spec.cameras}
    given: dict[str, Any] = {}
    if pair:
        given |= {f"pairs_{side}": str(root / "calib" / "stereo" / f"{cam}_*.png")
                  for side, cam in zip(("left", "right"), pair)}
    if timestamps:
        given["timestamps"] = root / "video" / "timestamps.csv"
    stereo = _stated(StereoSection, **given) if given else None
    return ProjectConfig(
        source=root / "project.toml",
        project=_stated(ProjectSection, name=spec.name, output=root / "out"),
        board=_stated(BoardSection, spec=board.spec, skip_missing=True),
        cameras=cameras,
        control=_stated(ControlSection, points=root / "gcp" / "gcp_wgs84.csv", crs="EPSG:4979",
                        marks=root / "gcp" / "gcp_pixels.csv"),
        stereo=stereo,
        gnss=_stated(GnssSection, log=rtk_log) if rtk_log is not None else None,
        output=_stated(OutputSection, crs=OUTPUT_CRS),
        tracking=None,
        adjustment=None,
    )


def _stated(section: type, **given: Any) -> Any:
    """A config section holding ``given`` and None for every other field (left out of the file)."""
    return section(**{f.name: given.get(f.name) for f in dataclasses.fields(section)})


def write_project(config: ProjectConfig, description: str) -> None:
    """Write ``config`` to ``config.source`` with a one-line comment naming the scene."""
    text = f"# stereotrack project for the rendered scene {config.project.name!r}: {description}\n"
    config.source.write_text(text + config_to_toml(config), encoding="utf-8")
