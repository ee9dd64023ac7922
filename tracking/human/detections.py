"""Validated per-frame detections of the human tracker: masks, boxes, centroids, moments, covariance.

A detection's reference point is the weighted centroid of its silhouette mask in distorted pixels
(OpenCV convention: (0, 0) is the centre of the top-left pixel). Its 2D covariance is derived from the
blob: a silhouette boundary that is uncertain by ``edge_sigma_px`` along its normal, with errors correlated
over ``edge_corr_px`` of boundary, moves the centroid by

    Cov(c) = edge_sigma_px² · edge_corr_px / A² · Σ_boundary (x - c)(x - c)ᵀ     (px²)

(A = mask area), plus a floor, plus a term along each axis where the blob is clipped by the image
border or the processing region (a clipped silhouette's centroid is biased towards the inside).

A detection also measures its **head point** (``measure_head``): u the weighted centroid column of the
silhouette's crown (the top half of the head, ``CROWN_FRACTION`` of its height), v the top edge of the silhouette
(the pixel boundary above the top row). It is the image of the top of the head, the body part that no shadow on the
ground, no foot spread of the gait and no lower occluder (a bench, a car, the crowd in front) changes: the
silhouette's bottom and sides, and with them its centroid, move with all of those. NaN when the head is cut by the
image or the processing region.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.human.arrays import optional_rows


@dataclass(frozen=True)
class CentroidCovarianceModel:
    """Parameters of the blob-derived reference-point covariance (see module docstring).

    edge_sigma_px: σ of the silhouette boundary position along its normal (px); 1.0 makes the normalised
        squared centroid error ≈ 2 (consistent) on the demo scene's walkers (benchmarks/bench_human_scene.py).
    edge_corr_px: boundary length over which boundary errors are correlated (px).
    floor_px: σ added isotropically to every detection (px).
    clipped_fraction: σ along a clipped axis as a fraction of the blob extent on that axis.
    """

    edge_sigma_px: float = 1.0
    edge_corr_px: float = 10.0
    floor_px: float = 0.08
    clipped_fraction: float = 0.25

    def __post_init__(self) -> None:
        for name in ("edge_sigma_px", "edge_corr_px", "floor_px", "clipped_fraction"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"CentroidCovarianceModel.{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class BlobMask:
    """One silhouette: a float32 weight crop in [0, 1] and the pixel position of its top-left corner."""

    weights: np.ndarray  # (h, w) float32 in [0, 1]
    x0: int
    y0: int


@dataclass(frozen=True)
class Detections:
    """N detections of one frame, as parallel arrays (N may be 0).

    bbox_xywh_px: (N, 4) float64 x, y (top-left pixel), width, height of the mask's bounding box.
    centroid_px: (N, 2) float64 weighted mask centroid (u, v), distorted px.
    moments_px2: (N, 3) float64 central second moments (mu20, mu11, mu02) / area, px².
    area_px: (N,) float64 mask weight sum (px).
    score: (N,) float64 in [0, 1], how sure the detector is (mean foreground weight, motion support).
    cov_px2: (N, 2, 2) float64 symmetric positive-definite covariance of the centroid, px².
    clipped: (N,) bool, the blob touches the image border or the processing region.
    masks: N BlobMask crops (same order).
    head_px: (N, 2) float64 head point (u, v), distorted px (``measure_head``; NaN where not measured).
    head_cov_px2: (N, 2, 2) float64 its covariance, px² (NaN where not measured).
    """

    bbox_xywh_px: np.ndarray
    centroid_px: np.ndarray
    moments_px2: np.ndarray
    area_px: np.ndarray
    score: np.ndarray
    cov_px2: np.ndarray
    clipped: np.ndarray
    masks: tuple[BlobMask, ...] = field(default=())
    head_px: np.ndarray | None = None
    head_cov_px2: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.area_px)
        for name, shape in (("head_px", (n, 2)), ("head_cov_px2", (n, 2, 2))):
            object.__setattr__(self, name, optional_rows(getattr(self, name), shape, f"Detections.{name}"))
        shapes = {"bbox_xywh_px": (n, 4), "centroid_px": (n, 2), "moments_px2": (n, 3), "area_px": (n,),
                  "score": (n,), "cov_px2": (n, 2, 2), "clipped": (n,)}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=bool if name == "clipped" else np.float64)
            if value.shape != shape:
                raise InputError(f"Detections.{name} must have shape {shape}, got {value.shape}")
            if name != "clipped" and not np.all(np.isfinite(value)):
                raise InputError(f"Detections.{name} contains NaN or inf")
            object.__setattr__(self, name, value)
        if len(self.masks) not in (0, n):
            raise InputError(f"Detections.masks must be empty or hold {n} masks, got {len(self.masks)}")
        if n:
            if np.any(self.area_px <= 0) or np.any((self.score < 0) | (self.score > 1)):
                raise InputError("Detections need area_px > 0 and score in [0, 1]")
            a, b, c, d = self.cov_px2[:, 0, 0], self.cov_px2[:, 0, 1], self.cov_px2[:, 1, 0], self.cov_px2[:, 1, 1]
            # 2x2: symmetric (np.allclose tolerances) and positive definite (leading minors), in closed form
            if np.any(np.abs(b - c) > 1e-8 + 1e-5 * np.abs(c)) or np.any(a <= 0) or np.any(a * d - b * c <= 0):
                raise InputError("Detections.cov_px2 must be symmetric positive definite")

    def __len__(self) -> int:
        return len(self.area_px)

    @staticmethod
    def empty() -> Detections:
        return Detections(np.zeros((0, 4)), np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0), np.zeros(0),
                          np.zeros((0, 2, 2)), np.zeros(0, bool))

    def select(self, keep: np.ndarray) -> Detections:
        """The detections at the given indices or boolean mask (rows of validated arrays: not validated again)."""
        idx = np.arange(len(self))[keep]
        out = object.__new__(Detections)
        for name in ("bbox_xywh_px", "centroid_px", "moments_px2", "area_px", "score", "cov_px2", "clipped",
                     "head_px", "head_cov_px2"):
            object.__setattr__(out, name, getattr(self, name)[idx])
        object.__setattr__(out, "masks", tuple(self.masks[i] for i in idx) if self.masks else ())
        return out


def measure_blob(mask: BlobMask, *, clip_left: bool = False, clip_top: bool = False, clip_right: bool = False,
                 clip_bottom: bool = False, model: CentroidCovarianceModel | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    """Bounding box (4,), centroid (2,), central moments (3,), area and centroid covariance (2, 2) of a blob.

    ``clip_*`` say on which sides the blob was cut by the image or processing region; each adds the
    clipped-axis term of ``model``. Raises ``InputError`` for an empty mask.
    """
    model = model or CentroidCovarianceModel()
    w = np.ascontiguousarray(mask.weights, dtype=np.float32)
    m = cv2.moments(w, binaryImage=False)
    area = m["m00"]
    if area <= 1e-9:
        raise InputError("measure_blob: the mask is empty")
    cu_local, cv_local = m["m10"] / area, m["m01"] / area
    centroid = np.array([cu_local + mask.x0, cv_local + mask.y0])
    moments = np.array([m["mu20"], m["mu11"], m["mu02"]]) / area
    binary = (w >= 0.5).astype(np.uint8)
    if not binary.any():
        binary = (w > 0).astype(np.uint8)
    bx, by, bw, bh = cv2.boundingRect(binary)
    bbox = np.array([bx + mask.x0, by + mask.y0, bw, bh], dtype=np.float64)
    edge = binary - cv2.erode(binary, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0)
    pts = cv2.findNonZero(edge)
    d = (pts.reshape(-1, 2) - np.array([cu_local, cv_local])) if pts is not None else np.zeros((0, 2))
    cov = (model.edge_sigma_px**2 * model.edge_corr_px / area**2) * (d.T @ d) if len(d) else np.zeros((2, 2))
    cov = cov + np.eye(2) * model.floor_px**2
    su = model.clipped_fraction * bbox[2]
    sv = model.clipped_fraction * bbox[3]
    cov[0, 0] += (su**2) * (int(clip_left) + int(clip_right))
    cov[1, 1] += (sv**2) * (int(clip_top) + int(clip_bottom))
    return bbox, centroid, moments, float(area), cov


HEAD_FRACTION = 0.13
"""Head height (vertex to chin) as a fraction of stature: 0.13 (about 1/7.5, the anthropometric canon; adult
head height 21–24 cm at statures 1.60–1.85 m). The head point's column is the centroid of this top share of the
silhouette's height."""


CROWN_FRACTION = HEAD_FRACTION / 2
"""The crown, the top half of the head (vertex to about the brow and the top of the ears, 11-12 cm of an adult): the
part of a silhouette that is head and nothing else, symmetric about the head's vertical axis. Below it the slice
widens asymmetrically with what the body and clothing add beside the head: ears and hair, a ponytail or a hood at the
back, the neck and collar, a hand with a phone, the shoulders of a stooping walker; so the head point's column is
the centroid of the crown's rows (train split reduced, tracker only at 8a91adf: |u error| median 1.07 -> 0.78 px,
p95 10.1 -> 8.3 px against the head slice of ``HEAD_FRACTION``)."""


def measure_head(mask: BlobMask, *, clip_left: bool = False, clip_top: bool = False, clip_right: bool = False,
                 model: CentroidCovarianceModel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Head point (2,) (u, v) in distorted px and its covariance (2, 2) in px² (module docstring); NaN when the
    silhouette is clipped at the top, or at a side its head slice (``HEAD_FRACTION`` of its height) touches.

    u: weighted centroid column of the rows within ``CROWN_FRACTION`` × the silhouette height of its top row (at
    least two rows); its variance is the boundary formula of the module docstring over the crown's side edges. v: the
    top row's upper pixel boundary (OpenCV pixel centres are integers, so ``top − 0.5``); its variance is the boundary
    σ² plus the quantisation 1/12 px². Both get the floor."""
    model = model or CentroidCovarianceModel()
    nan = (np.full(2, np.nan), np.full((2, 2), np.nan))
    w = np.ascontiguousarray(mask.weights, dtype=np.float32)
    binary = w >= 0.5
    _, top, _, rows = cv2.boundingRect(binary.view(np.uint8))  # the first row and the count of rows
    if clip_top or rows == 0:
        return nan
    bottom = top + rows - 1
    n_head = max(2, int(round(HEAD_FRACTION * (bottom - top + 1))))
    cols = np.flatnonzero(binary[top:top + n_head].any(axis=0))
    if (clip_left and cols[0] == 0) or (clip_right and cols[-1] == w.shape[1] - 1):
        return nan  # the head is cut (its column would be biased inwards), even where its crown is not
    n = max(2, int(round(CROWN_FRACTION * (bottom - top + 1))))
    head = np.where(binary[top:top + n], w[top:top + n], 0.0)
    area = float(head.sum())
    u_local = float(head.sum(axis=0) @ np.arange(w.shape[1])) / area
    left = np.argmax(head > 0, axis=1)
    right = w.shape[1] - 1 - np.argmax(head[:, ::-1] > 0, axis=1)
    filled = head.any(axis=1)
    d = np.concatenate([left[filled], right[filled]]) - u_local
    var_u = model.edge_sigma_px**2 * model.edge_corr_px / area**2 * float(d @ d) + model.floor_px**2
    var_v = model.edge_sigma_px**2 + 1.0 / 12.0 + model.floor_px**2
    return (np.array([u_local + mask.x0, top - 0.5 + mask.y0]), np.diag([var_u, var_v]))


def detections_from_masks(masks: list[BlobMask], scores: list[float], clips: list[tuple[bool, bool, bool, bool]],
                          model: CentroidCovarianceModel | None = None) -> Detections:
    """Detections of a frame from silhouette crops, their scores and (left, top, right, bottom) clip flags."""
    if not (len(masks) == len(scores) == len(clips)):
        raise InputError("detections_from_masks: masks, scores and clips must have the same length")
    if not masks:
        return Detections.empty()
    rows = [measure_blob(mk, clip_left=c[0], clip_top=c[1], clip_right=c[2], clip_bottom=c[3], model=model)
            for mk, c in zip(masks, clips)]
    heads = [measure_head(mk, clip_left=c[0], clip_top=c[1], clip_right=c[2], model=model)
             for mk, c in zip(masks, clips)]
    return Detections(
        bbox_xywh_px=np.array([r[0] for r in rows]),
        centroid_px=np.array([r[1] for r in rows]),
        moments_px2=np.array([r[2] for r in rows]),
        area_px=np.array([r[3] for r in rows]),
        score=np.clip(np.asarray(scores, dtype=np.float64), 0.0, 1.0),
        cov_px2=np.array([r[4] for r in rows]),
        clipped=np.array([any(c) for c in clips]),
        masks=tuple(masks),
        head_px=np.array([h[0] for h in heads]),
        head_cov_px2=np.array([h[1] for h in heads]),
    )
