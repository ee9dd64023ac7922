"""Static background tie points between two fixed cameras, kept across time.

1. Features (SIFT, or ORB) on the first frame of each camera (optionally masked), matched left↔right with
   Lowe's ratio test and a mutual check, then RANSAC on the fundamental matrix (``cv2.findFundamentalMat``).
2. Kept across time: every match is followed through the later frames of its camera by pyramidal
   Lucas–Kanade from the first frame (a static point must stay put). Points lost, or scattering more than
   ``max_scatter_px``, in either camera are dropped (movers, occluded points, flicker).
3. Each kept point's pixel is the mean over the frames, its covariance the scatter over the frames divided
   by their number, plus ``min_sigma_px``² for the detector's own localisation error, which averaging over
   frames does not remove (on the rendered demo scene the left/right residuals were ≈ 0.15 px median, 0.5 px
   at the 90th percentile while the temporal scatter was ≈ 0: a 0.05 px floor made the snooping flag them).
The output is the tie rows of an ``Observations`` table (frame −1: valid for every frame of fixed cameras).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.observations import Observations

_LK = {"winSize": (21, 21), "maxLevel": 3,
       "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)}


@dataclass(frozen=True)
class TieMatches:
    """Left↔right matches of one image pair: (M, 2) pixels in each image and the (3, 3) RANSAC F."""

    uv_left_px: np.ndarray
    uv_right_px: np.ndarray
    F: np.ndarray


def _gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise InputError(f"tie points: expected a grayscale or BGR image, got shape {np.shape(image)}")
    return img if img.dtype == np.uint8 else cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def _detector(name: str, max_features: int):
    if name == "sift":
        return cv2.SIFT_create(nfeatures=max_features), cv2.NORM_L2
    if name == "orb":
        return cv2.ORB_create(nfeatures=max_features), cv2.NORM_HAMMING
    raise InputError(f"tie points: detector must be 'sift' or 'orb', got {name!r}")


@dataclass(frozen=True)
class Features:
    """Keypoints of one image: (N, 2) pixel positions and their (N, D) descriptors (None when there are none),
    from ``detector`` ("sift": float32 descriptors, "orb": uint8)."""

    uv_px: np.ndarray
    descriptors: np.ndarray | None
    detector: str


def detect_features(image: np.ndarray, detector: str = "sift", max_features: int = 4000,
                    mask: np.ndarray | None = None) -> Features:
    """Keypoints and descriptors of one image (mask: uint8, non-zero = usable)."""
    det, _ = _detector(detector, max_features)
    keypoints, descriptors = det.detectAndCompute(_gray(image), mask)
    uv = np.array([k.pt for k in keypoints], dtype=np.float64).reshape(-1, 2)
    return Features(uv, descriptors, detector)


def match_features(left: Features, right: Features, ratio: float = 0.75, ransac_px: float = 1.0) -> TieMatches:
    """Match two images' features: ratio test, mutual best, RANSAC on F (threshold ``ransac_px``).

    Raises InputError when an image has fewer than 8 features or fewer than 8 matches survive.
    """
    if left.detector != right.detector:
        raise InputError(f"tie points: cannot match {left.detector} features with {right.detector} features")
    norm = {"sift": cv2.NORM_L2, "orb": cv2.NORM_HAMMING}.get(left.detector)
    if norm is None:
        raise InputError(f"tie points: detector must be 'sift' or 'orb', got {left.detector!r}")
    dl, dr = left.descriptors, right.descriptors
    if dl is None or dr is None or len(left.uv_px) < 8 or len(right.uv_px) < 8:
        raise InputError("tie points: fewer than 8 features in an image (texture-less background or a bad mask)")
    matcher = cv2.BFMatcher(norm)
    fwd = matcher.knnMatch(dl, dr, k=2)
    back = {m[0].queryIdx: m[0].trainIdx for m in matcher.knnMatch(dr, dl, k=2) if m}
    good = [m[0] for m in fwd if len(m) == 2 and m[0].distance < ratio * m[1].distance
            and back.get(m[0].trainIdx) == m[0].queryIdx]
    if len(good) < 8:
        raise InputError(f"tie points: only {len(good)} left-right matches pass the ratio test (need 8)")
    pl = left.uv_px[[m.queryIdx for m in good]]
    pr = right.uv_px[[m.trainIdx for m in good]]
    # SIFT puts several keypoints (one per dominant orientation) at one location: keep one match per place,
    # else the same measurement enters the adjustment twice as two "independent" tie points.
    _, first = np.unique(np.round(np.hstack([pl, pr]) * 2.0), axis=0, return_index=True)
    first = np.sort(first)
    pl, pr = pl[first], pr[first]
    if len(pl) < 8:
        raise InputError(f"tie points: only {len(pl)} distinct left-right matches (need 8)")
    F, inl = cv2.findFundamentalMat(pl, pr, cv2.FM_RANSAC, ransac_px, 0.999)
    if F is None or inl is None:
        raise InputError("tie points: RANSAC found no consistent fundamental matrix")
    keep = inl.ravel().astype(bool)
    return TieMatches(pl[keep], pr[keep], F[:3])


def match_pair(
    image_left: np.ndarray,
    image_right: np.ndarray,
    detector: str = "sift",
    max_features: int = 4000,
    ratio: float = 0.75,
    ransac_px: float = 1.0,
    mask_left: np.ndarray | None = None,
    mask_right: np.ndarray | None = None,
) -> TieMatches:
    """Match features of two images (``detect_features`` on each, then ``match_features``).

    Masks (uint8, non-zero = usable) exclude e.g. moving regions. Raises InputError when fewer than 8
    matches survive (F cannot be estimated).
    """
    return match_features(detect_features(image_left, detector, max_features, mask_left),
                          detect_features(image_right, detector, max_features, mask_right), ratio, ransac_px)


def _follow(frames: Sequence[np.ndarray], uv0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, M, 2) positions of points through the frames (LK from frame 0) and (T, M) found flags."""
    g0 = _gray(frames[0])
    p0 = uv0.astype(np.float32).reshape(-1, 1, 2)
    pos = [uv0.astype(np.float64)]
    found = [np.ones(len(uv0), dtype=bool)]
    for f in frames[1:]:
        p1, st, _ = cv2.calcOpticalFlowPyrLK(g0, _gray(f), p0, p0.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **_LK)
        pos.append(p1.reshape(-1, 2).astype(np.float64))
        found.append(st.ravel().astype(bool))
    return np.stack(pos), np.stack(found)


def tie_observations(
    frames_left: Sequence[np.ndarray],
    frames_right: Sequence[np.ndarray],
    camera_names: tuple[str, str] = ("left", "right"),
    detector: str = "sift",
    max_scatter_px: float = 0.5,
    min_sigma_px: float = 0.25,
    min_found_fraction: float = 0.9,
    id_prefix: str = "tie",
    features: tuple[Features, Features] | None = None,
    **match_kwargs,
) -> Observations:
    """Tie-point rows (kind ``"tie"``, frame −1) from synchronised frames of two fixed cameras.

    Args:
        frames_left, frames_right: the same number (≥ 1) of frames of each camera.
        max_scatter_px: drop a point whose RMS scatter about its mean exceeds this in either camera (px).
        min_sigma_px: σ of the detector's localisation, added to the averaged scatter (px).
        min_found_fraction: drop a point that LK loses in more than this fraction of frames.
        id_prefix: point ids are ``<prefix><n>`` (default "tie": distinct from the usual control ids T01, T1, ...).
        features: the first frames' features when already detected (``detect_features``; then ``detector``,
            masks and max_features are theirs and match_kwargs may hold only ratio and ransac_px).
        match_kwargs: passed to ``match_pair`` (ratio, ransac_px, masks, max_features).
    """
    if len(frames_left) == 0 or len(frames_left) != len(frames_right):
        raise InputError(f"tie points: need equal, non-zero frame counts, got {len(frames_left)}/{len(frames_right)}")
    if features is None:
        m = match_pair(frames_left[0], frames_right[0], detector=detector, **match_kwargs)
    else:
        m = match_features(*features, **match_kwargs)
    means, covs = [], []
    keep = np.ones(len(m.uv_left_px), dtype=bool)
    for frames, uv0 in ((frames_left, m.uv_left_px), (frames_right, m.uv_right_px)):
        pos, found = _follow(frames, uv0)
        keep &= found.mean(axis=0) >= min_found_fraction
        w = found[..., None].astype(float)
        n = np.maximum(found.sum(axis=0), 1)
        mean = (pos * w).sum(axis=0) / n[:, None]
        dev = (pos - mean) * w
        scatter = np.einsum("tmi,tmj->mij", dev, dev) / np.maximum(n - 1, 1)[:, None, None]
        keep &= np.sqrt(np.trace(scatter, axis1=1, axis2=2)) <= max_scatter_px
        cov = scatter / n[:, None, None] + min_sigma_px**2 * np.eye(2)
        means.append(mean)
        covs.append(cov)
    idx = np.flatnonzero(keep)
    rows = []
    for c, name in enumerate(camera_names):
        for k, j in enumerate(idx.tolist()):
            rows.append((name, -1, 0.0, f"{id_prefix}{k + 1}", "tie", means[c][j, 0], means[c][j, 1], covs[c][j]))
    return Observations.from_rows(camera_names, rows)
