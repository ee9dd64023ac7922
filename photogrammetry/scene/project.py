"""The project file of a rendered scene, built as a ``ProjectConfig`` and written by the config code.

The file is ``photogrammetry.config.config_to_toml`` of the config (no second copy of the format), so it
loads with ``load_config``; every path in it is relative to the folder, which can therefore be moved.
Sections the scene has nothing to say about (tracking, adjustment, a GNSS log when nobody carries the
antenna) are left out, so the job runs with the code's current defaults rather than frozen copies.
"""

from __future__ import annotations

from pathlib import Path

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
                  rtk_log: Path | None) -> ProjectConfig:
    """The ``ProjectConfig`` of the scene folder ``root``: each camera's video and calibration views (pixel
    pitch from its CameraSpec, mm), the stereo pairs of the first two cameras, the timestamps, the WGS84
    control points with their marks, the RTK log if any, output also in ``OUTPUT_CRS``."""
    first, second = (c.name for c in spec.cameras[:2])
    cameras = {c.name: CameraSection(video=videos[c.name], calibration=str(root / "calib" / c.name / "*.png"),
                                     pixel_pitch_mm=float(c.pixel_pitch_mm)) for c in spec.cameras}
    stereo = StereoSection(pairs_left=str(root / "calib" / "stereo" / f"{first}_*.png"),
                           pairs_right=str(root / "calib" / "stereo" / f"{second}_*.png"),
                           timestamps=root / "video" / "timestamps.csv")
    return ProjectConfig(
        source=root / "project.toml",
        project=ProjectSection(name=spec.name, output=root / "out"),
        board=BoardSection(spec=board.spec),
        cameras=cameras,
        control=ControlSection(points=root / "gcp" / "gcp_wgs84.csv", crs="EPSG:4979",
                               marks=root / "gcp" / "gcp_pixels.csv"),
        stereo=stereo,
        gnss=GnssSection(log=rtk_log) if rtk_log is not None else None,  # type: ignore[arg-type]
        output=OutputSection(crs=OUTPUT_CRS),
        tracking=None,  # type: ignore[arg-type]
        adjustment=None,  # type: ignore[arg-type]
    )


def write_project(config: ProjectConfig, description: str) -> None:
    """Write ``config`` to ``config.source`` with a one-line comment naming the scene."""
    text = f"# stereotrack project for the rendered scene {config.project.name!r}: {description}\n"
    config.source.write_text(text + config_to_toml(config), encoding="utf-8")
