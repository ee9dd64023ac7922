"""Calibration boards: the compact spec string, its parsed form and the board's object points.

Spec grammar (sizes need a unit, ``mm``, ``cm`` or ``m``: a bare ``0.05`` could be metres or millimetres, a
factor 1000 in every length the job measures, so it is refused):

- ``chessboard:COLSxROWS:SQUARE`` — COLS x ROWS *inner* corners (OpenCV's ``patternSize``), e.g.
  ``chessboard:9x6:25mm``.
- ``charuco:COLSxROWS:SQUARE:MARKER:DICT`` — COLS x ROWS *squares*, marker side, an ArUco dictionary name
  (``DICT_5X5_100`` or ``5X5_100``), e.g. ``charuco:5x7:40mm:30mm:DICT_5X5_100``.
- ``circles:COLSxROWS:SPACING`` — symmetric grid of COLS x ROWS circle centres.
- ``acircles:COLSxROWS:SPACING`` — OpenCV's asymmetric grid (COLS per row, ROWS rows); centre (i, j) lies at
  ``((2 j + i mod 2) s, i s)``.

Object points are in the board frame (x along a row, y down the rows, z = 0), metres.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from photogrammetry.errors import InputError

BOARD_KINDS = ("chessboard", "charuco", "circles", "acircles")
_UNITS_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(mm|cm|m|)\s*$")
_GRID = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")
_EXAMPLES = "chessboard:9x6:25mm, charuco:5x7:40mm:30mm:DICT_5X5_100, circles:4x11:20mm, acircles:4x11:20mm"


@dataclass(frozen=True)
class BoardSpec:
    """A planar calibration target.

    Attributes:
        kind: one of ``BOARD_KINDS``.
        cols, rows: inner corners (chessboard), squares (charuco) or circle centres (circle grids).
        square_m: square side (chessboard, charuco) or circle spacing (circle grids), metres.
        marker_m: ArUco marker side (charuco only), metres; 0 otherwise.
        dictionary: ArUco dictionary name such as ``"DICT_5X5_100"`` (charuco only); "" otherwise.
    """

    kind: str
    cols: int
    rows: int
    square_m: float
    marker_m: float = 0.0
    dictionary: str = ""

    def __post_init__(self) -> None:
        if self.kind not in BOARD_KINDS:
            raise InputError(f"board kind {self.kind!r} unknown; expected one of {BOARD_KINDS}")
        min_count = 2 if self.kind == "charuco" else 3 if self.kind == "chessboard" else 2
        if self.cols < min_count or self.rows < min_count:
            raise InputError(f"board {self.kind} {self.cols}x{self.rows}: need at least {min_count}x{min_count}")
        if not (self.square_m > 0 and np.isfinite(self.square_m)):
            raise InputError(f"board square size must be > 0 m, got {self.square_m}")
        if self.kind == "charuco":
            if not (0 < self.marker_m < self.square_m):
                raise InputError(
                    f"charuco marker side {self.marker_m * 1e3:g} mm must be > 0 and smaller than the square "
                    f"{self.square_m * 1e3:g} mm"
                )
            if not hasattr(cv2.aruco, self.dictionary):
                raise InputError(f"unknown ArUco dictionary {self.dictionary!r}; e.g. DICT_4X4_50, DICT_5X5_100")

    @property
    def spec(self) -> str:
        """The compact spec string (round-trips through ``parse_board``)."""
        grid = f"{self.kind}:{self.cols}x{self.rows}:{_fmt_mm(self.square_m)}"
        if self.kind == "charuco":
            return f"{grid}:{_fmt_mm(self.marker_m)}:{self.dictionary}"
        return grid

    @property
    def n_points(self) -> int:
        """Number of detectable points (corners or circle centres) on the full board."""
        if self.kind == "charuco":
            return (self.cols - 1) * (self.rows - 1)
        return self.cols * self.rows

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV ``patternSize`` (points per row, rows) for chessboards and circle grids."""
        return (self.cols, self.rows)

    def object_points(self) -> np.ndarray:
        """(n_points, 3) board-frame coordinates (m), in the order OpenCV's detectors report them."""
        if self.kind == "charuco":
            return np.asarray(self.charuco_board().getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        i, j = np.mgrid[0 : self.rows, 0 : self.cols]
        if self.kind == "acircles":
            x, y = (2 * j + i % 2) * self.square_m, i * self.square_m
        else:
            x, y = j * self.square_m, i * self.square_m
        return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)]).astype(np.float64)

    def charuco_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ``CharucoBoard`` (charuco only)."""
        if self.kind != "charuco":
            raise InputError(f"board {self.spec} is not a charuco board")
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_m, self.marker_m, dictionary)

    def to_dict(self) -> dict[str, Any]:
        return {"spec": self.spec}


def parse_board(spec: str) -> BoardSpec:
    """Parse a board spec string (see the module docstring); raises InputError with examples on failure."""
    if isinstance(spec, BoardSpec):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"board spec must be a string like {_EXAMPLES}; got {spec!r}")
    parts = [p.strip() for p in spec.strip().split(":")]
    kind = parts[0].lower()
    expected = 5 if kind == "charuco" else 3
    if kind not in BOARD_KINDS or len(parts) != expected:
        raise InputError(f"board spec {spec!r} not understood; expected e.g. {_EXAMPLES}")
    grid = _GRID.match(parts[1])
    if not grid:
        raise InputError(f"board spec {spec!r}: grid {parts[1]!r} must be COLSxROWS, e.g. 9x6")
    cols, rows = int(grid.group(1)), int(grid.group(2))
    square = _size_m(parts[2], spec)
    if kind == "charuco":
        name = parts[4].upper()
        name = name if name.startswith("DICT_") else f"DICT_{name}"
        return BoardSpec(kind, cols, rows, square, _size_m(parts[3], spec), name)
    return BoardSpec(kind, cols, rows, square)


def board_from_mapping(mapping: dict[str, Any]) -> BoardSpec:
    """A board from a project-file ``[board]`` table (``{"spec": "chessboard:9x6:25mm"}``)."""
    if not isinstance(mapping, dict) or "spec" not in mapping:
        raise InputError(f"[board] needs a 'spec' key, e.g. spec = \"chessboard:9x6:25mm\"; got {mapping!r}")
    return parse_board(mapping["spec"])


def _size_m(text: str, spec: str) -> float:
    match = _SIZE.match(text)
    if not match:
        raise InputError(f"board spec {spec!r}: size {text!r} must be a number with mm, cm or m, e.g. 25mm")
    if not match.group(2):
        value = float(match.group(1))
        raise InputError(f"board spec {spec!r}: size {text!r} has no unit; write it with mm, cm or m (e.g. "
                         f"{value:g}m or {value:g}mm)")
    return float(match.group(1)) * _UNITS_M[match.group(2)]


def _fmt_mm(value_m: float) -> str:
    return f"{value_m * 1e3:.10g}mm"
