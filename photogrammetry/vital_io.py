"""Kitware VITAL/KWIVER scene files (MAP-Tk, TeleSculptor; the MEVA camera models): feature tracks and landmarks.

- ``frames.txt``: one image name per line; line k (1-based) is camera (frame) index k of ``tracks.txt``.
- ``tracks.txt``: ``track_id frame_index x y`` then unused fields, one observation per line; (x, y) in px,
  the same pixel convention as the KRTD cameras (the MEVA models reproject to 0.28 px median with OpenCV's).
- ``landmarks.ply``: ASCII PLY with ``x y z`` (the cameras' world frame and unit) and ``track_id``; other
  vertex properties are read as columns by name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from photogrammetry.errors import InputError


@dataclass(frozen=True)
class FeatureTracks:
    """Image observations of tracks. ``track_id``, ``frame`` (0-based index into ``frame_names``): (M,) int;
    ``uv_px``: (M, 2) px; ``frame_names``: image names of ``frames.txt``."""

    track_id: np.ndarray
    frame: np.ndarray
    uv_px: np.ndarray
    frame_names: tuple[str, ...]


def read_frames_txt(path: str | os.PathLike) -> tuple[str, ...]:
    """The image names of ``frames.txt`` in order (their stems: ``frames/G328.png`` → ``G328``)."""
    names = tuple(Path(line.strip()).stem for line in Path(path).read_text(encoding="utf-8").splitlines()
                  if line.strip())
    if not names:
        raise InputError(f"{path}: no image names")
    return names


def read_tracks_txt(path: str | os.PathLike, frame_names: tuple[str, ...]) -> FeatureTracks:
    """Read ``tracks.txt``; frame indices are 1-based into ``frame_names`` (as MEVA's) and returned 0-based.
    Raises InputError naming the line of a malformed or out-of-range observation."""
    tid, frame, uv = [], [], []
    for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        f = line.split()
        if not f or f[0].startswith("#"):
            continue
        try:
            t, k, x, y = int(f[0]), int(f[1]), float(f[2]), float(f[3])
        except (IndexError, ValueError) as exc:
            raise InputError(f"{path}, line {n}: expected 'track_id frame_index x y ...'") from exc
        if not 1 <= k <= len(frame_names):
            raise InputError(f"{path}, line {n}: frame index {k} outside 1..{len(frame_names)} of frames.txt")
        tid.append(t)
        frame.append(k - 1)
        uv.append((x, y))
    if not tid:
        raise InputError(f"{path}: no observations")
    return FeatureTracks(np.array(tid), np.array(frame), np.array(uv, dtype=float), frame_names)


def read_ply_vertices(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The vertex columns of an ASCII PLY by property name (float arrays); InputError for binary or malformed."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    if not lines or lines[0].strip() != "ply":
        raise InputError(f"{path}: not a PLY file (first line must be 'ply')")
    names, count, k = [], None, 1
    in_vertex = False
    while k < len(lines) and lines[k].strip() != "end_header":
        f = lines[k].split()
        if f[:1] == ["format"] and f[1:2] != ["ascii"]:
            raise InputError(f"{path}: {' '.join(f)}; only ASCII PLY is read")
        if f[:1] == ["element"]:
            in_vertex = f[1] == "vertex"
            if in_vertex:
                count = int(f[2])
        elif f[:1] == ["property"] and in_vertex:
            names.append(f[-1])
        k += 1
    if count is None or k == len(lines):
        raise InputError(f"{path}: PLY header without a vertex element or end_header")
    try:
        data = np.array([[float(v) for v in lines[k + 1 + i].split()[: len(names)]] for i in range(count)])
    except (IndexError, ValueError) as exc:
        raise InputError(f"{path}: {count} vertices of {len(names)} numbers expected after the header") from exc
    return {name: data[:, i] for i, name in enumerate(names)}
