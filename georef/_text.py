"""Reading small text tables safely: decoded lines with their numbers, header names matched by meaning.

Written by hand because the csv module alone neither reports the file line of a bad value nor matches
header names by meaning; both are needed for one-line user errors.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from photogrammetry.errors import InputError


def read_lines(path: str | Path, what: str) -> list[tuple[int, str]]:
    """Return (line_number, text) of the non-empty, non-comment lines of a UTF-8 text file.

    Raises InputError naming the file for a missing file, binary content (NUL bytes, invalid UTF-8) or
    a file with no data lines.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError as exc:
        raise InputError(f"{p}: {what} file not found") from exc
    except IsADirectoryError as exc:
        raise InputError(f"{p}: is a folder, expected a {what} file") from exc
    if b"\x00" in raw:
        line = raw[: raw.index(b"\x00")].count(b"\n") + 1
        raise InputError(f"{p}, line {line}: binary data (NUL byte) in a {what} text file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"{p}, line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x}); expected a {what}") from exc
    lines = [(i + 1, s.strip()) for i, s in enumerate(text.splitlines())]
    lines = [(i, s) for i, s in lines if s and not s.startswith("#")]
    if not lines:
        raise InputError(f"{p}: empty {what} file (no data lines)")
    return lines


DELIMITERS = (",", ";", "\t")


def split_csv(text: str, delimiter: str = ",") -> list[str]:
    """Split one CSV line (quotes honoured) into stripped fields."""
    return [f.strip() for f in next(csv.reader(io.StringIO(text), delimiter=delimiter))] if text else []


def split_header(text: str) -> tuple[list[str], str]:
    """The fields of a CSV header line and the file's delimiter, sniffed from it.

    Principle: a header names its columns, so it holds at least one delimiter and no decimal numbers; the
    delimiter is whichever of comma, semicolon and tab the header holds most often (a spreadsheet's
    semicolon or tab export reads like a comma one; a tie keeps the comma)."""
    counts = {d: text.count(d) for d in DELIMITERS}
    delimiter = max(DELIMITERS, key=lambda d: (counts[d], d == ","))
    return split_csv(text, delimiter), delimiter


def find_column(header: Sequence[str], names: Sequence[str]) -> int | None:
    """Index of the first header field whose lower-cased name is in ``names``, or None."""
    lowered = [h.strip().lower() for h in header]
    for i, h in enumerate(lowered):
        if h in names:
            return i
    return None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def to_float(text: str, path: str | Path, line: int, column: str) -> float:
    """Parse a finite float; raises InputError naming file, line and column otherwise."""
    try:
        value = float(text)
    except (TypeError, ValueError) as exc:
        hint = ""
        if isinstance(text, str) and text.count(",") == 1 and _is_float(text.replace(",", ".")):
            hint = f"; a decimal comma? write {text.replace(',', '.')}"  # a spreadsheet's semicolon export
        raise InputError(f"{path}, line {line}: column {column!r} is not a number: {text!r}{hint}") from exc
    if not math.isfinite(value):
        raise InputError(f"{path}, line {line}: column {column!r} is {text!r}; expected a finite number")
    return value
