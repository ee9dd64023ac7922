"""The project file: one TOML file per job, loaded into frozen, validated dataclasses.

Every section is a frozen dataclass whose fields carry their unit in the name or the comment. Unknown
keys, wrong types and missing files are an ``InputError`` that names the file, the key and what was
expected. Relative paths resolve against the project file's folder.
"""

from __future__ import annotations

import dataclasses
import glob
import tomllib
import types
import typing
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from photogrammetry.errors import InputError

CALIBRATION_FILE_SUFFIXES = (".json", ".yml", ".yaml", ".toml", ".txt")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mkv", ".mov", ".mjpg", ".mjpeg", ".webm", ".m4v")


@dataclass(frozen=True)
class ProjectSection:
    name: str  # job name, used in reports
    output: Path  # folder for every artifact and report (created if missing)


@dataclass(frozen=True)
class BoardSection:
    spec: str  # e.g. "chessboard:9x6:80mm" (inner corners and square size)
    skip_missing: bool = False  # skip (and log) calibration images where the board is not found


@dataclass(frozen=True)
class CameraSection:
    video: Path  # the camera's video file
    calibration: str  # image glob, a calibration video, or a calibration file (.json/.yml/...)
    pixel_pitch_mm: float | None = None  # sensor pixel pitch, for photogrammetric units (c, x0, y0 in mm)
    time_offset_s: float | None = None  # known clock offset: this camera exposes that much after its frame times
    # (s, against the first camera); used as is, not estimated; None = estimated without [stereo] timestamps

    def calibration_kind(self) -> str:
        """``"file"``, ``"video"`` or ``"images"``: what ``calibration`` names."""
        suffix = Path(self.calibration).suffix.lower()
        if suffix in CALIBRATION_FILE_SUFFIXES:
            return "file"
        if suffix in VIDEO_SUFFIXES:
            return "video"
        return "images"

    def calibration_images(self) -> list[Path]:
        """Sorted image paths matched by the calibration glob."""
        return sorted(Path(p) for p in glob.glob(self.calibration))


@dataclass(frozen=True)
class StereoSection:
    pairs_left: str | None = None  # glob of the left images of synchronized pairs seen by the installed rig
    pairs_right: str | None = None  # glob of the matching right images (same count, same order)
    timestamps: Path | None = None  # CSV frame,t_left,t_right in seconds; default: frame / fps
    estimate_time_offset: bool = True  # without timestamps: estimate the right camera's clock offset from the
    #   people both cameras see (false: the cameras are genlocked)


@dataclass(frozen=True)
class ControlSection:
    points: Path  # surveyed points: id + coordinates + sigma + role (control|check)
    crs: str  # CRS of the coordinates, e.g. "EPSG:4979", "EPSG:2100", or "local-enu"
    marks: Path  # pixel marks: id,camera,u,v[,frame]


@dataclass(frozen=True)
class GnssSection:
    log: Path | None = None  # NMEA, RTKLIB .pos, CSV or GPX log of an antenna on the target
    antenna_height_m: float | None = None  # antenna above the tracked reference point; None = estimate
    video_start_utc: str | None = None  # ISO time of video t = 0 (e.g. "2026-05-04T10:15:00Z"); narrows the search
    max_clock_offset_s: float = 30.0  # with video_start_utc: the clock offset is searched within ± this (s)
    antenna_forward_m: float = 0.0  # antenna ahead of the tracked point along the direction of motion (m)
    antenna_left_m: float = 0.0  # antenna left of the tracked point, seen in the direction of motion (m)
    antenna_horizontal_sigma_m: float = 0.1  # how well those two are known (m); the clock estimate needs them
    clock_offset_s: float | None = None  # known t_log - t_video (s): used as is, no estimation; None = estimate
    position_bias_sigma_m: float | None = None  # horizontal agreement of trajectory and log apart from the lever
    #   arm (georeferencing), 1-σ m; None = unknown (the clock then rests on changes of speed and direction only)
    gpx_track: str | None = None  # the <trk> name of a GPX log holding several loggers


@dataclass(frozen=True)
class OutputSection:
    crs: str | None = None  # optional extra output CRS (e.g. "EPSG:2100"); WGS84 is always written


@dataclass(frozen=True)
class TrackingSection:
    stop_hold_s: float = 30.0  # how long a person who stops stays a target (s)
    max_coast_s: float = 1.5  # time without detection before a confirmed track is lost (s)
    min_area_px: float = 144.0  # smallest silhouette (full-resolution px²); the tracker's derived default
    background_scale: int = 4  # background model runs at 1/scale of the video size (power of two)
    knobs: tuple = ()  # every other tracker setting: (dotted path, value) (photogrammetry.pipeline.tracking_knobs)


@dataclass(frozen=True)
class AdjustmentSection:
    mode: str = "two-stage"  # "two-stage" (fixed network, then trajectory) or "joint"
    robust: str = "huber"  # "huber", "cauchy" or "none"
    robust_k: float = 2.45  # robust kernel threshold on the whitened 2D residual norm (σ units)
    motion_sigma_mps2: float | None = 0.5  # constant-velocity prior, acceleration σ (m/s²); None = off
    height_prior: bool = True  # ground-height prior (measured from two-camera epochs) for one-camera epochs
    single_view_max_s: float | None = 0.5  # keep 1-camera epochs only this close to a 2-camera epoch (s); None = all
    single_view_max_sigma_m: float | None = None  # drop one-camera epochs whose horizontal σ exceeds this (m)
    height_m: float | None = None  # reference-point height above the ground; None = measured from 2-view epochs
    intrinsics: str = "fixed"  # "fixed" or "prior" (self-calibration under priors from the calibration σ)
    scale_by_sigma0: bool = True  # a σ0 above its χ² interval scales the trajectory covariances by σ0²; false: kept
    target_point: str = "head"  # "head" (the head centre, from the silhouette top) or "centroid" (silhouette)


@dataclass(frozen=True)
class ProjectConfig:
    """A whole job, as read from ``source`` (the project file)."""

    source: Path
    project: ProjectSection
    board: BoardSection
    cameras: dict[str, CameraSection]
    control: ControlSection | None = None
    stereo: StereoSection = field(default_factory=StereoSection)
    gnss: GnssSection = field(default_factory=GnssSection)
    output: OutputSection = field(default_factory=OutputSection)
    tracking: TrackingSection = field(default_factory=TrackingSection)
    adjustment: AdjustmentSection = field(default_factory=AdjustmentSection)

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(self.cameras)


_SECTIONS: dict[str, type] = {
    "project": ProjectSection,
    "board": BoardSection,
    "control": ControlSection,
    "stereo": StereoSection,
    "gnss": GnssSection,
    "output": OutputSection,
    "tracking": TrackingSection,
    "adjustment": AdjustmentSection,
}
_REQUIRED_SECTIONS = ("project", "board", "cameras")
_POSITIVE = {("gnss", "antenna_horizontal_sigma_m"), ("gnss", "max_clock_offset_s"),
             ("gnss", "position_bias_sigma_m")}
_CHOICES = {
    ("adjustment", "mode"): ("two-stage", "joint"),
    ("adjustment", "robust"): ("huber", "cauchy", "none"),
    ("adjustment", "intrinsics"): ("fixed", "prior"),
    ("adjustment", "target_point"): ("head", "centroid"),
}


def load_config(path: str | Path, *, require_marks: bool = True) -> ProjectConfig:
    """Read and validate a project file. Raises InputError naming the file and key on any problem.

    ``require_marks``: False for the marking page, which writes the ``[control] marks`` file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: project file not found (create one with `stereotrack init DIR`)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML ({exc}); fix the syntax") from exc
    return config_from_dict(data, path, require_marks=require_marks)


def config_from_dict(data: dict[str, Any], source: Path, *, require_marks: bool = True) -> ProjectConfig:
    """Validate an already-parsed project table; paths resolve against ``source``'s folder."""
    source = Path(source).resolve()
    base = source.parent
    known = set(_SECTIONS) | {"cameras"}
    for key in data:
        if key not in known:
            raise InputError(f"{source}: unknown section [{key}]; expected one of {sorted(known)}")
    for key in _REQUIRED_SECTIONS:
        if key not in data:
            raise InputError(f"{source}: missing section [{key}]; add it (`stereotrack init DIR` writes a template)")
    sections = {name: (_build_tracking if name == "tracking" else partial(_build, cls))(data[name], source, name, base)
                for name, cls in _SECTIONS.items() if name in data}
    cams_table = data["cameras"]
    if not isinstance(cams_table, dict) or not cams_table:
        raise InputError(f"{source}: [cameras] must hold one table per camera, e.g. [cameras.left]")
    cameras = {}
    for cam_name, table in cams_table.items():
        cameras[cam_name] = _build(CameraSection, table, source, f"cameras.{cam_name}", base)
    config = ProjectConfig(source=source, cameras=cameras, **sections)
    _check_files(config, require_marks)
    return config


def _build_tracking(table: Any, source: Path, section: str, base: Path) -> TrackingSection:
    """[tracking]: the section's own keys, and every other key or sub-table kept as (dotted path, value) for the
    tracker's own settings (checked against them by ``photogrammetry.pipeline.tracking_knobs``)."""
    if not isinstance(table, dict):
        raise InputError(f"{source}: [{section}] must be a table, got {type(table).__name__}")
    own = {f.name for f in dataclasses.fields(TrackingSection)} - {"knobs"}
    known = _build(TrackingSection, {k: v for k, v in table.items() if k in own}, source, section, base)

    def flat(prefix: str, sub: dict) -> list[tuple[str, Any]]:
        return [pair for k, v in sub.items()
                for pair in (flat(f"{prefix}{k}.", v) if isinstance(v, dict) else [(prefix + k, v)])]

    return dataclasses.replace(known, knobs=tuple(flat("", {k: v for k, v in table.items() if k not in own})))


def _build(cls: type, table: Any, source: Path, section: str, base: Path):
    if not isinstance(table, dict):
        raise InputError(f"{source}: [{section}] must be a table, got {type(table).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in fields:
            raise InputError(f"{source}: unknown key '{key}' in [{section}]; expected one of {sorted(fields)}")
    values = {}
    for name, f in fields.items():
        if name not in table:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise InputError(f"{source}: [{section}] is missing the key '{name}'; add it "
                                 "(`stereotrack init DIR` writes a commented template)")
            continue
        values[name] = coerce_value(table[name], hints[name], source, section, name, base)
        if (section, name) in _POSITIVE and values[name] <= 0:
            raise InputError(f"{source}: [{section}] {name} = {values[name]!r}; it must be positive")
        choices = _CHOICES.get((section, name))
        if choices and values[name] not in choices:
            raise InputError(f"{source}: [{section}] {name} = {values[name]!r}; expected one of {choices}")
    return cls(**values)


def coerce_value(value: Any, hint: Any, source: Path, section: str, key: str, base: Path) -> Any:
    """A TOML value as the type ``hint`` (str, Path resolved against ``base``, bool, int, float, optional);
    InputError naming ``source``, ``[section]`` and ``key`` otherwise."""
    optional = False
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        optional, hint = True, args[0]
    if optional and value in ("", None):
        return None

    def wrong(expected: str) -> InputError:
        return InputError(
            f"{source}: [{section}] {key} must be {expected}, got {type(value).__name__} {value!r}"
        )

    if hint is Path:
        if not isinstance(value, str) or not value:
            raise wrong("a path string")
        return _resolve(value, base)
    if hint is str:
        if not isinstance(value, str):
            raise wrong("a string")
        if key in ("calibration", "pairs_left", "pairs_right"):
            return str(_resolve(value, base))
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise wrong("true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong("an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise wrong("a number")
        if value != value:
            raise wrong("a finite number")
        return float(value)
    raise TypeError(f"config field type {hint!r} is not supported")  # programming error, not user input


def _resolve(value: str, base: Path) -> Path:
    path = Path(value).expanduser()
    return path if path.is_absolute() else base / path


def _check_files(config: ProjectConfig, require_marks: bool = True) -> None:
    src = config.source

    def need(path: Path | None, section: str, key: str, what: str) -> None:
        if path is not None and not path.exists():
            raise InputError(f"{src}: [{section}] {key} = {path}: {what} not found (check the path)")

    for name, cam in config.cameras.items():
        need(cam.video, f"cameras.{name}", "video", "video file")
        if cam.calibration_kind() == "images":
            if not cam.calibration_images():
                raise InputError(
                    f"{src}: [cameras.{name}] calibration = {cam.calibration}: no image matches this glob; "
                    "check the folder and the pattern"
                )
        else:
            need(Path(cam.calibration), f"cameras.{name}", "calibration", "calibration file/video")
    if config.control is not None:
        need(config.control.points, "control", "points", "control-point file")
        if require_marks and not config.control.marks.exists():
            raise InputError(f"{src}: [control] marks = {config.control.marks}: pixel-marks file not found (check "
                             f"the path, or mark the points: stereotrack mark {src})")
    need(config.stereo.timestamps, "stereo", "timestamps", "timestamps file")
    need(config.gnss.log, "gnss", "log", "GNSS log")
    for key in ("pairs_left", "pairs_right"):
        pattern = getattr(config.stereo, key)
        if pattern is not None and not glob.glob(pattern):
            raise InputError(f"{src}: [stereo] {key} = {pattern}: no image matches this glob; "
                             "check the folder and the pattern")
    if (config.stereo.pairs_left is None) != (config.stereo.pairs_right is None):
        raise InputError(f"{src}: [stereo] needs both pairs_left and pairs_right, or neither")
    if config.stereo.pairs_left is not None and len(config.cameras) < 2:
        raise InputError(f"{src}: [stereo] calibration pairs relate the first two cameras, but [cameras] has one; "
                         "remove pairs_left / pairs_right or add the second camera")
    if config.stereo.pairs_left is not None:
        n_left, n_right = len(glob.glob(config.stereo.pairs_left)), len(glob.glob(config.stereo.pairs_right))
        if n_left != n_right:
            raise InputError(f"{src}: [stereo] pairs_left matches {n_left} images but pairs_right {n_right}; "
                             "give the same number of synchronized pairs, in the same order")


def config_to_toml(config: ProjectConfig) -> str:
    """Serialise a config back to TOML (paths written relative to the project file's folder when inside it)."""
    base = config.source.parent
    lines: list[str] = []

    def emit(header: str, obj: Any) -> None:
        lines.append(f"[{header}]")
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if value is None or f.name == "knobs":
                continue
            lines.append(f"{f.name} = {_toml_value(value, base)}")
        lines.append("")
        if header == "tracking":
            emit_knobs(obj.knobs)

    def emit_knobs(pairs: tuple) -> None:
        groups: dict[str, list[str]] = {}
        for path, value in pairs:
            table, _, key = path.rpartition(".")
            groups.setdefault(table, []).append(f"{key} = {_toml_value(value, base)}")
        if "" in groups:  # top-level tracker settings belong to the [tracking] table just written
            lines[-1:-1] = groups.pop("")
        for table, entries in groups.items():
            lines.extend([f"[tracking.{table}]", *entries, ""])

    emit("project", config.project)
    emit("board", config.board)
    for name, cam in config.cameras.items():
        emit(f"cameras.{name}", cam)
    for section in ("stereo", "control", "gnss", "output", "tracking", "adjustment"):
        value = getattr(config, section)
        if value is not None:
            emit(section, value)
    return "\n".join(lines)


def _toml_value(value: Any, base: Path) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    text = str(value)
    if isinstance(value, Path) or (isinstance(value, str) and Path(value).is_absolute()):
        try:
            text = str(Path(value).relative_to(base))
        except ValueError:
            text = str(value)
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
