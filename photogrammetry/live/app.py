"""``stereotrack live``'s whole job: streams in, positions out (stdout JSON lines and the page), artifacts on stop.

Order of work: the finished run's site (``site.load_site``: refused in one line when there is none), the trackers
started as the batch's (``camera_tracker``), everything imported and warmed before the first frame
(no first-epoch stall), then the loop of ``session.LiveTracker`` over ``streams.StreamSet`` until every stream ends
or Ctrl-C. Each epoch is one JSON line on stdout (``message``) and one update of the page. On stop: the
positions (``positions.jsonl``), what the streams did (``live.json``: frames, gaps and frames lost, latency),
the run's artifacts from the live estimates (``finish.write_live_run``), and the batch re-run of the recorded
frames with the comparison (``comparison.json``).

Recording: each camera's frames as received, lossless (HuffYUV AVI, ~0.7 MB a 1024×768 frame: ~40 MB per camera
per 10 fps minute), written by its own thread, with the frames' stream times (``recorded/<camera>_times.csv``);
``record=False`` keeps nothing and skips the batch comparison.
"""

from __future__ import annotations

import json
import logging
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.atomic import atomic_write_text
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.live import finish
from photogrammetry.live.session import EpochUpdate, LiveTracker
from photogrammetry.live.site import LiveSite, load_site
from photogrammetry.live.streams import StreamFrame, StreamSet, redact
from photogrammetry.poses import camera_centre_m
from tracking.human.tracker import HumanTracker

log = logging.getLogger("stereotrack.live")
RECORD_FOURCC = "HFYU"  # lossless: the batch re-run sees the very pixels the live trackers saw
OVERLAY_WIDTH_PX = 480
OVERLAY_EVERY_S = 0.2  # overlays refreshed at most 5 times a second
TRAIL_S = 30.0  # the page draws each person's last 30 s


@dataclass
class LiveOptions:
    """How to run: ``sources`` camera → file or URL (default: the project's videos); ``realtime`` plays files at
    their frame rate; ``page`` serves the live page on ``port``; ``record`` keeps the frames (and then ``batch``
    re-runs the pipeline on them); ``window_s`` the association window, ``lag_s`` the smoother's lag (s)."""

    sources: dict[str, str] = field(default_factory=dict)
    realtime: bool = True
    page: bool = True
    port: int = 0
    token: str | None = None  # the page's token (None: a random one, printed in its URL)
    record: bool = True
    batch: bool = True
    window_s: float = 4.0
    lag_s: float = 2.0
    emit: bool = True  # JSON lines on stdout
    duration_s: float | None = None  # stop after this long (s); None: at the end of every stream or Ctrl-C


def run_live(config: ProjectConfig, out: Path, options: LiveOptions, run_dir: Path | None = None) -> dict:
    """The module docstring's job; returns the summary written to ``live.json``."""
    site = load_site(config, run_dir)
    sources = {n: options.sources.get(n, str(config.cameras[n].video)) for n in site.names}
    unknown = sorted(set(options.sources) - set(site.names))
    if unknown:
        raise InputError(f"live --source: camera(s) {unknown} are not in {config.source} [cameras] "
                         f"({', '.join(site.names)})")
    urls = [n for n, s in sources.items() if "://" in s]
    if urls:  # a URL's frames are timed by their arrival here: the recorded files' clock offsets do not apply
        log.info("camera(s) %s timed by arrival (no timestamps in the stream): the run's clock offsets not applied",
                 ", ".join(urls))
        site = replace(site, offsets_s={n: (0.0 if n in urls else o) for n, o in site.offsets_s.items()})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tracker = _tracker(site, options)
    streams = StreamSet(sources, realtime=options.realtime, fps=site.fps)
    page = _page(site, options) if options.page else None
    recorder = Recorder(out / "recorded", site) if options.record else None
    positions: list[dict] = []
    latencies: list[float] = []
    overlay_due = [0.0]

    def on_frame(item: StreamFrame) -> None:
        if recorder is not None:
            recorder.put(item)
        if page is not None and time.monotonic() >= overlay_due[0] and item.camera == site.names[-1]:
            overlay_due[0] = time.monotonic() + OVERLAY_EVERY_S
            for name in site.names:  # the boxes of each camera's last tracked frame
                image = item.image if name == item.camera else tracker.last_image(name)
                if image is not None:
                    page.set_overlay(name, overlay_jpeg(image, tracker.cams[name].boxes))

    def on_update(update: EpochUpdate) -> None:
        msg = message(site, update)
        latencies.append(msg["latency_ms"])
        positions.append(msg)
        if options.emit:
            sys.stdout.write(json.dumps(msg) + "\n")
            sys.stdout.flush()
        if page is not None:
            page.publish({**msg, "overlays": list(site.names)})

    started = time.monotonic()
    busy_s = 0.0  # time spent tracking, associating and estimating (the rest is waiting for frames)
    interrupted = False
    streams.start()
    try:
        with CtrlC() as ctrl_c:
            for item in streams.items(stop_when=ctrl_c.requested):
                if ctrl_c.requested.is_set() and not interrupted:
                    interrupted = True
                    log.warning("stopped (Ctrl-C): writing what was estimated so far (again: queued frames left out)")
                if options.duration_s is not None and time.monotonic() - started >= options.duration_s:
                    streams.stop()  # the frames already read are still tracked: their ends come after them
                t0 = time.perf_counter()
                if isinstance(item, StreamFrame):
                    on_frame(item)
                for update in tracker.push(item):
                    on_update(update)
                busy_s += time.perf_counter() - t0
    except KeyboardInterrupt:  # the second Ctrl-C: wherever the loop was
        interrupted = True
        log.warning("stopped at once (Ctrl-C twice): the frames still queued left out")
        streams.stop()
    finally:
        if recorder is not None:
            recorder.close()
        if page is not None:
            page.stop()
    summary = {"sources": {n: redact(s) for n, s in sources.items()}, "streams": streams.summary(),
               "epochs": tracker.epochs_done, "positions": sum(len(m["positions"]) for m in positions),
               "interrupted": interrupted, "wall_s": time.monotonic() - started, "busy_s": busy_s,
               "run": str(site.run_dir), "latency_ms": _stats(latencies), "window_s": options.window_s,
               "lag_s": options.lag_s}
    atomic_write_text(out / "positions.jsonl", "".join(json.dumps(m) + "\n" for m in positions))
    trajectories = finish.trajectories_of(tracker.estimator.final(), site.fps[site.names[0]], site.point)
    if trajectories:
        finish.write_live_run(site, out, trajectories)
    else:
        log.warning("no person was estimated live: no artifacts of the trajectory written")
    if recorder is not None and options.batch and trajectories:
        log.info("batch re-run on the recorded frames (%s)", out / "batch")
        batch = finish.rerun_batch(site, recorder.paths, recorder.timestamps, out / "batch")
        summary["comparison"] = finish.compare(trajectories, batch)
        finish.write_comparison(out / "comparison.json", summary["comparison"])
    atomic_write_text(out / "live.json", json.dumps(summary, indent=1, default=str))
    return summary


class CtrlC:
    """Within it, Ctrl-C (SIGINT) is a request that the loop reads between two items (``requested``), not a
    ``KeyboardInterrupt`` raised wherever the main thread is: one raised inside a ``queue.Queue``'s or a logging
    handler's lock, or between two updates of the estimator, can leave that lock held or that state half-updated,
    and the run then hangs in its finish instead of writing it. A second Ctrl-C raises ``KeyboardInterrupt`` at
    once. Outside the main thread (where no signal is delivered) it changes nothing."""

    def __init__(self):
        self.requested = threading.Event()
        self._previous = None

    def __enter__(self) -> CtrlC:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        return self

    def _on_sigint(self, signum, frame) -> None:
        if self.requested.is_set():
            raise KeyboardInterrupt
        self.requested.set()

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _tracker(site: LiveSite, options: LiveOptions) -> LiveTracker:
    from photogrammetry.pipeline.stage_track import tracker_settings

    settings = tracker_settings(site.config.tracking, site.config.source)
    tracker = LiveTracker(site, {n: camera_tracker(site, n, settings) for n in site.names},
                          window_s=options.window_s, lag_s=options.lag_s)
    tracker.warm_up()
    return tracker


def camera_tracker(site: LiveSite, name: str, settings) -> HumanTracker:
    """Camera ``name``'s tracker, started as the batch tracker starts on the project's own video of that (fixed)
    camera (``tracking.human.tracker.prepared_tracker``): the background bootstrapped from it, its samples as the
    decoder gives them (as the live frames come, and as the batch re-run reads the lossless recording), and the
    expected person size learnt over its first seconds. Without that video (or of another size than the stream):
    a fresh tracker that learns both from the stream."""
    from tracking.human.bootstrap import bootstrap_background
    from tracking.human.tracker import prepared_tracker

    video = site.config.cameras[name].video
    w, h = site.size_px[name]
    if Path(video).is_file():
        try:
            background = (bootstrap_background(video, settings.bootstrap_frames, settings.bootstrap_span_s,
                                               decoded=True) if settings.bootstrap_frames > 0 else None)
            if background is None or background.shape[1::-1] == (w, h):
                return prepared_tracker(video, settings, background_image=background)
        except InputError as exc:
            log.warning("%s: no start from %s (%s); learning the background from the stream", name, video, exc)
    return HumanTracker(w, h, settings)


def _page(site: LiveSite, options: LiveOptions):
    from photogrammetry.live.page import LivePage

    page = LivePage(scene_of(site), port=options.port, token=options.token).start()
    print(f"live page: {page.url}  (loopback only; Ctrl+C stops and writes the results)", file=sys.stderr, flush=True)
    return page


def scene_of(site: LiveSite, trail_s: float = TRAIL_S) -> dict:
    """The page's plan view: cameras (centre, heading of the optical axis), control points, in local ENU (m)."""
    cameras = []
    for name, T in zip(site.names, site.T_cam_world):
        centre = camera_centre_m(T)
        axis = T[2, :3]  # the optical axis in the world frame: the third row of R_cam_world
        cameras.append({"name": name, "e_m": float(centre[0]), "n_m": float(centre[1]), "u_m": float(centre[2]),
                        "heading_deg": float(np.degrees(np.arctan2(axis[0], axis[1])))})
    control = [{"id": cp.id, "role": cp.role, "e_m": float(cp.coords[0]), "n_m": float(cp.coords[1])}
               for cp in site.control]
    return {"title": site.config.project.name, "crs": site.config.output.crs or "local ENU", "window_s": trail_s,
            "cameras": cameras, "control": control, "overlays": list(site.names), "units": "m"}


def message(site: LiveSite, update: EpochUpdate) -> dict:
    """One epoch as a JSON-able dict: each person's local ENU position (m), horizontal covariance (m²), σ_h and σ_u
    (m), WGS84 latitude/longitude (deg) and ellipsoidal height (m) when the site is georeferenced, the position in
    ``[output] crs`` (``crs_xyz``, that CRS's axis units, always_xy order) when the project names one, and the
    latency."""
    crs = site.config.output.crs if site.frame is not None else None
    xyz = np.array([e.xyz_m for e in update.estimates]).reshape(-1, 3)
    geodetic = site.frame.geodetic_from_enu(xyz) if site.frame is not None and len(xyz) else None
    projected = site.frame.crs_from_enu(crs, xyz, "[output] crs") if crs and len(xyz) else None
    positions = []
    for k, e in enumerate(update.estimates):
        cov = e.cov_m2
        entry = {"id": f"p{e.person}", "t_s": e.t_s, "e_m": float(e.xyz_m[0]), "n_m": float(e.xyz_m[1]),
                 "u_m": float(e.xyz_m[2]), "cov_en_m2": cov[:2, :2].tolist(),
                 "sigma_h_m": float(np.sqrt(np.trace(cov[:2, :2]))), "sigma_u_m": float(np.sqrt(cov[2, 2])),
                 "cameras": [site.names[c] for c in e.cameras], "lat": None, "lon": None, "h_ell_m": None}
        if geodetic is not None:
            lon, lat, h = geodetic[k]
            entry.update(lat=float(lat), lon=float(lon), h_ell_m=float(h))
        if projected is not None:
            entry["crs_xyz"] = [float(v) for v in projected[k]]
        positions.append(entry)
    out = {"t_s": update.t_s, "frame": update.frame, "latency_ms": 1e3 * update.latency_s, "positions": positions}
    if crs:
        out["crs"] = crs
    return out


def overlay_jpeg(image: np.ndarray, boxes: list) -> bytes:
    """A downscaled copy of ``image`` with the confirmed boxes (x, y, w, h px, track id) drawn, as JPEG bytes."""
    scale = OVERLAY_WIDTH_PX / image.shape[1]
    small = cv2.resize(image, (OVERLAY_WIDTH_PX, int(round(image.shape[0] * scale))), interpolation=cv2.INTER_AREA)
    for x, y, w, h, tid in boxes:
        p, q = (int(x * scale), int(y * scale)), (int((x + w) * scale), int((y + h) * scale))
        cv2.rectangle(small, p, q, (0, 220, 255), 2)
        cv2.putText(small, str(tid), (p[0], max(12, p[1] - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 220, 255), 1)
    ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return buf.tobytes() if ok else b""


class Recorder:
    """Each camera's frames as received into ``folder/<camera>.avi`` (lossless) by one writer thread, and
    ``folder/timestamps.csv`` (``frame,t_<camera>,...``: each recorded frame's time on the common clock live mode
    used, the project's timestamps format) for the batch re-run. A camera OpenCV cannot write stops recording
    with an error in the log (``--no-record`` then skips it)."""

    def __init__(self, folder: Path, site: LiveSite):
        folder.mkdir(parents=True, exist_ok=True)
        self.folder, self.site = folder, site
        self.paths = {n: folder / f"{n}.avi" for n in site.names}
        self.timestamps = folder / "timestamps.csv"
        self._writers: dict[str, cv2.VideoWriter] = {}
        self._times: dict[str, list[float]] = {n: [] for n in site.names}
        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._write, daemon=True, name="live-recorder")
        self._thread.start()

    def put(self, item: StreamFrame) -> None:
        self._queue.put(item)

    def _write(self) -> None:
        while (item := self._queue.get()) is not None:
            writer = self._writers.get(item.camera)
            if writer is None:
                h, w = item.image.shape[:2]
                writer = cv2.VideoWriter(str(self.paths[item.camera]), cv2.VideoWriter_fourcc(*RECORD_FOURCC),
                                         self.site.fps[item.camera], (w, h))
                if not writer.isOpened():
                    log.error("%s: OpenCV cannot write %s video; recording stopped (use --no-record)",
                              self.paths[item.camera], RECORD_FOURCC)
                    return
                self._writers[item.camera] = writer
            writer.write(item.image)
            self._times[item.camera].append(item.t_s + self.site.offsets_s.get(item.camera, 0.0))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join()
        for writer in self._writers.values():
            writer.release()
        atomic_write_text(self.timestamps, timestamps_csv(self._times, self.site.fps))


def timestamps_csv(times: dict[str, list[float]], fps: dict[str, float]) -> str:
    """``frame,t_<camera>,...`` rows for frames 0 … the longest recording − 1; a camera with fewer frames is
    continued at its frame rate past its last one (rows its video does not have, so never read)."""
    n = max((len(t) for t in times.values()), default=0)
    lines = ["frame," + ",".join(f"t_{name}" for name in times)]
    for k in range(n):
        row = []
        for name, t in times.items():
            row.append(t[k] if k < len(t) else (t[-1] if t else 0.0) + (k - len(t) + 1) / fps[name])
        lines.append(f"{k}," + ",".join(f"{v:.6f}" for v in row))
    return "\n".join(lines) + "\n"


def _stats(values: list[float]) -> dict:
    if not values:
        return {"n": 0}
    a = np.asarray(values)
    return {"n": int(len(a)), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max())}

