"""aniposelib camera-group TOML: ``[cam_N]`` tables with ``name``, ``size``, ``matrix``, ``distortions``,
``rotation`` (Rodrigues, rad) and ``translation`` of world → camera, ``[metadata]``.

aniposelib writes the translations in the unit of the calibration board and does not record it; a
``[metadata] units`` string (which ``stereotrack calibrate --export anipose`` writes) is taken as the world
unit, else it is None. The camera is chosen by its ``name`` or by its table name (``cam_0``).
"""

from __future__ import annotations

import json
import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from photogrammetry.atomic import atomic_write_text
from photogrammetry.camera import CameraModel
from photogrammetry.cameras_io import PosedCamera
from photogrammetry.errors import InputError
from photogrammetry.poses import T_cam_world_from_rvec_tvec, rvec_tvec_from_T_cam_world


def read_anipose(name: str, path: str | os.PathLike) -> PosedCamera:
    """Camera ``name`` of an aniposelib TOML; InputError naming the file and the table."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            doc = tomllib.load(handle)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from exc
    tables = {k: v for k, v in doc.items() if k.startswith("cam_") and isinstance(v, dict)}
    chosen = [k for k, v in tables.items() if str(v.get("name", k)) == name] or [k for k in tables if k == name]
    if not chosen:
        known = [str(v.get("name", k)) for k, v in tables.items()]
        raise InputError(f"{path}: no camera {name!r} among the [cam_N] tables (names: {', '.join(known) or 'none'})")
    key = chosen[0]
    c = tables[key]
    unit = (doc.get("metadata") or {}).get("units")
    try:
        camera = CameraModel(name, int(c["size"][0]), int(c["size"][1]), c["matrix"], np.ravel(c["distortions"]))
        T = T_cam_world_from_rvec_tvec(np.ravel(c["rotation"]), np.ravel(c["translation"]))
        return PosedCamera(camera, T, None if unit is None else str(unit), None, f"{path} [{key}]")
    except KeyError as exc:
        raise InputError(f"{path}: [{key}] lacks {exc.args[0]!r} (aniposelib writes name, size, matrix, "
                         "distortions, rotation, translation)") from exc
    except (InputError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{path}: [{key}]: {exc}") from exc


def write_anipose(path: str | os.PathLike, cameras: Sequence[PosedCamera], units: str | None = None) -> None:
    """Write the cameras as an aniposelib TOML (``cam_0`` ...), ``[metadata] units`` when given; atomic."""

    def lst(values) -> str:
        return "[" + ", ".join(repr(float(v)) for v in np.ravel(values)) + "]"

    blocks = []
    for k, posed in enumerate(cameras):
        cam = posed.camera
        rvec, tvec = rvec_tvec_from_T_cam_world(posed.T_cam_world)
        blocks.append("\n".join([
            f"[cam_{k}]", f"name = {json.dumps(cam.name)}", f"size = [{cam.width_px}, {cam.height_px}]",
            "matrix = [" + ", ".join(lst(row) for row in cam.K) + "]", f"distortions = {lst(cam.dist)}",
            f"rotation = {lst(rvec)}", f"translation = {lst(tvec)}"]))
    meta = ["[metadata]", "adjusted = false"] + ([f"units = {json.dumps(units)}"] if units else [])
    atomic_write_text(path, "\n\n".join(blocks + ["\n".join(meta)]) + "\n")
