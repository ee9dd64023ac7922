"""``stereotrack track VIDEO --out tracks.csv``: run the human tracker on one camera's video."""

from __future__ import annotations

import time
from pathlib import Path

from photogrammetry.errors import InputError

NAME = "track"
HELP = "track the people in one camera's video and write its tracks table (optional overlay video, contact sheet)"
EXAMPLE = "stereotrack track left.avi --out left_tracks.csv --overlay left_overlay.avi --sheet left_sheet.png"


def add_arguments(parser) -> None:
    parser.add_argument("video", type=Path, help="video file of one fixed camera")
    parser.add_argument("--out", type=Path, required=True, help="tracks table to write (CSV, docs/formats.md)")
    parser.add_argument("--overlay", type=Path, default=None, help="also write an overlay video (MJPG .avi)")
    parser.add_argument("--sheet", type=Path, default=None, help="also write a contact sheet of 12 frames (PNG)")
    parser.add_argument("--background", type=Path, default=None,
                        help="image of the empty scene (default: temporal median of frames of the video)")
    parser.add_argument("--objects", choices=("people", "small"), default="people",
                        help="'people': upright-shape constraints; 'small': small wide objects (robot clips)")
    parser.add_argument("--start", type=int, default=0, help="first frame to track")
    parser.add_argument("--stop", type=int, default=None, help="frame to stop before")


def run(args) -> int:
    import cv2

    from tracking.human.overlay import ContactSheet, OverlayWriter
    from tracking.human.tracker import HumanTrackerSettings, robot_settings, track_video
    from tracking.human.tracks_io import write_tracks_csv
    from tracking.video import probe_video

    for out in (args.out, args.overlay, args.sheet):
        if out is not None and not out.resolve().parent.is_dir():
            raise InputError(f"{out}: the output folder does not exist (create it first)")
    info = probe_video(args.video)
    background = None
    if args.background is not None:
        background = cv2.imread(str(args.background), cv2.IMREAD_COLOR)
        if background is None:
            raise InputError(f"{args.background}: cannot read the background image")
    settings = robot_settings() if args.objects == "small" else HumanTrackerSettings()
    overlay = OverlayWriter(args.overlay, info.fps, info.width_px, info.height_px) if args.overlay else None
    sheet = ContactSheet(info.frame_count if info.frame_count > 0 else 1000) if args.sheet else None

    def on_frame(frame, result) -> None:
        if overlay is not None:
            overlay.write(frame.image, [r for r in result.rows if r[0] == frame.index])
        if sheet is not None:
            sheet.offer(frame.index, frame.image, [r for r in result.rows if r[0] == frame.index])

    started = time.perf_counter()
    try:
        table, reader = track_video(args.video, settings, background_image=background, start=args.start,
                                    stop=args.stop, on_frame=on_frame)
    except BaseException:
        if overlay is not None:
            overlay.abort()
        raise
    seconds = time.perf_counter() - started
    comments = [f"video: {args.video}", f"size: {info.width_px}x{info.height_px} fps: {info.fps:g}",
                f"frames read: {reader.frames_read}"]
    if reader.truncated:
        comments.append(f"damage: {reader.damage}")
    write_tracks_csv(table, args.out, comments)
    if overlay is not None:
        overlay.close()
    if sheet is not None:
        sheet.write(args.sheet)
    confirmed = table.select(table.state == "confirmed")
    print(f"{args.video}: {reader.frames_read} frames in {seconds:.1f} s ({reader.frames_read / max(seconds, 1e-9):.0f}"
          f" frames/s); {len(confirmed.track_ids())} tracks, {len(confirmed)} confirmed rows -> {args.out}")
    if reader.truncated:
        print(f"warning: {reader.damage}; the tracks cover the frames before the damage")
    return 0
