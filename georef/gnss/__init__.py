"""GNSS log readers (NMEA 0183, RTKLIB .pos, CSV, GPX) into one :class:`GnssLog` type."""

from georef.gnss.dispatch import read_log
from georef.gnss.log import GnssLog, select_quality

__all__ = ["GnssLog", "read_log", "select_quality"]
