"""Frame epochs on the common clock: the project's timestamps file, the container's presentation times, or
frame / fps."""

from __future__ import annotations

import csv
import logging

import numpy as np

from georef._text import split_header
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError

log = logging.getLogger("stereotrack.observe")

FPS_TOLERANCE = 0.2  # relative disagreement allowed between the file's median frame interval and 1 / fps


def frame_times(config: ProjectConfig, camera: str, n_frames: int, fps: float,
                container_times_s: list[float] | None = None) -> np.ndarray:
    """(n_frames,) epoch of each frame of ``camera`` in seconds.

    With ``[stereo] timestamps`` (CSV ``frame,t_<camera>,...``) the file's times are used and must cover
    every frame read, increase strictly and agree with ``fps`` (median interval within ``FPS_TOLERANCE``, so a
    file of another recording is caught). Without it, the container's presentation times where the track stage
    found them differing from frame / fps (``container_times_s``, seconds from the first frame: a variable frame
    rate, or frames the recorder dropped, leaving the gap in its timestamps); else ``frame / fps``. Each camera's
    times start at its first frame either way: the offsets between cameras stay to be given or estimated. Raises
    InputError naming the file.
    """
    path = config.stereo.timestamps
    if path is None:
        if container_times_s is not None and len(container_times_s) == n_frames:
            gaps = int(np.sum(np.diff(container_times_s) > 1.5 / fps)) if fps > 0 else 0
            log.info("%s: frame times from the container (variable rate; %d gaps over 1.5 frame intervals)",
                     config.cameras[camera].video, gaps)
            return np.asarray(container_times_s, float)
        if not fps > 0:
            raise InputError(f"{config.cameras[camera].video}: the video has no frame rate; give [stereo] timestamps")
        return np.arange(n_frames) / fps
    column = f"t_{camera}"
    with path.open(encoding="utf-8", newline="") as handle:
        lines = [line for line in handle if line.strip() and not line.startswith("#")]
    delimiter = split_header(lines[0])[1] if lines else ","  # a semicolon or tab export reads the same
    rows = [[f.strip() for f in r] for r in csv.reader(lines, delimiter=delimiter) if r]
    if not rows or "frame" not in rows[0] or column not in rows[0]:
        raise InputError(f"{path}: needs a header with 'frame' and '{column}' (frame,t_left,t_right in seconds)")
    i_frame, i_t = rows[0].index("frame"), rows[0].index(column)
    times = np.full(n_frames, np.nan)
    for line, row in enumerate(rows[1:], start=2):
        try:
            frame, t = int(row[i_frame]), float(row[i_t])
        except (ValueError, IndexError) as exc:
            raise InputError(f"{path}, line {line}: expected an integer frame and a time in seconds") from exc
        if not np.isfinite(t):
            raise InputError(f"{path}, line {line}: time is not a finite number")
        if 0 <= frame < n_frames:
            times[frame] = t
    missing = np.flatnonzero(np.isnan(times))
    if len(missing):
        raise InputError(f"{path}: no time for {len(missing)} of the {n_frames} frames of camera {camera!r} "
                         f"(first: frame {missing[0]}); the file must list every frame of the video")
    bad = np.flatnonzero(np.diff(times) <= 0)
    if len(bad):
        raise InputError(f"{path}: times of camera {camera!r} must increase strictly with the frame number "
                         f"(frame {bad[0] + 1} is not after frame {bad[0]}); fix or remove those rows")
    if n_frames > 2 and fps > 0:
        interval_s = float(np.median(np.diff(times)))
        if abs(interval_s * fps - 1.0) > FPS_TOLERANCE:
            raise InputError(f"{path}: camera {camera!r} frames are {interval_s:.4g} s apart here but its video "
                             f"{config.cameras[camera].video.name} runs at {fps:.4g} fps; check that this file "
                             "belongs to that video (or fix the video's frame rate)")
    return times
