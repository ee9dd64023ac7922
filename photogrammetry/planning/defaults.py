"""The adjustment's defaults as the plan uses them: one place, so the plan predicts what a default run states.

The track model (``precision.TrackModel``) of a site: the frame rate given or the site's, a pass of
``TRACK_S`` through the cell, the constant-velocity prior's σ of the project file's ``[adjustment]`` default, the
head-centre height prior (``adjustment.coverage.DEFAULT_HEIGHTS_M``), the epoch's hold to it
(``AdjustmentSettings.track_height_epoch_sigma_m``), the site's fitted offset process and the head's
asymmetry bias (``observe.head.HEAD_ASYMMETRY_SIGMA_M``, what the adjust stage states for the head point).
"""

from __future__ import annotations

from photogrammetry.adjustment.coverage import DEFAULT_HEIGHTS_M
from photogrammetry.adjustment.problem import AdjustmentSettings
from photogrammetry.config import AdjustmentSection
from photogrammetry.errors import InputError
from photogrammetry.observe.head import HEAD_ASYMMETRY_SIGMA_M, HEAD_RADIUS_SIGMA_M
from photogrammetry.planning.grid import PixelNoise
from photogrammetry.planning.precision import TrackModel
from photogrammetry.planning.site import Site

TRACK_S = 10.0
"""Length (s) of the synthetic pass through a cell: long enough that the prior's span (a few tenths of a second
at walking noise) and the height's average are in their steady state."""
SIGMA_PX = 1.0
"""Pixel σ (px) where the site has no measured one: the tracker's median error on the ensemble test split
(docs/accuracy.md, "trk med px", pooled)."""
HEAD_POINT_HEIGHT_M = DEFAULT_HEIGHTS_M["head"][0]


def track_model(site: Site, fps: float | None = None, track_s: float = TRACK_S,
                motion_sigma_mps2: float | None = AdjustmentSection().motion_sigma_mps2,
                height_sigma_m: float | None = None, offset_sigma_m: float | None = None,
                offset_tau_s: float | None = None) -> TrackModel:
    """The default track model of ``site``; each argument given replaces its default (units in the names).
    Raises InputError when neither ``fps`` nor the site gives a frame rate."""
    rate = fps if fps is not None else site.fps
    if rate is None:
        raise InputError("the frame rate is unknown: give --fps (frames/s of the videos to be recorded)")
    mean, sigma = DEFAULT_HEIGHTS_M["head"]
    return TrackModel(rate, int(round(track_s * rate)) // 2 * 2 + 1, motion_sigma_mps2,
                      (mean, sigma if height_sigma_m is None else height_sigma_m),
                      AdjustmentSettings().track_height_epoch_sigma_m,
                      site.offset_sigma_m if offset_sigma_m is None else offset_sigma_m,
                      site.offset_tau_s if offset_tau_s is None else offset_tau_s, HEAD_ASYMMETRY_SIGMA_M)


def pixel_noise(sigma_px: float | None = None) -> PixelNoise:
    """The white pixel noise of cameras without a measured σ, and the head-radius term (``grid.PixelNoise``)."""
    return PixelNoise(SIGMA_PX if sigma_px is None else sigma_px, HEAD_RADIUS_SIGMA_M)
