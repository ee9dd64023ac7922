"""NMEA 0183 reader (pynmea2): GGA positions with fix quality, RMC dates; bad lines are counted, never fatal.

The ellipsoidal height is GGA altitude (MSL) + geoid separation, as the receiver reports them (NaN when
the separation field is empty). GGA carries only the time of day: the date comes from the RMC sentences
(the latest one seen, or the first one for GGAs before it), with a day roll when the time of day wraps.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np
import pynmea2

from georef.gnss.log import GnssLog
from photogrammetry.errors import InputError

GGA_QUALITY = {1: "single", 2: "dgps", 3: "single", 4: "rtk-fixed", 5: "rtk-float", 6: "dead-reckoning",
               7: "manual", 9: "sbas"}
_PARSE_ERRORS = (pynmea2.ParseError, ValueError, TypeError, AttributeError, IndexError, KeyError, AssertionError)


def read_nmea(path: str | Path) -> GnssLog:
    """Read the GGA fixes of an NMEA log (all qualities > 0; use ``select_quality`` to filter).

    Returns a GnssLog whose ``skipped`` counts ``checksum`` (bad checksum), ``malformed`` (not parseable,
    or not text), ``no-fix`` (GGA quality 0 or empty position), ``other-sentence`` (valid, not GGA/RMC; also
    sentences pynmea2 does not know, such as ``$GNTHS``, and gpsd's JSON reports),
    ``no-date`` (GGAs timed by time of day only) and ``repeated-time`` (a GGA with the previous time).
    Raises InputError naming the file when no line holds a GGA fix (empty, binary or non-NMEA file).
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError as exc:
        raise InputError(f"{p}: NMEA log not found") from exc
    skipped = {"checksum": 0, "malformed": 0, "no-fix": 0, "other-sentence": 0, "repeated-time": 0}
    gga: list[tuple] = []  # (line, time of day, lon, lat, h_ell, quality, n_sats, number of RMCs before it)
    rmc: list[tuple[dt.date, float]] = []  # (date, time of day s)
    n_text = 0
    for lineno, raw_line in enumerate(raw.split(b"\n"), start=1):
        line = raw_line.strip()
        if not line or line.startswith(b"#"):
            continue
        if _is_gpsd_json(line):  # gpsd logs interleave its JSON reports ({"class":"TPV",...}) with NMEA
            skipped["other-sentence"] += 1
            n_text += 1
            continue
        start = line.find(b"$")
        try:
            text = line[start:].decode("ascii") if start >= 0 else None
        except UnicodeDecodeError:
            text = None
        if text is None:
            skipped["malformed"] += 1
            continue
        n_text += 1
        try:
            msg = pynmea2.parse(text, check=True)
        except pynmea2.ChecksumError:
            skipped["checksum"] += 1
            continue
        except pynmea2.SentenceTypeError:  # well-formed, of a type pynmea2 does not know ($GNTHS heading, ...)
            skipped["other-sentence"] += 1
            continue
        except _PARSE_ERRORS:
            skipped["malformed"] += 1
            continue
        kind = getattr(msg, "sentence_type", "")
        try:
            if kind == "RMC":
                if msg.datestamp is not None and msg.timestamp is not None:
                    rmc.append((msg.datestamp, _seconds_of_day(msg.timestamp)))
                continue
            if kind != "GGA":
                skipped["other-sentence"] += 1
                continue
            quality = int(msg.gps_qual or 0)
            if quality == 0 or not msg.lat or not msg.lon or msg.timestamp is None:
                skipped["no-fix"] += 1
                continue
            alt = float(msg.altitude) if msg.altitude not in (None, "") else np.nan
            sep = float(msg.geo_sep) if msg.geo_sep not in ("", None) else np.nan
            n_sats = int(msg.num_sats) if str(msg.num_sats or "").isdigit() else -1
            lat, lon = float(msg.latitude), float(msg.longitude)
            if not (abs(lat) <= 90 and abs(lon) <= 180 and np.isfinite(lat) and np.isfinite(lon)):
                raise ValueError("position out of range")
            gga.append((lineno, _seconds_of_day(msg.timestamp), lon, lat, alt + sep, quality, n_sats, len(rmc), sep))
        except _PARSE_ERRORS:
            skipped["malformed"] += 1
    if not gga:
        what = "empty" if n_text == 0 and skipped["malformed"] == 0 else "no GGA fix in"
        if n_text == 0 and skipped["malformed"]:
            what = "binary or non-NMEA data in"
        raise InputError(f"{p}, line 1: {what} NMEA log ({sum(skipped.values())} lines skipped: {_fmt(skipped)})")
    t_s, scale = _absolute_times(gga, rmc)
    keep = np.concatenate([[True], np.diff(t_s) > 0])
    # a GGA whose time does not increase (repeat, or a jump back) is dropped, not fatal
    while not np.all(np.diff(t_s[keep]) > 0):
        idx = np.nonzero(keep)[0]
        bad = idx[1:][np.diff(t_s[idx]) <= 0]
        keep[bad] = False
    skipped["repeated-time"] = int((~keep).sum())
    rows = [g for g, k in zip(gga, keep) if k]
    if scale == "UTC-time-of-day":
        skipped["no-date"] = len(rows)
    return GnssLog(
        source=str(p), t_s=t_s[keep], time_scale=scale,
        lonlath=np.array([[r[2], r[3], r[4]] for r in rows]),
        quality=np.array([GGA_QUALITY.get(r[5], "unknown") for r in rows]),
        n_sats=np.array([r[6] for r in rows]), sigma_enu_m=np.full((len(rows), 3), np.nan),
        line=np.array([r[0] for r in rows]), skipped=skipped, geoid_sep_m=np.array([r[8] for r in rows]),
    )


def _absolute_times(gga: list, rmc: list[tuple[dt.date, float]]) -> tuple[np.ndarray, str]:
    """Seconds since 1970 (UTC) from GGA times of day and RMC dates, or seconds of day without dates.

    Each GGA takes the date of the latest RMC before it (the first RMC for GGAs before any), moved by a
    day when the two times of day are more than 12 h apart (a midnight between them).
    """
    tod = np.array([r[1] for r in gga])
    if not rmc:
        return tod, "UTC-time-of-day"
    out = np.empty(len(gga))
    for k, r in enumerate(gga):
        date, ref_tod = rmc[max(r[7] - 1, 0)]
        if tod[k] - ref_tod > 43200:
            date = date - dt.timedelta(days=1)
        elif ref_tod - tod[k] > 43200:
            date = date + dt.timedelta(days=1)
        out[k] = dt.datetime(date.year, date.month, date.day, tzinfo=dt.UTC).timestamp() + tod[k]
    return out, "UTC"


def _is_gpsd_json(line: bytes) -> bool:
    """A gpsd JSON report (``{"class": "TPV", ...}``): a JSON object with a ``class`` member."""
    if not line.startswith(b"{"):
        return False
    try:
        obj = json.loads(line)
    except ValueError:
        return False
    return isinstance(obj, dict) and "class" in obj


def _seconds_of_day(t: dt.time) -> float:
    return t.hour * 3600 + t.minute * 60 + t.second + t.microsecond * 1e-6


def _fmt(counts: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "none"
