"""Is a left/right pair of silhouettes one person? Tests beyond the epipolar gate.

The epipolar gate only checks that the two rays are coplanar with the baseline; the rays of two *different*
people can be coplanar too (two walkers on one epipolar plane), and then their closest approach lies at a
wrong depth. A wrong depth shows in two places, and both are tested here per paired epoch:

1. **Height above the ground** (needs the left camera's pose in the control points' frame and the ground
   plane fitted to them): the midpoint of the rays' closest approach must lie at a body-centre height above
   the ground people stand on. The band ``centre_band_m`` is what the body model allows: body heights
   1.0–2.2 m, the silhouette centroid at 0.5–0.58 of the height, the ray meeting point 12–14 cm below the
   body's volumetric centroid (docs/accuracy.md) and clipped/occluded silhouettes moving the centroid by up to
   a quarter of the body: [0.2, 1.5] m. The statistic is the distance outside the band over its σ
   (propagated from the pixel covariances through the triangulation), one degree of freedom. Rays meeting
   behind either camera are inconsistent outright.
2. **Box heights**: a body of height H at depth Z images ``h ≈ f · H / Z`` px tall, so ``H_v = h_v · Z_v / f_v``
   in each view v must agree (log ratio, 1 dof) and lie in ``body_height_m`` (the geometric mean, 1 dof). A box
   clipped by the image border measures only part of the body: it takes part in neither the two-sided ratio nor
   the lower size bound, but a part cannot be taller than the whole: beside an unclipped view the ratio is
   one-sided (the clipped view's H above the unclipped one's fails), and a body seen clipped in both views cannot
   be too *tall*. A box whose bottom edge stops short of the ground below the person is a part too (legs hidden
   by a car, a wall, a bench, or lost by the tracker): with the ground test, the rays' meeting point is dropped
   onto the ground plane and moved ``FEET_BEYOND_M`` away from the camera (the farthest a whole person's lowest
   visible point lies beyond its centre: half a stride plus the body's depth); a box bottom above that ground
   point's image by more than ``FEET_EDGE_SIGMAS`` box-edge σ has not seen the feet, and counts as clipped when
   the other view's box is whole. Not when it is a part too: a meeting point nearer than the person (a wrong
   partner, a merged silhouette) puts the ground below it lower in the image, so that a whole box seems to stop
   short; with both views parts nothing but the height band would test the pair's scale, so both boxes are then
   tested as measured.

The σ of each statistic comes from the pixel covariances (tracker + measured model error) propagated by a
numerical Jacobian of the triangulation (4 pixel inputs), plus a box-edge σ per view (``box_sigma``). An
epoch is consistent when the sum of its squared statistics is under χ²_k(``alpha``) (k = number of tests
that apply). A pair of tracks is one person when at least ``min_consistent_fraction`` of its paired epochs
are consistent: a true pair fails in a fraction ``1 − alpha`` plus its clipped/occluded epochs; two different
people fail in most epochs because their depths differ systematically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from photogrammetry.camera import StereoCalibration
from photogrammetry.errors import InputError

REASONS = ("height", "box_ratio", "size", "behind")
FEET_BEYOND_M = 0.35  # farthest a whole person's lowest visible point lies beyond its centre, away from a camera (m)
FEET_EDGE_SIGMAS = 3.0  # a box bottom this many box-edge σ above that point's image has not seen the feet


@dataclass(frozen=True)
class PersonGeometry:
    """What the one-person tests know of the world.

    Attributes:
        T_world_left: (4, 4) left camera → control frame (local ENU), or None (no height test).
        ground_plane: ``(a, b, c)`` of the ground ``u = a e + b n + c`` in that frame, or None.
        centre_band_m: plausible height (m) of the rays' meeting point above the ground.
        body_height_m: plausible body heights (m).
        box_edge_sigma_px: σ of one box edge (px) beyond the relative term; box_rel_sigma: relative σ of a
            box height (segmentation of head and feet, pose difference between views).
        alpha: confidence of the per-epoch χ² gate; min_consistent_fraction: share of a pair's epochs that
            must pass for the pair to be one person.
        border_px: a box within this distance of the image border is clipped.
    """

    T_world_left: np.ndarray | None = None
    ground_plane: tuple[float, float, float] | None = None
    centre_band_m: tuple[float, float] = (0.2, 1.5)
    body_height_m: tuple[float, float] = (1.0, 2.3)
    box_edge_sigma_px: float = 1.5
    box_rel_sigma: float = 0.06
    alpha: float = 0.999
    min_consistent_fraction: float = 0.5
    border_px: float = 2.0

    def __post_init__(self) -> None:
        if (self.T_world_left is None) != (self.ground_plane is None):
            raise InputError("PersonGeometry: T_world_left and ground_plane come together (both or neither)")
        if not 0 < self.alpha < 1 or not 0 < self.min_consistent_fraction <= 1:
            raise InputError(f"PersonGeometry: alpha and min_consistent_fraction must be in (0, 1], got "
                             f"{self.alpha}, {self.min_consistent_fraction}")


@dataclass(frozen=True)
class OnePersonTest:
    """Per-epoch result of ``one_person_test`` (N paired epochs).

    Attributes: xyz_left_m (N, 3) rays' meeting point in the left camera frame; height_m (N,) above the
    ground (NaN without ground); body_height_m (N, 2) H of each view (NaN where unusable); z (N, 3) the three
    statistics in σ (NaN where the test does not apply); consistent (N,) bool; reason (N,) the worst test's
    name for inconsistent epochs ("" otherwise).
    """

    xyz_left_m: np.ndarray
    height_m: np.ndarray
    body_height_m: np.ndarray
    z: np.ndarray
    consistent: np.ndarray
    reason: np.ndarray


def rays_meet(stereo: StereoCalibration, xy_l: np.ndarray, xy_r: np.ndarray) -> np.ndarray:
    """(N, 3) midpoint of the closest approach of the two rays, left camera frame (normalised inputs)."""
    R, t = stereo.R_right_left, stereo.t_right_left_m
    c_r = -R.T @ t
    d_l = np.column_stack([xy_l, np.ones(len(xy_l))])
    d_r = np.column_stack([xy_r, np.ones(len(xy_r))]) @ R  # R.T @ d for each row
    a, b, c = np.sum(d_l * d_l, 1), np.sum(d_l * d_r, 1), np.sum(d_r * d_r, 1)
    w = -c_r
    d, e = np.sum(d_l * w, 1), np.sum(d_r * w, 1)
    den = np.where(np.abs(a * c - b * b) > 1e-12, a * c - b * b, 1e-12)
    s = (b * e - c * d) / den  # along the left ray from the origin: p_l = s d_l
    u = (a * e - b * d) / den  # along the right ray from c_r: p_r = c_r + u d_r
    return 0.5 * (s[:, None] * d_l + (c_r + u[:, None] * d_r))


def _features(stereo: StereoCalibration, geometry: PersonGeometry, uv: np.ndarray, h_box: np.ndarray):
    """Meeting point, height above ground and log body heights for (N, 4) pixels [ul, vl, ur, vr]."""
    cl, cr = stereo.left.camera, stereo.right.camera
    xy_l = cl.normalized_from_pixels(uv[:, :2])
    xy_r = cr.normalized_from_pixels(uv[:, 2:])
    X = rays_meet(stereo, xy_l, xy_r)
    if geometry.T_world_left is not None:
        T = geometry.T_world_left
        W = X @ T[:3, :3].T + T[:3, 3]
        a, b, c = geometry.ground_plane
        height = W[:, 2] - (a * W[:, 0] + b * W[:, 1] + c)
    else:
        height = np.full(len(X), np.nan)
    z_l = X[:, 2]
    z_r = (X @ stereo.R_right_left.T + stereo.t_right_left_m)[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ln_h = np.column_stack([np.log(h_box[:, 0] * z_l / cl.fy), np.log(h_box[:, 1] * z_r / cr.fy)])
    return X, height, ln_h


def feet_hidden(stereo: StereoCalibration, geometry: PersonGeometry, X_left_m: np.ndarray,
                boxes: list[np.ndarray]) -> np.ndarray:
    """(N, 2) whether each view's box stops short of the ground below the rays' meeting point ``X_left_m``
    (left camera frame, m): its bottom edge (px) lies above the image of the ground point ``FEET_BEYOND_M``
    beyond the meeting point's, away from that camera, by more than ``FEET_EDGE_SIGMAS`` box-edge σ (module
    docstring). False everywhere without the ground test."""
    hidden = np.zeros((len(X_left_m), 2), bool)
    if geometry.T_world_left is None:
        return hidden
    T_wl = geometry.T_world_left
    T_wr = T_wl @ np.linalg.inv(stereo.T_right_left)
    a, b, c = geometry.ground_plane
    W = X_left_m @ T_wl[:3, :3].T + T_wl[:3, 3]
    for v, (camera, T_wc) in enumerate(((stereo.left.camera, T_wl), (stereo.right.camera, T_wr))):
        away = W[:, :2] - T_wc[:2, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            en = W[:, :2] + FEET_BEYOND_M * away / np.linalg.norm(away, axis=1, keepdims=True)
        ground = np.column_stack([en, a * en[:, 0] + b * en[:, 1] + c])
        in_cam = (ground - T_wc[:3, 3]) @ T_wc[:3, :3]
        front = in_cam[:, 2] > 0
        row = np.full(len(W), np.nan)
        row[front] = camera.project(in_cam[front])[:, 1]
        bottom = boxes[v][:, 1] + boxes[v][:, 3]
        with np.errstate(invalid="ignore"):
            hidden[:, v] = bottom < row - FEET_EDGE_SIGMAS * geometry.box_edge_sigma_px
    return hidden


def one_person_test(
    stereo: StereoCalibration,
    uv_left_px: np.ndarray,
    uv_right_px: np.ndarray,
    cov_left_px2: np.ndarray,
    cov_right_px2: np.ndarray,
    box_left_xywh_px: np.ndarray | None,
    box_right_xywh_px: np.ndarray | None,
    geometry: PersonGeometry,
) -> OnePersonTest:
    """Test N paired epochs (distorted pixels, (N, 2, 2) covariances incl. model error, boxes or None)."""
    uv = np.column_stack([uv_left_px, uv_right_px]).astype(float)
    n = len(uv)
    cov = np.zeros((n, 4, 4))
    cov[:, :2, :2], cov[:, 2:, 2:] = cov_left_px2, cov_right_px2
    have_box = box_left_xywh_px is not None and box_right_xywh_px is not None
    boxes = [np.asarray(b, float) for b in (box_left_xywh_px, box_right_xywh_px)] if have_box else None
    h_box = np.column_stack([boxes[0][:, 3], boxes[1][:, 3]]) if have_box else np.full((n, 2), np.nan)
    X, height, ln_h = _features(stereo, geometry, uv, h_box)
    # numerical Jacobian of (height, ln H_l, ln H_r) with respect to the 4 pixel inputs
    step = 0.5
    J = np.zeros((n, 3, 4))
    for k in range(4):
        du = np.zeros(4)
        du[k] = step
        _, hp, lp = _features(stereo, geometry, uv + du, h_box)
        _, hm, lm = _features(stereo, geometry, uv - du, h_box)
        J[:, 0, k] = (hp - hm) / (2 * step)
        J[:, 1:, k] = (lp - lm) / (2 * step)
    S = J @ cov @ J.transpose(0, 2, 1)
    z = np.full((n, 3), np.nan)
    lo, hi = geometry.centre_band_m
    if geometry.T_world_left is not None:
        excess = np.where(height < lo, height - lo, np.where(height > hi, height - hi, 0.0))
        z[:, 0] = excess / np.sqrt(np.maximum(S[:, 0, 0], 1e-12))
    body = np.full((n, 2), np.nan)
    if have_box:
        sizes = [stereo.left.camera.size, stereo.right.camera.size]
        clipped = np.zeros((n, 2), bool)
        for v, (box, (w_img, h_img)) in enumerate(zip(boxes, sizes)):
            m = geometry.border_px
            clipped[:, v] = ((box[:, 0] <= m) | (box[:, 1] <= m) | (box[:, 0] + box[:, 2] >= w_img - 1 - m)
                             | (box[:, 1] + box[:, 3] >= h_img - 1 - m))
        hidden = feet_hidden(stereo, geometry, X, boxes)  # a box that has not seen the feet is a part too ...
        one_whole = ~(clipped | hidden).all(1)  # ... when the other view measures the whole body
        clipped |= hidden & one_whole[:, None]
        valid = np.isfinite(ln_h) & (h_box > 0)
        rel2 = (geometry.box_edge_sigma_px * np.sqrt(2) / np.where(h_box > 0, h_box, 1.0)) ** 2 \
            + geometry.box_rel_sigma**2
        var_l = S[:, 1, 1] + rel2[:, 0]
        var_r = S[:, 2, 2] + rel2[:, 1]
        var_ratio = var_l + var_r - 2 * S[:, 1, 2]
        both = valid.all(1) & ~clipped.any(1)
        z[both, 1] = (ln_h[both, 0] - ln_h[both, 1]) / np.sqrt(var_ratio[both])
        # one view clipped: its part of the body cannot be taller than the whole the other view measures
        one = valid.all(1) & (clipped.sum(1) == 1)
        part_minus_whole = np.where(clipped[:, 0], 1.0, -1.0) * (ln_h[:, 0] - ln_h[:, 1])
        z[one, 1] = np.maximum(part_minus_whole[one], 0.0) / np.sqrt(var_ratio[one])
        # size: mean log height over the unclipped views (or the upper bound only from clipped ones)
        ln_lo, ln_hi = np.log(geometry.body_height_m)
        for v in (0, 1):
            body[valid[:, v], v] = np.exp(ln_h[valid[:, v], v])
        use = valid & ~clipped
        cnt = use.sum(1)
        mean_use = np.where(cnt > 0, np.nansum(np.where(use, ln_h, 0.0), 1) / np.maximum(cnt, 1), np.nan)
        var_use = np.where(cnt == 2, 0.25 * (var_l + var_r + 2 * S[:, 1, 2]), np.where(use[:, 0], var_l, var_r))
        size_z = np.where(mean_use < ln_lo, mean_use - ln_lo, np.where(mean_use > ln_hi, mean_use - ln_hi, 0.0))
        z[cnt > 0, 2] = size_z[cnt > 0] / np.sqrt(var_use[cnt > 0])
        # only clipped views: a part of a body cannot be taller than a body
        only_clipped = (cnt == 0) & valid.any(1)
        if only_clipped.any():
            ln_max = np.nanmin(np.where(valid, ln_h, np.inf), 1)  # the smaller part is the safer bound
            var_c = np.where(valid[:, 0], var_l, var_r)
            zc = np.maximum(ln_max - ln_hi, 0.0) / np.sqrt(var_c)
            z[only_clipped, 2] = zc[only_clipped]
    applies = np.isfinite(z)
    q = np.nansum(z**2, 1)
    k = applies.sum(1)
    gate = np.where(k > 0, chi2.ppf(geometry.alpha, np.maximum(k, 1)), np.inf)
    z_r = (X @ stereo.R_right_left.T + stereo.t_right_left_m)[:, 2]
    behind = (X[:, 2] <= 0) | (z_r <= 0) | ~np.isfinite(X).all(1)  # rays that meet behind a camera
    consistent = (q <= gate) & ~behind
    worst = np.argmax(np.where(applies, z**2, -1.0), 1)
    reason = np.where(consistent, "", np.where(behind, "behind", np.array(REASONS)[worst]))
    return OnePersonTest(X, height, body, z, consistent, reason)
