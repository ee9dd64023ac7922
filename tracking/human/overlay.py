"""Pictures for a person to check the tracker: an overlay video and a contact sheet.

``OverlayWriter`` draws each frame's tracks (box, reference point, 3σ ellipse of its covariance, id and state)
over the frame and writes an MJPG AVI atomically (a temporary file in the same folder, renamed on close).
``ContactSheet`` keeps a fixed number of evenly spaced overlay thumbnails (memory flat in the video length)
and writes them as one PNG grid.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from tracking.atomic import public_mode
from tracking.errors import InputError

_COLOURS = [(0, 200, 255), (255, 120, 0), (0, 220, 0), (220, 0, 220), (0, 0, 255), (255, 255, 0)]
_STATE_STYLE = {"confirmed": 2, "coasting": 1, "lost": 1, "tentative": 1}


def draw_tracks(image: np.ndarray, rows) -> np.ndarray:
    """A copy of ``image`` (H, W, 3) uint8 with the tracks-table ``rows`` of its frame drawn on it."""
    out = image.copy()
    for r in rows:
        tid, u, v, x, y, w, h, cuu, cuv, cvv, state = r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], \
            r[12]
        colour = (160, 160, 160) if tid < 0 else _COLOURS[tid % len(_COLOURS)]
        thick = _STATE_STYLE.get(state, 1)
        cv2.rectangle(out, (int(x), int(y)), (int(x + w), int(y + h)), colour, thick)
        vals, vecs = np.linalg.eigh(np.array([[cuu, cuv], [cuv, cvv]]))
        axes = tuple(int(np.ceil(3 * np.sqrt(max(e, 0.0)))) + 1 for e in vals)
        angle = float(np.degrees(np.arctan2(vecs[1, 0], vecs[0, 0])))
        cv2.ellipse(out, (int(round(u)), int(round(v))), axes, angle, 0, 360, colour, 1)
        cv2.drawMarker(out, (int(round(u)), int(round(v))), colour, cv2.MARKER_CROSS, 9, 1)
        label = f"{tid if tid >= 0 else '?'} {state}"
        cv2.putText(out, label, (int(x), max(12, int(y) - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1)
    return out


class OverlayWriter:
    """Write overlay frames to an MJPG AVI atomically; use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | os.PathLike, fps: float, width_px: int, height_px: int) -> None:
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path}: the output folder does not exist")
        if self.path.suffix.lower() != ".avi":
            raise InputError(f"{self.path}: overlay videos are MJPG AVI files; use a .avi name")
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".avi", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"MJPG"), float(fps),
                                       (int(width_px), int(height_px)))
        if not self._writer.isOpened():
            self._tmp.unlink(missing_ok=True)
            raise InputError(f"{self.path}: OpenCV cannot write an MJPG video here")

    def write(self, image: np.ndarray, rows) -> None:
        self._writer.write(draw_tracks(image, rows))

    def close(self) -> Path:
        """Finish the video and move it into place."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
            os.chmod(self._tmp, public_mode())
            os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> OverlayWriter:
        return self

    def __exit__(self, exc_type, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class ContactSheet:
    """Evenly spaced overlay thumbnails of a video of ``frame_count`` frames, as one PNG grid.

    n_tiles: thumbnails kept; tile_width_px: thumbnail width (height keeps the aspect).
    """

    def __init__(self, frame_count: int, n_tiles: int = 12, tile_width_px: int = 320) -> None:
        if n_tiles < 1 or tile_width_px < 16:
            raise InputError("ContactSheet needs n_tiles >= 1 and tile_width_px >= 16")
        count = max(int(frame_count), 1)
        self._wanted = set(np.linspace(0, count - 1, min(n_tiles, count)).round().astype(int).tolist())
        self._tile_w = int(tile_width_px)
        self._tiles: list[np.ndarray] = []
        self._n_tiles = n_tiles

    def offer(self, frame_index: int, image: np.ndarray, rows) -> None:
        """Keep this frame if it is one of the evenly spaced ones."""
        if frame_index not in self._wanted:
            return
        over = draw_tracks(image, rows)
        h = max(1, round(over.shape[0] * self._tile_w / over.shape[1]))
        tile = cv2.resize(over, (self._tile_w, h), interpolation=cv2.INTER_AREA)
        cv2.putText(tile, f"frame {frame_index}", (4, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
        self._tiles.append(tile)

    def write(self, path: str | os.PathLike, columns: int = 4) -> Path:
        """Write the grid PNG atomically; raises ``InputError`` when no frame was kept."""
        path = Path(path)
        if not self._tiles:
            raise InputError(f"{path}: no frames were offered to the contact sheet")
        h, w = self._tiles[0].shape[:2]
        rows = -(-len(self._tiles) // columns)
        sheet = np.zeros((rows * h, columns * w, 3), np.uint8)
        for i, tile in enumerate(self._tiles):
            r, c = divmod(i, columns)
            sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = tile[:h, :w]
        ok, data = cv2.imencode(".png", sheet)
        if not ok:
            raise InputError(f"{path}: could not encode the contact sheet")
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.fchmod(fd, public_mode())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.tobytes())
        os.replace(tmp, path)
        return path
