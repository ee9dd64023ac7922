"""The image-measurement table that feeds triangulation and the bundle adjustment.

One row per measurement of one point in one camera at one epoch. Tie points, control-point marks
and tracked targets all flow through it. Pixel coordinates are *as measured* (distorted, OpenCV
convention: (0, 0) = centre of the top-left pixel), with a 2×2 covariance in px².
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from photogrammetry._validate import as_float_array, as_int_array, check_covariances
from photogrammetry.errors import InputError

KINDS = ("target", "tie", "control")


@dataclass(frozen=True)
class Observations:
    """Long table of image measurements; all arrays have N rows.

    Attributes:
        camera_names: names of the cameras; ``camera`` indexes into it.
        camera: (N,) int camera index.
        frame: (N,) int frame number in that camera's video (-1 for a measurement not tied to a frame,
            e.g. a control-point mark on a still image).
        t_s: (N,) float epoch time in seconds on the common (video) clock.
        point_id: (N,) str id of the measured point (target epochs are e.g. ``"trk1@t=12.300"``).
        kind: (N,) str, one of ``KINDS``.
        uv_px: (N, 2) measured pixel coordinates (distorted).
        cov_px2: (N, 2, 2) covariance of ``uv_px`` in px².
    """

    camera_names: tuple[str, ...]
    camera: np.ndarray
    frame: np.ndarray
    t_s: np.ndarray
    point_id: np.ndarray
    kind: np.ndarray
    uv_px: np.ndarray
    cov_px2: np.ndarray

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.camera_names)
        if len(set(names)) != len(names) or not names:
            raise InputError(f"Observations.camera_names must be unique and non-empty, got {names}")
        object.__setattr__(self, "camera_names", names)
        camera = as_int_array(self.camera, "Observations.camera")
        n = camera.shape[0]
        if n and (camera.min() < 0 or camera.max() >= len(names)):
            raise InputError(f"Observations.camera: indices must be in [0, {len(names)}), got {camera.max()}")
        object.__setattr__(self, "camera", camera)
        object.__setattr__(self, "frame", as_int_array(self.frame, "Observations.frame", n))
        object.__setattr__(self, "t_s", as_float_array(np.ravel(self.t_s), "Observations.t_s", (n,)))
        for attr in ("point_id", "kind"):
            arr = np.asarray(self.point_id if attr == "point_id" else self.kind).astype(str)
            if arr.shape != (n,):
                raise InputError(f"Observations.{attr}: expected {n} values, got shape {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)
        bad_kind = sorted(set(self.kind.tolist()) - set(KINDS))
        if bad_kind:
            raise InputError(f"Observations.kind: unknown kind(s) {bad_kind}; expected one of {KINDS}")
        object.__setattr__(self, "uv_px", as_float_array(self.uv_px, "Observations.uv_px", (n, 2)))
        cov = as_float_array(self.cov_px2, "Observations.cov_px2", (n, 2, 2))
        check_covariances(cov, "Observations.cov_px2")
        if n and np.any(np.linalg.det(cov) <= 0):
            raise InputError("Observations.cov_px2: every covariance must be positive definite")
        object.__setattr__(self, "cov_px2", cov)

    # ------------------------------------------------------------------ construction
    @classmethod
    def empty(cls, camera_names: Sequence[str]) -> Observations:
        return cls.from_rows(camera_names, [])

    @classmethod
    def from_rows(cls, camera_names: Sequence[str], rows: Iterable[tuple]) -> Observations:
        """Build from rows ``(camera_name, frame, t_s, point_id, kind, u_px, v_px, sigma_px)``.

        ``sigma_px`` is either a float (isotropic σ) or a (2, 2) covariance in px².
        """
        names = tuple(camera_names)
        index = {name: i for i, name in enumerate(names)}
        cams, frames, times, ids, kinds, uvs, covs = [], [], [], [], [], [], []
        for row in rows:
            cam, frame, t, pid, kind, u, v, sigma = row
            if cam not in index:
                raise InputError(f"Observations: camera {cam!r} is not one of {names}")
            cams.append(index[cam])
            frames.append(frame)
            times.append(t)
            ids.append(str(pid))
            kinds.append(kind)
            uvs.append((u, v))
            s = np.asarray(sigma, dtype=float)
            covs.append(np.eye(2) * float(s) ** 2 if s.ndim == 0 else s)
        return cls(
            names,
            np.array(cams, dtype=np.int64),
            np.array(frames, dtype=np.int64),
            np.array(times, dtype=float),
            np.array(ids, dtype=str),
            np.array(kinds, dtype=str),
            np.array(uvs, dtype=float).reshape(-1, 2),
            np.array(covs, dtype=float).reshape(-1, 2, 2),
        )

    @staticmethod
    def concat(parts: Sequence[Observations]) -> Observations:
        """Stack tables that share the same camera names."""
        if not parts:
            raise InputError("Observations.concat: nothing to concatenate")
        names = parts[0].camera_names
        for p in parts[1:]:
            if p.camera_names != names:
                raise InputError(f"Observations.concat: camera names differ ({names} vs {p.camera_names})")
        return Observations(
            names,
            np.concatenate([p.camera for p in parts]),
            np.concatenate([p.frame for p in parts]),
            np.concatenate([p.t_s for p in parts]),
            np.concatenate([p.point_id for p in parts]),
            np.concatenate([p.kind for p in parts]),
            np.concatenate([p.uv_px for p in parts]),
            np.concatenate([p.cov_px2 for p in parts]),
        )

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return int(self.camera.shape[0])

    def select(self, mask: np.ndarray) -> Observations:
        """Rows where ``mask`` (bool (N,) or integer indices) selects."""
        idx = np.asarray(mask)
        return Observations(
            self.camera_names,
            self.camera[idx],
            self.frame[idx],
            self.t_s[idx],
            self.point_id[idx],
            self.kind[idx],
            self.uv_px[idx],
            self.cov_px2[idx],
        )

    def on_cameras(self, camera_names: Sequence[str]) -> Observations:
        """The same rows in a table of ``camera_names``, which must hold every camera of this one (rows keep
        their camera; the others have none)."""
        names = tuple(camera_names)
        missing = [n for n in self.camera_names if n not in names]
        if missing:
            raise InputError(f"Observations.on_cameras: {missing} not among {names}")
        index = np.array([names.index(n) for n in self.camera_names], dtype=np.int64)
        return Observations(names, index[self.camera], self.frame, self.t_s, self.point_id, self.kind, self.uv_px,
                            self.cov_px2)

    def of_kind(self, kind: str) -> Observations:
        if kind not in KINDS:
            raise InputError(f"unknown observation kind {kind!r}; expected one of {KINDS}")
        return self.select(self.kind == kind)

    def of_camera(self, name: str) -> Observations:
        if name not in self.camera_names:
            raise InputError(f"unknown camera {name!r}; expected one of {self.camera_names}")
        return self.select(self.camera == self.camera_names.index(name))

    @property
    def sigma_px(self) -> np.ndarray:
        """(N,) isotropic-equivalent σ in px: sqrt of the mean eigenvalue of each covariance."""
        return np.sqrt(0.5 * np.trace(self.cov_px2, axis1=1, axis2=2))

    def point_ids(self) -> np.ndarray:
        """Unique point ids in first-appearance order."""
        _, first = np.unique(self.point_id, return_index=True)
        return self.point_id[np.sort(first)]

    def dense(self, point_ids: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Dense (C, P, 2) pixel array with NaN where a camera did not see a point.

        Returns ``(uv_px, point_ids)``. Raises InputError if a camera measured the same point twice.
        """
        ids = self.point_ids() if point_ids is None else np.asarray(point_ids, dtype=str)
        col = {pid: j for j, pid in enumerate(ids.tolist())}
        out = np.full((len(self.camera_names), len(ids), 2), np.nan)
        seen = np.zeros(out.shape[:2], dtype=bool)
        for cam, pid, uv in zip(self.camera, self.point_id.tolist(), self.uv_px):
            j = col.get(pid)
            if j is None:
                continue
            if seen[cam, j]:
                raise InputError(f"Observations.dense: camera {self.camera_names[cam]!r} measured {pid!r} twice")
            seen[cam, j] = True
            out[cam, j] = uv
        return out, ids
