"""Calibration views from disk: an image glob, or diverse sharp frames picked from a video.

Views are ``(name, image)`` pairs; a video frame is named ``"<video path>#<frame index>"``.
"""

from __future__ import annotations

import glob
import logging
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.calibration.boards import BoardSpec
from photogrammetry.calibration.detect import detect_board, to_gray
from photogrammetry.errors import InputError

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".avi", ".mp4", ".mkv", ".mov", ".mjpg", ".mjpeg", ".webm", ".m4v")
View = tuple[str, np.ndarray]


def is_video(source: str) -> bool:
    return Path(source).suffix.lower() in VIDEO_SUFFIXES


def load_views(source: str, board: BoardSpec | None = None, *, n_frames: int = 20, max_candidates: int = 150,
               detector: str = "auto") -> list[View]:
    """Images matched by a glob (sorted by name), or ``n_frames`` frames chosen from a video.

    Raises InputError when the glob matches nothing, a file cannot be read, or (video) the board is never
    found; a video needs ``board``.
    """
    if is_video(source):
        if board is None:
            raise InputError(f"{source}: picking frames from a video needs the board spec (--board)")
        return select_video_frames(source, board, n_frames=n_frames, max_candidates=max_candidates,
                                   detector=detector)
    paths = sorted(glob.glob(source))
    if not paths:
        raise InputError(f"{source}: no file matches this pattern; quote the glob and check the folder")
    return [(path, read_image(path)) for path in paths]


def read_image(path: str) -> np.ndarray:
    """Read an image as 8-bit grayscale; InputError naming the file when it is unreadable."""
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise InputError(f"{path}: cannot read this image (not an image file, or damaged); remove it from the set")
    return image


def sharpness(image: np.ndarray) -> float:
    """Variance of the Laplacian (higher = sharper)."""
    return float(cv2.Laplacian(to_gray(image), cv2.CV_64F).var())


def select_video_frames(path: str, board: BoardSpec, *, n_frames: int = 20, max_candidates: int = 150,
                        detector: str = "auto") -> list[View]:
    """Pick up to ``n_frames`` sharp frames showing the board in diverse poses from a video.

    Candidates are spread evenly over the video; frames without the board or blurrier than half the
    median sharpness are dropped; the rest are chosen greedily for the largest spread of the board's outer
    corners (normalised by the image size), which covers position, scale and tilt.
    """
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot open this video (missing file or unsupported codec)")
    try:
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        stride = max(1, count // max_candidates) if count > 0 else 1
        candidates = []
        index = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if index % stride == 0:
                gray = to_gray(frame)
                found = detect_board(gray, board, detector)
                if found is not None and found.n_points >= 4:
                    candidates.append((index, gray, found, sharpness(gray)))
            index += 1
    finally:
        cap.release()
    if index == 0:
        raise InputError(f"{path}: no frame could be decoded")
    if not candidates:
        raise InputError(f"{path}: the board {board.spec} was not found in any of {index} frames; check the board spec")
    median_sharp = float(np.median([c[3] for c in candidates]))
    sharp = [c for c in candidates if c[3] >= 0.5 * median_sharp]
    log.info("%s: %d of %d sampled frames show the board, %d sharp enough", path, len(candidates),
             (index + stride - 1) // stride, len(sharp))
    chosen = _diverse(sharp, n_frames)
    return [(f"{path}#{sharp[i][0]}", sharp[i][1]) for i in sorted(chosen, key=lambda i: sharp[i][0])]


def _diverse(candidates: list, n: int) -> list[int]:
    """Greedy farthest-point choice on the normalised outer-corner layout of each detection."""
    feats = []
    for candidate in candidates:
        gray, found = candidate[1], candidate[2]
        h, w = gray.shape[:2]
        pts = found.image_points_px
        hull = pts[[0, -1, np.argmin(pts.sum(1)), np.argmax(pts.sum(1))]] if pts.shape[0] >= 4 else pts
        feats.append((hull / [w, h]).ravel())
    feats = np.asarray(feats)
    chosen = [int(np.argmax([c[3] for c in candidates]))]
    dist = np.linalg.norm(feats - feats[chosen[0]], axis=1)
    while len(chosen) < min(n, len(candidates)):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(feats - feats[nxt], axis=1))
    return chosen


def load_pairs(left: str, right: str, board: BoardSpec | None = None, *, n_frames: int = 20,
               max_candidates: int = 150, detector: str = "auto") -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Synchronized ``(name, left image, right image)`` pairs from two image globs or two videos.

    Globs are paired in sorted order (the counts must match); videos frame by frame, keeping ``n_frames``
    diverse frames where both show the board. Raises InputError on mismatched counts or mixed sources.
    """
    if is_video(left) != is_video(right):
        raise InputError(f"{right}: stereo pairs need two image globs or two videos, not one of each")
    if not is_video(left):
        views_l, views_r = load_views(left), load_views(right)
        if len(views_l) != len(views_r):
            raise InputError(f"{right}: {len(views_r)} right images but {len(views_l)} left images ({left}); "
                             "stereo pairs must match one to one (same count, same sorted order)")
        return [(f"{nl} | {nr}", il, ir) for (nl, il), (nr, ir) in zip(views_l, views_r)]
    if board is None:
        raise InputError(f"{left}: picking stereo frames from videos needs the board spec (--board)")
    caps = [cv2.VideoCapture(str(p)) for p in (left, right)]
    try:
        for cap, p in zip(caps, (left, right)):
            if not cap.isOpened():
                raise InputError(f"{p}: cannot open this video (missing file or unsupported codec)")
        counts = [int(c.get(cv2.CAP_PROP_FRAME_COUNT)) for c in caps]
        stride = max(1, min(counts) // max_candidates) if min(counts) > 0 else 1
        candidates, index = [], 0
        while True:
            ok_l, frame_l = caps[0].read()
            ok_r, frame_r = caps[1].read()
            if not (ok_l and ok_r):
                break
            if index % stride == 0:
                gl, gr = to_gray(frame_l), to_gray(frame_r)
                dl, dr = detect_board(gl, board, detector), detect_board(gr, board, detector)
                if dl is not None and dr is not None:
                    candidates.append((index, gl, dl, sharpness(gl), gr))
            index += 1
    finally:
        for cap in caps:
            cap.release()
    if not candidates:
        raise InputError(f"{left}: the board {board.spec} is never seen by both cameras at once; check the board spec")
    chosen = _diverse(candidates, n_frames)
    return [(f"{left}#{candidates[i][0]} | {right}#{candidates[i][0]}", candidates[i][1], candidates[i][4])
            for i in sorted(chosen, key=lambda i: candidates[i][0])]
