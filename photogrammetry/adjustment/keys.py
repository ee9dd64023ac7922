"""GTSAM key letters of the adjustment, defined in this one place."""

from __future__ import annotations

import gtsam

CAMERA = "x"  # gtsam.Pose3 T_world_cam of camera i
CALIBRATION = "k"  # gtsam.Cal3DS2 of camera i (self-calibration under priors)
CONTROL = "c"  # gtsam.Point3 of control/check point j (local ENU, m)
TIE = "l"  # gtsam.Point3 of static tie point j
TARGET = "p"  # gtsam.Point3 of target epoch j (one per epoch and track)
TRACK_HEIGHT = "h"  # Vector1: height (m) of track j's tracked point above the ground plane (its shape)


def camera(i: int) -> int:
    return gtsam.symbol(CAMERA, i)


def calibration(i: int) -> int:
    return gtsam.symbol(CALIBRATION, i)


def control(j: int) -> int:
    return gtsam.symbol(CONTROL, j)


def tie(j: int) -> int:
    return gtsam.symbol(TIE, j)


def target(j: int) -> int:
    return gtsam.symbol(TARGET, j)


def track_height(j: int) -> int:
    return gtsam.symbol(TRACK_HEIGHT, j)


def describe(key: int) -> str:
    """Readable name of a key, e.g. ``"x1"``."""
    return gtsam.Symbol(key).string()
