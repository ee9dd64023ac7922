"""Stage ``track``: each camera's video through the human tracker, cameras in parallel processes.

Artifacts: ``tracks_<camera>.csv`` (docs/formats.md), ``video_<camera>.json`` (frames read, fps, size,
damage), ``tieframes_<camera>.npy``: (n, H, W) uint8 grayscale frames 0, s, 2s, ... (``TIE_FRAMES`` of
them spread over the video) that the observe stage finds tie points in, kept while the tracker decodes
them so that no stage decodes a video twice, and ``tiefeatures_<camera>.npz``: the SIFT features of the
first of them (``uv_px``, ``descriptors``; detected here, where the cameras run in parallel). Frame times
in the tracks table are the video's own (index / fps); the observe stage maps frames to the common clock
with the timestamps file.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import signal
from dataclasses import replace
from pathlib import Path

import numpy as np

from photogrammetry.config import ProjectConfig, TrackingSection
from photogrammetry.errors import InputError
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext, opencv_one_thread_for_fork, progress_bar
from photogrammetry.pipeline.tracking_knobs import apply_knobs, checked_knobs
from photogrammetry.tiepoints import detect_features
from tracking.errors import InputError as TrackingInputError
from tracking.human.tracker import HumanTrackerSettings, track_video
from tracking.human.tracks_io import write_tracks_csv
from tracking.video import Frame, VideoReader

log = logging.getLogger("stereotrack.track")
TIE_FRAMES = 8  # frames kept per camera for the observe stage's tie points


def inputs(config: ProjectConfig) -> dict[str, Path]:
    return {f"video:{name}": cam.video for name, cam in config.cameras.items()}


def settings(config: ProjectConfig) -> dict:
    return {**config.tracking.__dict__, "tie_frames": TIE_FRAMES, "tie_detector": artifacts.TIE_DETECTOR}


def tracker_settings(section: TrackingSection, source: Path | None = None) -> HumanTrackerSettings:
    """The tracker's settings from the project's [tracking] section (its other tracker settings checked:
    InputError naming ``source``, the project file, on a bad one; ``preflight`` calls this first)."""
    base = HumanTrackerSettings()
    tracks = replace(base.tracks, stop_hold_s=section.stop_hold_s, max_coast_s=section.max_coast_s)
    background = replace(base.background, scale=section.background_scale)
    knobs = checked_knobs(section.knobs, source or Path("the project file"))
    return apply_knobs(replace(base, tracks=tracks, background=background, min_area_px=section.min_area_px), knobs)


class _TieFrames:
    """``on_frame`` hook keeping the gray images of frames 0, step, ..., (TIE_FRAMES - 1) * step."""

    def __init__(self, frame_count: int, slot: int | None = None):
        self.step = max(1, frame_count // TIE_FRAMES) if frame_count > 0 else 1
        self.images: list[np.ndarray] = []
        self.slot = slot

    def __call__(self, frame: Frame, _result) -> None:
        if frame.index % self.step == 0 and len(self.images) < TIE_FRAMES:
            self.images.append(frame.gray)
        if self.slot is not None and _PROGRESS is not None:
            _PROGRESS[self.slot] = frame.index + 1  # frames done, read by the progress bar of the main process


_PROGRESS = None  # in a worker: the shared array of frames done per camera


def _worker_init(progress=None) -> None:
    """Workers ignore SIGINT: Ctrl-C reaches the main process, which stops them at once (terminate), so an
    interrupted stage leaves nothing behind and no worker prints a traceback. ``progress``: the shared
    frames-done counters."""
    global _PROGRESS
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _PROGRESS = progress


def _track_one(name: str, video: str, section: TrackingSection, out_dir: str, slot: int | None = None) -> dict:
    probe = VideoReader(video)
    probe.close()
    keep = _TieFrames(probe.info.frame_count, slot)
    table, reader = track_video(video, tracker_settings(section), on_frame=keep)
    write_tracks_csv(table, Path(out_dir) / artifacts.TRACKS.format(camera=name),
                     comments=[f"camera: {name}", f"video: {video}"])
    np.save(Path(out_dir) / artifacts.TIE_FRAMES.format(camera=name), np.array(keep.images, dtype=np.uint8).reshape(
        len(keep.images), reader.info.height_px, reader.info.width_px))
    if keep.images:
        features = detect_features(keep.images[0], artifacts.TIE_DETECTOR)
        descriptors = features.descriptors if features.descriptors is not None else np.zeros((0, 128), np.float32)
        np.savez(Path(out_dir) / artifacts.TIE_FEATURES.format(camera=name), uv_px=features.uv_px,
                 descriptors=descriptors)
    info = reader.info
    return {"camera": name, "video": video, "frames": int(reader.frames_read), "fps": info.fps,
            "width_px": info.width_px, "height_px": info.height_px, "truncated": bool(reader.truncated),
            "damage": reader.damage, "rows": len(table.frame),
            "tracks": int(len(set(table.track_id.tolist()))),
            "container_times_s": None if (pts := reader.container_times_s()) is None else pts.round(6).tolist()}


def build(ctx: StageContext, out: Path) -> dict:
    cams = ctx.config.cameras
    jobs = [(name, str(cam.video), ctx.config.tracking, str(out), k) for k, (name, cam) in enumerate(cams.items())]
    if ctx.map_jobs is not None:  # a cluster tracks the cameras (the batch runner)
        try:
            return _summary(out, ctx.map_jobs(_track_one, [job[:4] for job in jobs]))
        except TrackingInputError as exc:
            raise InputError(str(exc)) from exc
    done = multiprocessing.get_context("fork").Array("l", len(jobs), lock=False)
    bar = progress_bar(ctx, "track", _frames_announced(cams), "frames")
    # The workers run OpenCV on one thread: the cameras already fill the cores, and OpenCV's own threads only
    # added ~12 % CPU (measured on the 60 s demo, tracks identical).
    with opencv_one_thread_for_fork():
        pool = multiprocessing.Pool(min(2, len(jobs)), initializer=_worker_init, initargs=(done,))
    try:
        pending = pool.starmap_async(_track_one, jobs)
        while not pending.ready():  # the workers decode and track; meanwhile the later stages' libraries load
            ctx.idle()             # and a failed side stage (calibration) stops the run
            pending.wait(0.1)
            bar.update(sum(done) - bar.n)
        results = pending.get()
        bar.update(sum(done) - bar.n)
        pool.close()
    except TrackingInputError as exc:
        raise InputError(str(exc)) from exc
    finally:
        bar.close()
        pool.terminate()
        pool.join()
    return _summary(out, results)


def _summary(out: Path, results: list[dict]) -> dict:
    """Write each camera's video record; the stage's summary."""
    for res in results:
        (out / artifacts.VIDEO.format(camera=res["camera"])).write_text(json.dumps(res, indent=1))
        if res["truncated"]:
            log.warning("%s: video damaged after frame %d (%s); tracks kept up to there",
                        res["video"], res["frames"], res["damage"])
    counts = {r["camera"]: r["frames"] for r in results}
    if len(set(counts.values())) > 1:
        log.warning("cameras read different frame counts %s; epochs are paired by time", counts)
    return {"videos": {r["camera"]: {k: r[k] for k in ("frames", "fps", "rows", "tracks", "truncated")}
                       for r in results}}


def _frames_announced(cams) -> int | None:
    """Frames the containers announce, all cameras together (None when one does not say)."""
    total = 0
    for cam in cams.values():
        try:
            probe = VideoReader(str(cam.video))
        except (TrackingInputError, InputError):
            return None  # the worker reports the damaged video with its message
        probe.close()
        if probe.info.frame_count <= 0:
            return None
        total += probe.info.frame_count
    return total
