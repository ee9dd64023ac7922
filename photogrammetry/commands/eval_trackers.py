"""``stereotrack eval-trackers VIDEO --bbox x,y,w,h``: compare trackers as in the thesis's chapter 4."""

from __future__ import annotations

from pathlib import Path

import cv2

from photogrammetry.errors import InputError
from tracking.video import iter_frames
from tracking.zoo.base import parse_bbox
from tracking.zoo.evaluation import (
    RECOVERY_THRESHOLD_PX,
    TrackerSetup,
    run_trackers,
    score_multiple_objects,
    score_runs,
    truth_on_frames,
)
from tracking.zoo.registry import available_trackers, normalize_name, tracker_names
from tracking.zoo.tables import (
    abilities_table,
    accuracy_table,
    plot_inaccuracy,
    runs_from_csv,
    runs_to_csv,
    write_table,
    write_text,
)
from tracking.zoo.truth import read_truth_csv

NAME = "eval-trackers"
BACKGROUND_TRACKERS = ("simple_background", "gmm_human")
HELP = "run trackers on a video and tabulate speed, inaccuracy, loss reporting, recovery (thesis Tables 4.1-4.3)"
EXAMPLE = ("stereotrack eval-trackers robot.avi --bbox 239,202,147,139 --background empty.jpg "
           "--tracker-bbox hsv=345,226,7,28 --out eval/robot")


def add_arguments(parser) -> None:
    parser.add_argument("video", type=Path, nargs="?", help="video file (any format OpenCV reads)")
    parser.add_argument("--bbox", action="append", default=[], metavar="X,Y,W,H|@FILE",
                        help="initial box of an object on the first frame, px; repeat for several objects; @FILE: "
                             "the boxes (one x,y,w,h a line) that `stereotrack mark --box VIDEO` saved")
    ref = parser.add_mutually_exclusive_group()
    ref.add_argument("--reference", default=None, metavar="NAME",
                     help="reference tracker whose centres count as truth (default: simple_background)")
    ref.add_argument("--truth", type=Path, default=None, metavar="FILE",
                     help="CSV of true centres or boxes: frame[,object],u_px,v_px or ...,x_px,y_px,w_px,h_px")
    parser.add_argument("--truth-camera", default=None, metavar="NAME",
                        help="rows of this camera when the truth file has a camera column (demo scene masks.csv)")
    parser.add_argument("--truth-max-gap", type=int, default=0, metavar="FRAMES",
                        help="interpolate sparse truth rows at most this many frames apart (default 0)")
    parser.add_argument("--trackers", default=None, metavar="A,B,...",
                        help="trackers to evaluate (default: every available one; see --list)")
    parser.add_argument("--background", default=None, metavar="IMAGE|median",
                        help="image of the empty scene for the background trackers (simple_background, gmm_human), "
                             "or 'median' for the temporal median of 25 frames spread over the video "
                             "(default: the first frame)")
    parser.add_argument("--tracker-bbox", action="append", default=[], metavar="NAME=X,Y,W,H",
                        help="initial box of object 0 for one tracker only (e.g. hsv on a one-colour patch)")
    parser.add_argument("--option", action="append", default=[], metavar="NAME.KEY=VALUE",
                        help="constructor option of one tracker, e.g. simple_background.open_px=7 or "
                             "hsv.min_area_px=100 (numbers or none)")
    parser.add_argument("--recovery-threshold", type=float, default=RECOVERY_THRESHOLD_PX, metavar="PX",
                        help=f"max distance to the reference counted as tracked (default {RECOVERY_THRESHOLD_PX:g})")
    parser.add_argument("--start", type=int, default=0, metavar="FRAME",
                        help="first frame (where --bbox holds and trackers start; default 0)")
    parser.add_argument("--max-frames", type=int, default=None, metavar="N", help="use only N frames from --start")
    parser.add_argument("--title", default=None, help="title of the tables and plot (default: the video name)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (required unless --list)")
    parser.add_argument("--from-runs", type=Path, default=None, metavar="RUNS_CSV",
                        help="re-score the runs.csv of an earlier evaluation instead of running trackers "
                             "(VIDEO, --bbox and --trackers are then not needed)")
    parser.add_argument("--mot-truth", type=Path, default=None, metavar="FILE",
                        help="multi-person mode: MOT-style boxes frame,person_id,x_px,y_px,w_px,h_px; runs the people "
                             "trackers (stereotrack's human tracker and the plain OpenCV baseline) over the video and "
                             "writes their MOTA, IDF1, HOTA, recall, precision, ID switches and frames/s (mot.csv|md); "
                             "no --bbox needed")
    parser.add_argument("--mot-iou", type=float, default=0.5, metavar="IOU",
                        help="box IoU a match needs in --mot-truth mode (default 0.5, the MOTChallenge convention)")
    parser.add_argument("--list", action="store_true", help="list trackers (available or not, and why) and exit")


def run(args) -> int:
    if args.list:
        for info in available_trackers():
            state = "available" if info.available else f"unavailable: {info.reason}"
            print(f"{info.name:20s} {info.kind:10s} {info.source:28s} {state}")
        return 0
    if args.mot_truth is not None:
        return _run_mot(args)
    if args.out is None or (args.video is None and args.from_runs is None):
        raise InputError("eval-trackers: give VIDEO (or --from-runs RUNS_CSV) and --out DIR (or --list)")
    reference = None if args.truth is not None else normalize_name(args.reference or "simple_background")
    truth = read_truth_csv(args.truth, args.truth_camera) if args.truth is not None else None
    if args.from_runs is not None:
        runs = runs_from_csv(args.from_runs.read_text(encoding="utf-8"), str(args.from_runs))
        title = args.title or args.from_runs.parent.name
        n_objects = max(r.object_id for r in runs) + 1
    else:
        runs = _run_video(args, reference)
        title = args.title or args.video.name
        n_objects = len(args.bbox)
    _score_and_write(args, runs, reference, truth, n_objects, title)
    return 0


PEOPLE_TRACKERS = ("stereotrack", "plain_mog2")


def _run_mot(args) -> int:
    """People trackers over the video, scored by ``tracking.mot`` against MOT-style box truth."""
    import time

    from tracking.baseline import run_plain_mog2
    from tracking.human.tracker import track_video
    from tracking.mot import mot_metrics, read_mot_truth, tracks_table_boxes
    from tracking.zoo.tables import Table

    if args.video is None or args.out is None:
        raise InputError("eval-trackers --mot-truth: give VIDEO and --out DIR")
    if not args.mot_truth.is_file():
        raise FileNotFoundError(2, "MOT truth file not found", str(args.mot_truth))
    if not 0 < args.mot_iou <= 1:
        raise InputError(f"--mot-iou must be in (0, 1], got {args.mot_iou}")
    stop = None if args.max_frames is None else args.start + args.max_frames
    truth = read_mot_truth(args.mot_truth, start=args.start, stop=stop)
    names = list(PEOPLE_TRACKERS) if args.trackers is None else [n.strip() for n in args.trackers.split(",")]
    unknown = [n for n in names if n not in PEOPLE_TRACKERS]
    if unknown:
        raise InputError(f"--mot-truth: unknown people tracker(s) {', '.join(unknown)}; "
                         f"available: {', '.join(PEOPLE_TRACKERS)}")
    rows = []
    for name in names:
        t0 = time.perf_counter()
        if name == "stereotrack":
            table, reader = track_video(args.video, start=args.start, stop=stop)
            boxes, n_frames = tracks_table_boxes(table), reader.frames_read - args.start
        else:
            boxes, n_frames = run_plain_mog2(args.video, start=args.start, stop=stop)
        fps = n_frames / max(time.perf_counter() - t0, 1e-9)
        s = mot_metrics(truth, boxes, iou_threshold=args.mot_iou)
        rows.append((name, *(f"{v:.3f}" for v in (s.mota, s.idf1, s.hota, s.recall, s.precision)),
                     *(str(v) for v in (s.num_switches, s.num_false_positives, s.num_misses)), f"{fps:.1f}"))
    title = args.title or args.video.name
    table = Table(title=f"{title}: people trackers vs {args.mot_truth.name} (box IoU >= {args.mot_iou:g})",
                  columns=("tracker", "MOTA", "IDF1", "HOTA", "recall", "precision", "ID switches",
                           "false positives", "misses", "frames/s"), rows=tuple(rows))
    write_table(table, args.out, "mot")
    print(table.to_markdown())
    print(f"wrote {args.out}/mot.csv|md")
    return 0


def _run_video(args, reference: str | None) -> list:
    if not args.bbox:
        raise InputError("eval-trackers: give at least one --bbox x,y,w,h (the object on the first frame)")
    if args.max_frames is not None and args.max_frames < 2:
        raise InputError(f"--max-frames must be >= 2, got {args.max_frames}")
    bboxes = [parse_bbox(text) for text in _expand_bbox_files(args.bbox)]
    names = _tracker_list(args.trackers)
    if reference is not None and reference not in names:
        names = [reference, *names]
    overrides = dict(_override(text) for text in args.tracker_bbox)
    options: dict[str, dict[str, object]] = {}
    for text in args.option:
        name, key, value = _option(text)
        options.setdefault(name, {})[key] = value
    if args.background:
        background = (_median_background(args.video) if args.background == "median"
                      else _read_image(Path(args.background)))
        for name in BACKGROUND_TRACKERS:
            options.setdefault(name, {})["background"] = background
    setups = [TrackerSetup(name, overrides.get(name, box) if obj == 0 else box, obj, options.get(name, {}))
              for name in names for obj, box in enumerate(bboxes)]
    if args.start < 0:
        raise InputError(f"--start must be >= 0, got {args.start}")
    return run_trackers(iter_frames(args.video, start=args.start), setups, max_frames=args.max_frames)


def _score_and_write(args, runs: list, reference: str | None, truth: dict | None, n_objects: int,
                     title: str) -> None:
    frames = runs[0].frame
    if truth is not None:
        truth = _objects_in_bbox_order(truth, n_objects, args.truth)
        truth_px = {o: truth_on_frames(*truth[o], frames, args.truth_max_gap) for o in range(n_objects)}
        scores = score_runs(runs, truth_centre_px=truth_px, recovery_threshold_px=args.recovery_threshold)
        multi = score_multiple_objects(runs, truth_px, args.recovery_threshold) if n_objects > 1 else None
        ref_px, against = truth_px, "truth"
    else:
        scores = score_runs(runs, reference=reference, recovery_threshold_px=args.recovery_threshold)
        multi = None
        ref_px = {r.object_id: r.centre_px for r in runs if r.label == reference}
        against = f"reference {reference}"
    out = args.out
    accuracy = accuracy_table(scores, f"{title}: speed and inaccuracy vs {against}")
    abilities = abilities_table(scores, multi, f"{title}: abilities vs {against} "
                                f"(recovery threshold {args.recovery_threshold:g} px)")
    write_table(accuracy, out, "accuracy")
    write_table(abilities, out, "abilities")
    write_text(out / "runs.csv", runs_to_csv(runs))
    plot_inaccuracy(runs, ref_px, out / "inaccuracy.png", title=f"{title}: inaccuracy vs {against}",
                    skip=() if reference is None else (reference,))
    print(accuracy.to_markdown())
    print(abilities.to_markdown())
    print(f"wrote {out}/accuracy.csv|md, abilities.csv|md, runs.csv, inaccuracy.png")


def _objects_in_bbox_order(truth: dict, n_objects: int, path: Path) -> dict:
    """Truth ids 0..n-1 are the --bbox order; other ids (e.g. the scene's track ids) map to it in sorted order."""
    if set(range(n_objects)) <= set(truth):
        return truth
    if len(truth) == n_objects:
        mapping = dict(zip(sorted(truth), range(n_objects)))
        print(f"truth objects {sorted(truth)} are taken as the --bbox objects {list(range(n_objects))} in order")
        return {mapping[k]: v for k, v in truth.items()}
    raise InputError(f"{path}: truth has objects {sorted(truth)} but {n_objects} --bbox were given; "
                     "ids 0..n-1 follow the --bbox order")


def _tracker_list(text: str | None) -> list[str]:
    available = tracker_names()
    if text is None:
        return available
    names = [normalize_name(n) for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("--trackers is empty; available: " + ", ".join(available))
    unknown = [n for n in names if n not in available]
    if unknown:
        raise InputError(f"unknown or unavailable tracker(s) {', '.join(unknown)}; available: {', '.join(available)}")
    return list(dict.fromkeys(names))


def _override(text: str) -> tuple[str, tuple[float, float, float, float]]:
    name, sep, box = text.partition("=")
    if not sep:
        raise InputError(f"--tracker-bbox {text!r}: expected NAME=x,y,w,h, e.g. hsv=345,226,7,28")
    return normalize_name(name), parse_bbox(box)


def _option(text: str) -> tuple[str, str, object]:
    target, sep, raw = text.partition("=")
    name, dot, key = target.partition(".")
    if not (sep and dot and name and key.isidentifier()):
        raise InputError(f"--option {text!r}: expected NAME.KEY=VALUE, e.g. simple_background.open_px=7")
    raw = raw.strip()
    if raw.lower() == "none":
        return normalize_name(name), key, None
    try:
        value: object = int(raw)
    except ValueError:
        try:
            value = float(raw)
        except ValueError as exc:
            raise InputError(f"--option {text!r}: the value must be a number or none") from exc
    return normalize_name(name), key, value


def _expand_bbox_files(values: list[str]) -> list[str]:
    """``--bbox`` values with each ``@FILE`` replaced by its lines (x,y,w,h per object: ``stereotrack mark --box``)."""
    out = []
    for text in values:
        if not text.startswith("@"):
            out.append(text)
            continue
        path = Path(text[1:])
        if not path.is_file():
            raise InputError(f"--bbox {text}: file not found (draw the boxes with `stereotrack mark --box VIDEO`)")
        lines = [line.strip() for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
        if not lines:
            raise InputError(f"{path}: no box in it (one x,y,w,h per line)")
        out.extend(lines)
    return out


def _median_background(video: Path, n: int = 25):
    from tracking.human.background import median_of_video  # imports the tracker package (scipy): only when used

    return median_of_video(video, n)


def _read_image(path: Path):
    if not path.is_file():
        raise FileNotFoundError(2, "background image not found", str(path))
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(f"{path}: OpenCV cannot read this image; give a PNG or JPEG of the empty scene")
    return image
