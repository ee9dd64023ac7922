"""Choose the reader of a GNSS log by its suffix, then by its first bytes."""

from __future__ import annotations

from pathlib import Path

from georef.gnss.log import GnssLog
from georef.gnss.nmea import read_nmea
from georef.gnss.rtklib import read_pos
from georef.gnss.tables import read_csv_log, read_gpx
from photogrammetry.errors import InputError

READERS = {"nmea": read_nmea, "pos": read_pos, "csv": read_csv_log, "gpx": read_gpx}


def read_log(path: str | Path, fmt: str | None = None, gpx_track: str | None = None) -> GnssLog:
    """Read a GNSS log; ``fmt`` in {nmea, pos, csv, gpx} or None to decide by suffix, then by content;
    ``gpx_track`` names the track of a GPX file holding several (see ``read_gpx``).

    Raises InputError naming the file (and line) for unreadable, empty or binary logs.
    """
    p = Path(path)
    kind = fmt or sniff_format(p)
    if kind not in READERS:
        raise InputError(f"{p}: unknown GNSS log format {kind!r}; expected one of {', '.join(READERS)}")
    if kind == "gpx":
        return read_gpx(p, gpx_track)
    if gpx_track is not None:
        raise InputError(f"{p}: a GPX track ({gpx_track!r}) is given but the log is {kind}, not GPX")
    return READERS[kind](p)


def sniff_format(p: Path) -> str:
    """``nmea``, ``pos``, ``gpx`` or ``csv`` from the suffix, else from the first 4 kB."""
    by_suffix = {".nmea": "nmea", ".nma": "nmea", ".pos": "pos", ".csv": "csv", ".gpx": "gpx"}
    if p.suffix.lower() in by_suffix:
        return by_suffix[p.suffix.lower()]
    try:
        with open(p, "rb") as handle:
            head = handle.read(4096)
    except FileNotFoundError as exc:
        raise InputError(f"{p}: GNSS log not found") from exc
    except IsADirectoryError as exc:
        raise InputError(f"{p}: is a folder, expected a GNSS log") from exc
    if any(tag in head for tag in (b"$GP", b"$GN", b"$GL", b"$GA", b"$GB")):
        return "nmea"
    if head.lstrip().startswith(b"%"):
        return "pos"
    if b"<gpx" in head:
        return "gpx"
    return "nmea" if b"$" in head else "csv"
