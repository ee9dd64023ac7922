"""PETS 2009 S2.L1 View 001: stereotrack's people tracker against a plain OpenCV script, same run, one core.

Run: ``.venv/bin/python -m benchmarks.bench_pets [--data DIR] [--frames N]``. Skips (exit 0, with a message)
when the data folder is absent. Scored with ``tracking.mot`` (``motrics``) at box IoU >= 0.5 against the manual
boxes of frames 0-399 (the only truth boxes in the folder; the rest of the sequence is kept apart as a test).

Both trackers read the same H.264 file with OpenCV limited to one thread; frames/s include decoding (and, for
stereotrack, what ``track_video`` pays once: the background bootstrap, reading and median of 15 frames, and the size
warm-up pass), by wall time and by CPU time (``time.process_time``: one core's worth, what a shared, loaded machine
does not distort as much as wall time); the ratio row compares the two trackers of the same run.

The baseline (:class:`PlainMog2Tracker`, the "40-line script" of MEASURED.md and issue 14): MOG2 with shadow
detection (shadow pixels dropped), opening 3x3 then dilation 3 px wide x 5 px tall, connected components that
are taller than wide with area >= 120 px² as detections, association by box IoU with the Hungarian method
(``scipy.optimize.linear_sum_assignment``) against constant-velocity predicted boxes, 3 hits to confirm, 5
missed frames to drop; a confirmed track reports its detection's box on the frames it is matched.

Which box each side reports: the baseline the component's box (the visible foreground, dilated); stereotrack
the tracks table's ``bbox_xywh_px`` through ``tracking.mot.tracks_table_boxes`` (confirmed rows: the silhouette's
box; coasting rows: the predicted box, while its position σ is at most a third of the box size). The truth boxes
are full-body boxes that include occluded parts, so a silhouette cut by the lamp post or by another person scores
as a miss plus a false positive at IoU >= 0.5.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from tracking.baseline import run_plain_mog2
from tracking.human.tracker import HumanTrackerSettings, track_video
from tracking.mot import BoxTrack, MotScore, mot_metrics, tracks_table_boxes

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "pets2009_s2l1_view001"
VIDEO = "s2l1_view001_480x360.avi"
TRUTH = "gt_train_frames_0000-0399.csv"
TRAIN_FRAMES = 400


def read_truth(path: Path, stop: int | None = None) -> BoxTrack:
    """MOT-style boxes ``frame,person_id,x_px,y_px,w_px,h_px`` (header line) of frames < stop."""
    a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if stop is not None:
        a = a[a[:, 0] < stop]
    return BoxTrack(a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2:6])


def run_baseline(video: Path, frames: int) -> tuple[BoxTrack, float, float]:
    """Baseline boxes of frames [0, frames) and frames/s including decode, by wall time and by CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    boxes, n = run_plain_mog2(video, stop=frames)
    return boxes, n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def run_stereotrack(video: Path, frames: int, settings: HumanTrackerSettings | None = None,
                    states: tuple[str, ...] = ("confirmed", "coasting")) -> tuple[BoxTrack, float, float]:
    """stereotrack's boxes (rows in ``states``, ``tracks_table_boxes``) of frames [0, frames) and frames/s including
    decode, bootstrap and warm-up, by wall time and by CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    table, reader = track_video(video, settings, stop=frames)
    n = reader.frames_read if hasattr(reader, "frames_read") else frames
    return tracks_table_boxes(table, states), n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def _before(boxes: BoxTrack, stop: int) -> BoxTrack:
    keep = boxes.frame < stop
    return BoxTrack(boxes.frame[keep], boxes.track_id[keep], boxes.xywh_px[keep])


def _fmt(name: str, s: MotScore, fps: float, fps_cpu: float) -> str:
    return (f"{name:22s} {s.mota:6.3f} {s.idf1:6.3f} {s.hota:6.3f} {s.recall:6.3f} {s.precision:6.3f} "
            f"{s.num_switches:5d} {fps:7.1f} {fps_cpu:7.1f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA, help=f"PETS S2.L1 folder (default {DATA})")
    parser.add_argument("--frames", type=int, default=TRAIN_FRAMES, help="frames 0..N-1 (default 400: the boxes)")
    args = parser.parse_args(argv)
    video, truth_path = args.data / VIDEO, args.data / TRUTH
    if not video.is_file() or not truth_path.is_file():
        print(f"bench_pets: skipped, no PETS S2.L1 data at {args.data} (needs {VIDEO} and {TRUTH})")
        return 0
    cv2.setNumThreads(1)
    truth = read_truth(truth_path, stop=min(args.frames, TRAIN_FRAMES))
    base_boxes, base_fps, base_cpu = run_baseline(video, args.frames)
    ours_boxes, ours_fps, ours_cpu = run_stereotrack(video, args.frames)
    # only the frames that have truth boxes are scored (a longer run's later frames have none here: its boxes
    # there would all count as false positives); frames/s are over every frame run
    scored = min(args.frames, TRAIN_FRAMES)
    base = mot_metrics(truth, _before(base_boxes, scored))
    ours = mot_metrics(truth, _before(ours_boxes, scored))
    print(f"PETS S2.L1 View 001, frames 0-{args.frames - 1} run, frames 0-{scored - 1} scored (the boxes there), "
          "IoU >= 0.5, 1 thread")
    print(f"{'tracker':22s} {'MOTA':>6s} {'IDF1':>6s} {'HOTA':>6s} {'recall':>6s} {'prec':>6s} {'IDsw':>5s} "
          f"{'fps':>7s} {'fps CPU':>7s}")
    print(_fmt("plain MOG2 baseline", base, base_fps, base_cpu))
    print(_fmt("stereotrack", ours, ours_fps, ours_cpu))
    ratio = [ours.mota / base.mota if base.mota else float("nan"), ours.idf1 / base.idf1, ours.hota / base.hota,
             ours.recall / base.recall, ours.precision / base.precision]
    sw = ours.num_switches / base.num_switches if base.num_switches else float("nan")
    print(f"{'ratio to baseline':22s} " + " ".join(f"{v:6.2f}" for v in ratio) + f" {sw:5.2f} "
          f"{ours_fps / base_fps:7.2f} {ours_cpu / base_cpu:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
