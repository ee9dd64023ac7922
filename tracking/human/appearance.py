"""Appearance evidence that a silhouette is a person: OpenCV's HOG people detector as a verifier of one box.

The detector is Dalal and Triggs' linear SVM on histograms of oriented gradients (``cv2.HOGDescriptor`` with
``HOGDescriptor_getDefaultPeopleDetector``: built into OpenCV, no downloaded weights), trained on 64 x 128 px windows
whose upright person is about 96 px tall with 16 px above the head and below the feet. It is not run over the frame
(a full-frame multi-scale search costs 0.4-0.9 s per 1280 x 720 frame on one core and finds 3-28 % of the rendered
crowd's 80 px people): the silhouette's box says where and how large the person would be, so one window is placed
there, scaled so that the box height is the window's person height (96 px), and scored by the SVM's decision
function w · x + b. A score above the SVM's own decision boundary (0) is the detector's "person"; no threshold is
tuned. Measured on true boxes (2026-12-17): PETS S2.L1 frames 0-399, 75 % of people above 0 (120 boxes); the rendered
train members' wholly visible people 19-37 % (crowd) and 3-27 % (train-000); random boxes of the same sizes
elsewhere in the same frames 0 %; 0.2-0.3 ms per box.

The evidence is one-sided: a low score says nothing (the detector misses most small, rendered or partly hidden
people), a high one that the box holds a person's shape, whatever it does. The tracker uses it where motion cannot
decide (``MultiTargetSettings.confirm_min_person_hits``): a person standing still.
"""

from __future__ import annotations

import cv2
import numpy as np

WINDOW_PX = (64, 128)  # width, height of the detector's window
PERSON_PX = 96.0  # the person's height inside the window
MARGIN_PX = 16.0  # window rows above the head (and below the feet)


class HogPersonVerifier:
    """Scores boxes of one image with the default HOG people SVM (module docstring)."""

    def __init__(self) -> None:
        self._hog = cv2.HOGDescriptor()
        svm = np.asarray(cv2.HOGDescriptor_getDefaultPeopleDetector(), np.float64).ravel()
        self._w, self._b = svm[:-1], float(svm[-1])

    def score(self, image_bgr: np.ndarray, bbox_xywh_px) -> float:
        """SVM decision value of the window placed on a box (x, y, w, h px): scaled so that the box height is the
        window's person height, centred on the box's column, the box's top ``MARGIN_PX`` window rows below the
        window's top; image borders replicated."""
        x, y, w, h = (float(v) for v in bbox_xywh_px)
        s = PERSON_PX / max(h, 1.0)
        x0, y0 = x + w / 2 - WINDOW_PX[0] / 2 / s, y - MARGIN_PX / s
        warp = np.float32([[s, 0, -x0 * s], [0, s, -y0 * s]])
        window = cv2.warpAffine(image_bgr, warp, WINDOW_PX, flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
        return float(self._hog.compute(window).ravel() @ self._w + self._b)

    def is_person(self, image_bgr: np.ndarray, bbox_xywh_px) -> bool:
        """Whether the detector calls the box a person (score above its decision boundary, 0)."""
        return self.score(image_bgr, bbox_xywh_px) > 0.0
