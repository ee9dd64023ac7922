"""Are the two videos (or the stereo pairs) the wrong way round? A geometric test on matched image points.

Principle: the stereo calibration fixes which camera is left: matched points of the two videos lie on
their epipolar lines under ``F`` (left → right). With the videos (or the calibration pairs) exchanged they
lie on the lines of the exchanged geometry instead and miss ``F``'s by many pixels. The test compares the
median symmetric epipolar distance of the matches as given with that of the same matches exchanged; the
videos are declared swapped when the exchanged reading fits within ``fit_px`` and the given one misses by
more than ``ratio`` times as much (and ``min_px``). A parallel rig (cameras side by side, looking the same
way) has the same epipolar lines either way round: there the triangulated points tell, as the exchanged
videos put the scene behind the cameras (disparity of the wrong sign). The videos are then declared swapped
when more than ``front_fraction`` of the points are in front of both cameras exchanged and fewer than
``1 - front_fraction`` as given. Tie-point matches are found by RANSAC on their own F, so they are right
matches whichever way round the cameras are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.association import signed_epipolar_distance_px
from photogrammetry.camera import StereoCalibration


@dataclass(frozen=True)
class SwapTest:
    """Median epipolar distances (px) as given and exchanged, the number of matches, and the verdict."""

    given_px: float
    exchanged_px: float
    n: int
    swapped: bool
    front_given: float = float("nan")  # fraction of triangulated points in front of both cameras
    front_exchanged: float = float("nan")

    def message(self, left: str, right: str) -> str:
        return (f"the {left} and {right} videos look swapped (or the [stereo] pairs_left/pairs_right): {self.n} "
                f"matched background points miss the stereo calibration's epipolar lines by {self.given_px:.1f} "
                f"px (median) as given and by {self.exchanged_px:.2f} px with the two videos exchanged, and "
                f"{100 * self.front_given:.0f} % as given vs {100 * self.front_exchanged:.0f} % exchanged "
                f"triangulate in front of both cameras; exchange the video paths of [cameras.{left}] and "
                f"[cameras.{right}]")


def swap_test(stereo: StereoCalibration, uv_left_px: np.ndarray, uv_right_px: np.ndarray, *, fit_px: float = 3.0,
              min_px: float = 5.0, ratio: float = 5.0, min_matches: int = 12,
              front_fraction: float = 0.8) -> SwapTest:
    """The module docstring's test on (N, 2) matched distorted pixels of the left and right videos."""
    uv_left_px = np.asarray(uv_left_px, dtype=float).reshape(-1, 2)
    uv_right_px = np.asarray(uv_right_px, dtype=float).reshape(-1, 2)
    n = len(uv_left_px)
    if n < min_matches:
        return SwapTest(float("nan"), float("nan"), n, False)
    given = float(np.median(np.abs(signed_epipolar_distance_px(stereo, uv_left_px, uv_right_px))))
    exchanged = float(np.median(np.abs(signed_epipolar_distance_px(stereo, uv_right_px, uv_left_px))))
    front_given = _in_front(stereo, uv_left_px, uv_right_px)
    front_exchanged = _in_front(stereo, uv_right_px, uv_left_px)
    by_lines = exchanged <= fit_px and given >= max(min_px, ratio * exchanged)
    by_depth = given <= fit_px and front_exchanged >= front_fraction and front_given <= 1 - front_fraction
    return SwapTest(given, exchanged, n, by_lines or by_depth, front_given, front_exchanged)


def _in_front(stereo: StereoCalibration, uv_left_px: np.ndarray, uv_right_px: np.ndarray) -> float:
    """Fraction of the matches whose midpoint triangulation lies in front of both cameras (left frame)."""
    T = stereo.T_right_left
    xl = np.column_stack([stereo.left.camera.normalized_from_pixels(uv_left_px), np.ones(len(uv_left_px))])
    xr = np.column_stack([stereo.right.camera.normalized_from_pixels(uv_right_px), np.ones(len(uv_right_px))])
    R, t = T[:3, :3], T[:3, 3]
    c_r = -R.T @ t  # right camera centre in the left frame
    d_r = xr @ R  # right rays in the left frame (R^T x_r per row)
    # least-squares depths (a along the left ray, b along the right ray) of the closest points of the two rays
    aa, bb, ab = np.sum(xl * xl, 1), np.sum(d_r * d_r, 1), np.sum(xl * d_r, 1)
    ac, bc = xl @ c_r, d_r @ c_r
    det = aa * bb - ab**2
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (bb * ac - ab * bc) / det
        b = (ab * ac - aa * bc) / det
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.mean((a > 0) & (b > 0) & ok))
