"""The common GNSS log type and the format dispatch.

Times are seconds since 1970-01-01T00:00 *in the log's own time scale* (``UTC`` for NMEA/GPX, ``GPST`` for
RTKLIB GPST output; no leap seconds are applied), or seconds of day (``UTC-time-of-day``) for an NMEA log
without RMC dates. Positions are WGS84 (lon_deg, lat_deg, h_ell_m).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from photogrammetry._validate import as_float_array, as_int_array
from photogrammetry.errors import InputError

QUALITIES = ("rtk-fixed", "rtk-float", "dgps", "single", "sbas", "ppp", "dead-reckoning", "manual", "reference",
             "unknown")
GPS_EPOCH_POSIX_S = 315964800.0  # 1980-01-06T00:00:00 as seconds after 1970-01-01 (calendar, no leap seconds)


@dataclass(frozen=True)
class GnssLog:
    """Positions from one GNSS log.

    Attributes:
        source: file name (for messages and reports).
        t_s: (N,) epoch times, seconds (see module docstring), strictly increasing.
        time_scale: ``UTC``, ``GPST`` or ``UTC-time-of-day``.
        lonlath: (N, 3) WGS84 longitude_deg, latitude_deg, ellipsoidal height_m (NaN height if unknown).
        quality: (N,) str, one of ``QUALITIES``.
        n_sats: (N,) satellites used (-1 unknown).
        sigma_enu_m: (N, 3) 1-σ east/north/up the receiver reports (NaN unknown).
        line: (N,) file line of each epoch.
        skipped: counts of lines not used, by reason (``checksum``, ``malformed``, ``no-fix``, ...).
        geoid_sep_m: (N,) geoid separation N (m) the receiver reports (NMEA GGA), or None when unknown.
    """

    source: str
    t_s: np.ndarray
    time_scale: str
    lonlath: np.ndarray
    quality: np.ndarray
    n_sats: np.ndarray
    sigma_enu_m: np.ndarray
    line: np.ndarray
    skipped: dict = field(default_factory=dict)
    geoid_sep_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = as_float_array(np.ravel(self.t_s), f"{self.source}: t_s", (None,))
        n = t.shape[0]
        if n > 1 and np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0)) + 1
            raise InputError(f"{self.source}, line {int(np.ravel(self.line)[k])}: epoch time does not increase")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "lonlath", as_float_array(self.lonlath, f"{self.source}: positions", (n, 3),
                                                           allow_nan=True))
        q = np.asarray(self.quality).astype(str)
        unknown = sorted(set(q.tolist()) - set(QUALITIES))
        if q.shape != (n,) or unknown:
            raise InputError(f"{self.source}: bad quality labels {unknown or q.shape}")
        q.setflags(write=False)
        object.__setattr__(self, "quality", q)
        object.__setattr__(self, "n_sats", as_int_array(self.n_sats, f"{self.source}: n_sats", n))
        object.__setattr__(self, "sigma_enu_m", as_float_array(self.sigma_enu_m, f"{self.source}: sigma", (n, 3),
                                                               allow_nan=True))
        object.__setattr__(self, "line", as_int_array(self.line, f"{self.source}: line", n))
        if self.geoid_sep_m is not None:
            object.__setattr__(self, "geoid_sep_m", as_float_array(np.ravel(self.geoid_sep_m),
                                                                   f"{self.source}: geoid separation", (n,),
                                                                   allow_nan=True))

    def geoid_separation_m(self) -> float | None:
        """The median geoid separation the receiver reported (m), None when it reported none."""
        if self.geoid_sep_m is None or not np.isfinite(self.geoid_sep_m).any():
            return None
        return float(np.nanmedian(self.geoid_sep_m))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def counts(self) -> dict[str, int]:
        """Epochs per quality label (labels with zero epochs left out)."""
        labels, n = np.unique(self.quality, return_counts=True)
        return {str(k): int(v) for k, v in zip(labels, n)}


def select_quality(log: GnssLog, qualities: tuple[str, ...]) -> GnssLog:
    """The epochs of ``log`` whose quality is in ``qualities`` (e.g. ``("rtk-fixed",)``)."""
    bad = sorted(set(qualities) - set(QUALITIES))
    if bad:
        raise InputError(f"unknown fix quality {bad}; expected some of {QUALITIES}")
    keep = np.isin(log.quality, qualities)
    return GnssLog(source=log.source, t_s=log.t_s[keep], time_scale=log.time_scale, lonlath=log.lonlath[keep],
                   quality=log.quality[keep], n_sats=log.n_sats[keep], sigma_enu_m=log.sigma_enu_m[keep],
                   line=log.line[keep], skipped={**log.skipped, "quality-filter": int((~keep).sum())},
                   geoid_sep_m=None if log.geoid_sep_m is None else log.geoid_sep_m[keep])

