"""Calibration in photogrammetric units, as in the paper's Table 1 (c, x0, y0 in mm; K1, K2).

- ``c_mm`` principal distance = fx x pixel pitch (fy/fx is reported as ``aspect``).
- ``x0_mm, y0_mm`` principal point measured from the image's top-left *corner* (the outer edge of pixel
  (0, 0)), x right, y down: ``x0 = (cx + 0.5) x pitch``.
- ``K1, K2`` (mm⁻², mm⁻⁴): the radial *correction* of measured (distorted) image radii r (mm from the
  principal point), ``r_corrected = r + K1 r³ + K2 r⁵`` (PhotoModeler / Brown convention: barrel distortion
  gives K1 > 0). OpenCV's model distorts ideal coordinates instead, so K1, K2 are fitted by least squares to
  the exact inverse of OpenCV's radial part over the image's radius range; ``fit_residual_um`` is the worst
  misfit. Tangential terms are not converted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from photogrammetry.camera import Calibration, CameraModel
from photogrammetry.errors import InputError

_N_SAMPLES = 200


@dataclass(frozen=True)
class PhotogrammetricParameters:
    """Table 1 row of one camera (lengths in mm, K1 in mm⁻², K2 in mm⁻⁴; σ = 1-σ, 0 when unknown)."""

    camera: str
    pixel_pitch_mm: float
    c_mm: float
    x0_mm: float
    y0_mm: float
    K1: float
    K2: float
    aspect: float
    sigma_c_mm: float = 0.0
    sigma_x0_mm: float = 0.0
    sigma_y0_mm: float = 0.0
    sigma_K1: float = 0.0
    sigma_K2: float = 0.0
    fit_residual_um: float = 0.0


def pixel_pitch(calibration: Calibration, pixel_pitch_mm: float | None = None,
                sensor_width_mm: float | None = None) -> float:
    """The pixel pitch (mm/px): given, from the sensor width, or the calibration's own; InputError if none."""
    if pixel_pitch_mm is not None:
        pitch = float(pixel_pitch_mm)
    elif sensor_width_mm is not None:
        pitch = float(sensor_width_mm) / calibration.camera.width_px
    elif calibration.pixel_pitch_mm is not None:
        pitch = float(calibration.pixel_pitch_mm)
    else:
        raise InputError(f"camera {calibration.camera.name!r}: photogrammetric units need the pixel pitch "
                         "(--pixel-pitch-mm, or [cameras.NAME] pixel_pitch_mm) or the sensor width (--sensor-width-mm)")
    if not pitch > 0:
        raise InputError(f"pixel pitch must be > 0 mm, got {pitch}")
    return pitch


def photogrammetric_parameters(calibration: Calibration, pixel_pitch_mm: float | None = None,
                               sensor_width_mm: float | None = None) -> PhotogrammetricParameters:
    """Convert a calibration to c, x0, y0 (mm) and K1, K2 with σ (first-order propagation of ``std``)."""
    cam = calibration.camera
    pitch = pixel_pitch(calibration, pixel_pitch_mm, sensor_width_mm)
    std = calibration.std
    K1, K2, residual = radial_correction(cam, pitch)
    sig_K = np.zeros(2)
    for name in ("k1", "k2", "k3"):
        sigma = std.get(name, 0.0)
        if sigma > 0 and cam.dist.size > 4:
            index = ("k1", "k2", "p1", "p2", "k3").index(name)
            step = max(sigma, 1e-9) * 1e-2
            dist = cam.dist.copy()
            dist[index] += step
            K1s, K2s, _ = radial_correction(cam.with_distortion(dist), pitch)
            sig_K += (np.array([K1s - K1, K2s - K2]) / step * sigma) ** 2
    sig_K = np.sqrt(sig_K)
    return PhotogrammetricParameters(
        camera=cam.name, pixel_pitch_mm=pitch, c_mm=cam.fx * pitch, x0_mm=(cam.cx + 0.5) * pitch,
        y0_mm=(cam.cy + 0.5) * pitch, K1=K1, K2=K2, aspect=cam.fy / cam.fx,
        sigma_c_mm=std.get("fx", 0.0) * pitch, sigma_x0_mm=std.get("cx", 0.0) * pitch,
        sigma_y0_mm=std.get("cy", 0.0) * pitch, sigma_K1=float(sig_K[0]), sigma_K2=float(sig_K[1]),
        fit_residual_um=residual * 1e3,
    )


def radial_correction(camera: CameraModel, pixel_pitch_mm: float) -> tuple[float, float, float]:
    """(K1 [mm⁻²], K2 [mm⁻⁴], worst misfit [mm]) of ``r + K1 r³ + K2 r⁵`` to OpenCV's inverse radial model."""
    c_mm = camera.fx * pixel_pitch_mm
    corners = np.array([[0, 0], [camera.width_px, 0], [0, camera.height_px], [camera.width_px, camera.height_px]])
    r_max_mm = float(np.max(np.linalg.norm(corners - [camera.cx, camera.cy], axis=1))) * pixel_pitch_mm
    r_d = np.linspace(r_max_mm / _N_SAMPLES, r_max_mm, _N_SAMPLES)
    r_u = _undistorted_radius(camera, r_d / c_mm) * c_mm
    A = np.column_stack([r_d**3, r_d**5])
    coef, *_ = np.linalg.lstsq(A, r_u - r_d, rcond=None)
    residual = float(np.max(np.abs(A @ coef - (r_u - r_d))))
    return float(coef[0]), float(coef[1]), residual


def _undistorted_radius(camera: CameraModel, r_d: np.ndarray) -> np.ndarray:
    """Invert OpenCV's radial factor r_d = r_u (1 + k1 r² + k2 r⁴ + k3 r⁶)/(1 + k4 r² + k5 r⁴ + k6 r⁶)."""
    k = [camera.distortion(n) for n in ("k1", "k2", "k3", "k4", "k5", "k6")]

    def forward(r: np.ndarray) -> np.ndarray:
        r2 = r * r
        num = 1 + k[0] * r2 + k[1] * r2**2 + k[2] * r2**3
        den = 1 + k[3] * r2 + k[4] * r2**2 + k[5] * r2**3
        return r * num / den

    r_u = r_d.copy()
    for _ in range(100):
        h = 1e-7
        f = forward(r_u) - r_d
        df = (forward(r_u + h) - forward(r_u - h)) / (2 * h)
        step = f / np.where(np.abs(df) > 1e-12, df, 1e-12)
        r_u = r_u - step
        if np.max(np.abs(step)) < 1e-14:
            break
    return r_u


def format_table1(rows: Sequence[PhotogrammetricParameters]) -> str:
    """A plain-text table like the paper's Table 1 (with σ in parentheses)."""
    header = f"{'Camera':<10}{'c (mm)':>18}{'x0 (mm)':>18}{'y0 (mm)':>18}{'K1':>24}{'K2':>24}"
    lines = [header]
    for p in rows:
        lines.append(
            f"{p.camera:<10}{_pm(p.c_mm, p.sigma_c_mm, 4):>18}{_pm(p.x0_mm, p.sigma_x0_mm, 4):>18}"
            f"{_pm(p.y0_mm, p.sigma_y0_mm, 4):>18}{_pm_e(p.K1, p.sigma_K1):>24}{_pm_e(p.K2, p.sigma_K2):>24}"
        )
    return "\n".join(lines)


def _pm(value: float, sigma: float, digits: int) -> str:
    return f"{value:.{digits}f} ({sigma:.{digits}f})"


def _pm_e(value: float, sigma: float) -> str:
    return f"{value:.3e} ({sigma:.1e})"
