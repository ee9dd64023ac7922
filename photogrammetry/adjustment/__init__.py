"""Bundle adjustment of all epochs in one GTSAM factor graph (seed 000, section 3.3, eq. 1–2).

Public entry point: ``adjust(observations, calibrations, control_points, settings, stereo=None)``.
"""

from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings
from photogrammetry.adjustment.solve import adjust

__all__ = ["AdjustmentResult", "AdjustmentSettings", "adjust"]
