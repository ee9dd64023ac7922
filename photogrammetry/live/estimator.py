"""The live estimator: every person's epochs in an incremental fixed-lag smoother over the finished network.

The graph is the batch trajectory graph of the two-stage mode (``adjustment.trajectory``), built one epoch at a
time with the same factor builders (``adjustment.factors``): projections through the frozen adjusted cameras
(robust, the working pixel space of ``lens``), the constant-velocity prior on each person's consecutive epochs
(σa, ``motion_max_gap_s``) and, for the head point, one height variable per person under its prior with every
epoch held at that height above the control points' ground plane. GTSAM's ``IncrementalFixedLagSmoother`` (ISAM2
underneath; in gtsam 4.3 in ``gtsam``, in 4.2 in ``gtsam_unstable``) keeps the last ``lag_s`` seconds and
marginalises older epochs out; a person's height variable is re-stamped with each of their epochs, so it stays
while they are tracked.

What each epoch reports:
- at once (``update``): the filtered estimate, from the frames up to its own;
- finally (``final``): the fixed-lag smoothed one, its value when it left the window (or at the end).

Covariance (m², local ENU): the smoother's marginal under the white pixel noise, plus what the smoother cannot
average away, propagated through the epoch's own projections (``H_e`` its information, ``G_c = J_cᵀ W_c J_c``):
the reference point's offset and bias of each camera (``offset_sigma_m``, ``reference_bias_sigma_m``: slowly
varying or constant along a track, so neighbouring epochs share them) ``H_e⁻¹ Σ_c G_c S G_cᵀ H_e⁻¹``, and the
frozen cameras' pose error (constant in time) ``A Σ_pose Aᵀ`` with ``A = H_e⁻¹ Σ_c J_cᵀ W_c J_pose,c``. The batch
states the first term by a Monte Carlo sandwich over the whole coupled trajectory; here it is the per-epoch bound,
so a live σ is at least as large where the motion prior couples epochs.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import gtsam
import numpy as np

from photogrammetry.adjustment import factors, keys
from photogrammetry.adjustment.problem import AdjustmentSettings
from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.poses import invert
from photogrammetry.triangulation import project_with_jacobian, refine_points

try:  # gtsam >= 4.3
    from gtsam import FixedLagSmootherKeyTimestampMap, IncrementalFixedLagSmoother
except ImportError:  # pragma: no cover - gtsam 4.2 keeps the fixed-lag smoothers in gtsam_unstable
    from gtsam_unstable import FixedLagSmootherKeyTimestampMap, IncrementalFixedLagSmoother

log = logging.getLogger("stereotrack.live")


@dataclass(frozen=True)
class LiveEpoch:
    """One person's position at one epoch: ``xyz_m`` (3,) local ENU (m), ``cov_m2`` (3, 3), cameras that saw it."""

    person: int
    t_s: float
    xyz_m: np.ndarray
    cov_m2: np.ndarray
    cameras: tuple[int, ...]


@dataclass
class _Pending:
    key: int
    person: int
    t_s: float
    cameras: np.ndarray
    uv_px: np.ndarray
    cov_px2: np.ndarray


class LiveEstimator:
    """Incremental smoother of people's positions seen by frozen cameras.

    ``models``: the C cameras' working (four-coefficient) models; ``T_cam_world`` (C, 4, 4) the adjusted poses and
    ``pose_cov`` (C, 6, 6) their covariances (GTSAM Pose3 tangent of ``T_world_cam``); ``ground_plane``: (a, b, c)
    of ``u = a e + b n + c`` (m) or None; ``settings``: the batch's trajectory settings (robust kernel, motion
    prior, track height prior and epoch σ, offset and bias σ); ``lag_s``: the smoother's window (s);
    ``single_view_max_s``: a one-camera epoch is taken only this soon after the person's last two-camera epoch
    (the batch's ``[adjustment] single_view_max_s``, looking back only: before the first two-camera epoch the
    person's height rests on its prior alone, 0.1 m of height being ~0.5 m along the ray of a camera 11° above
    the horizon; None: every one-camera epoch, as the batch's None).
    """

    def __init__(self, models: tuple[CameraModel, ...], T_cam_world: np.ndarray, pose_cov: np.ndarray | None,
                 ground_plane: tuple[float, float, float] | None, settings: AdjustmentSettings, lag_s: float = 2.0,
                 single_view_max_s: float | None = 0.5):
        if lag_s <= 0:
            raise InputError(f"live smoother lag must be > 0 s, got {lag_s}")
        self.models, self.T = tuple(models), np.asarray(T_cam_world, dtype=float)
        self.pose_cov = None if pose_cov is None else np.asarray(pose_cov, dtype=float)
        self.plane, self.settings, self.lag_s = ground_plane, settings, float(lag_s)
        self.single_view_max_s = single_view_max_s
        self._last_multi: dict[int, float] = {}  # person → time of their last two-camera epoch
        self.heights_on = settings.track_height_prior_m is not None and ground_plane is not None
        self._noise = factors.NoiseModels(settings.robust, settings.robust_k)
        self._smoother = self._new_smoother()
        self.restarts = 0  # times the smoother refused an update and was started afresh (``update``)
        self._pending: list[_Pending] = []
        self._next_key = 0
        self._next_height = 0
        self._chain: dict[int, list[tuple[int, float]]] = {}  # person → their last epochs (key, t) in the window
        self._heights: dict[int, tuple[int, float]] = {}  # person → (height variable index, last stamp s)
        self._newest_s = -np.inf  # the newest stamp given to the smoother (s)
        self._meta: dict[int, _Pending] = {}  # key → its epoch, while in the window
        self._final: dict[int, LiveEpoch] = {}
        self._emitted: dict[int, LiveEpoch] = {}

    def _new_smoother(self) -> IncrementalFixedLagSmoother:
        params = gtsam.ISAM2Params()
        params.relinearizeSkip = 1  # robust weights and projections relinearised at every update, as a batch solve,
        params.setRelinearizeThreshold(1e-4)  # for any change over 0.1 mm (the default 0.1 m/rad would freeze them)
        return IncrementalFixedLagSmoother(self.lag_s, params)

    # ------------------------------------------------------------------ input
    def add(self, person: int, t_s: float, cameras: np.ndarray, uv_px: np.ndarray, cov_px2: np.ndarray) -> bool:
        """Queue one epoch of ``person``: (n,) camera indices, (n, 2) working pixels, (n, 2, 2) covariances (px²).

        Returns False (nothing queued) when the epoch is not taken: one camera without a height variable or not
        soon enough after a two-camera epoch (``single_view_max_s``), or not after the person's last epoch."""
        cameras = np.asarray(cameras, dtype=np.int64)
        chain = self._chain.get(person)
        if len(cameras) == 0 or (chain and t_s <= chain[-1][1]):
            return False
        if len(cameras) == 1:
            last = self._last_multi.get(person)
            soon = self.single_view_max_s is None or (last is not None and t_s - last <= self.single_view_max_s)
            if not (self.heights_on and soon):
                return False
        else:
            self._last_multi[person] = float(t_s)
        key = keys.target(self._next_key)
        self._next_key += 1
        p = _Pending(key, person, float(t_s), cameras, np.asarray(uv_px, float), np.asarray(cov_px2, float))
        self._pending.append(p)
        self._chain.setdefault(person, []).append((key, p.t_s))
        return True

    # ------------------------------------------------------------------ solve
    def update(self) -> list[LiveEpoch]:
        """Add the queued epochs to the smoother; returns their filtered estimates (in the order queued)."""
        if not self._pending:
            return []
        new, self._pending = self._pending, []
        estimate = self._smoother.calculateEstimate() if self._meta else gtsam.Values()
        self._newest_s = max(self._newest_s, max(p.t_s for p in new))  # the smoother's time: its newest stamp
        self._retire(estimate, self._newest_s, {p.key for p in new})
        try:
            self._smoother.update(*self._factors(new, estimate))
        except (RuntimeError, ValueError) as exc:  # GTSAM's fixed-lag smoother has known marginalisation faults
            self._restart(new, exc)
            self._smoother.update(*self._factors(new, gtsam.Values()))
        estimate = self._smoother.calculateEstimate()
        out = []
        for p in new:
            x = np.asarray(estimate.atPoint3(p.key))
            cov = self._covariance(p, x, self._smoother.marginalCovariance(p.key))
            self._emitted[p.key] = out_epoch = LiveEpoch(p.person, p.t_s, x, cov, tuple(int(c) for c in p.cameras))
            out.append(out_epoch)
        return out

    def _factors(self, new: list[_Pending], estimate: gtsam.Values):
        """The graph, start values and stamps of the queued epochs ``new`` (``estimate``: the window as it stands)."""
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        stamps = FixedLagSmootherKeyTimestampMap()
        for p in new:
            x0 = self._initial(p, estimate, values)
            values.insert(p.key, gtsam.Point3(*x0))
            stamps.insert((p.key, p.t_s))
            factors.add_frozen_projections(graph, self.models, self.T, p.cameras, p.uv_px, p.cov_px2,
                                           [p.key] * len(p.cameras), self._noise)
            self._motion(graph, p)
            if self.heights_on:
                self._height(graph, values, stamps, p, self._newest_s - self.lag_s + 1e-9)
            self._meta[p.key] = p
        return graph, values, stamps

    def _restart(self, new: list[_Pending], exc: Exception) -> None:
        """Start a fresh smoother after GTSAM refused an update (its IncrementalFixedLagSmoother has known faults
        when marginalising, e.g. borglab/gtsam#1890, #2478, #2741): the epochs in the window keep the estimates
        their updates gave (as their final ones), and the queued ``new`` ones go into the fresh smoother with no
        motion link to earlier epochs and fresh height variables (a break in each trajectory, said once in the
        log and counted in ``restarts``)."""
        self.restarts += 1
        log.warning("live estimator: GTSAM's fixed-lag smoother refused an update at %.2f s (%s); started afresh "
                    "(each trajectory breaks there)", self._newest_s, str(exc).splitlines()[0] if str(exc) else exc)
        self._final.update({key: self._emitted[key] for key in self._meta if key in self._emitted})
        self._meta.clear()
        self._smoother = self._new_smoother()
        self._heights.clear()
        mine = {p.key for p in new}
        self._chain = {person: [(k, t) for k, t in chain if k in mine] for person, chain in self._chain.items()}

    def filtered(self) -> list[LiveEpoch]:
        """Every epoch's estimate as ``update`` returned it (from the frames up to its own), by time."""
        return sorted(self._emitted.values(), key=lambda e: (e.t_s, e.person))

    def final(self) -> list[LiveEpoch]:
        """Every epoch's fixed-lag smoothed estimate (the ones still in the window as they stand), by time."""
        if self._meta:
            estimate = self._smoother.calculateEstimate()
            for key in list(self._meta):
                self._finalise(key, estimate)
        return sorted(self._final.values(), key=lambda e: (e.t_s, e.person))

    def _retire(self, estimate: gtsam.Values, newest_s: float, queued_keys: set[int]) -> None:
        """Before an update whose newest epoch is at ``newest_s``: record the smoothed estimate of the epochs it
        will marginalise out (older than ``newest_s − lag_s``, the smoother's rule) and forget them."""
        horizon = newest_s - self.lag_s + 1e-9
        for key in [k for k, p in self._meta.items() if p.t_s < horizon]:
            self._finalise(key, estimate)
        for person, chain in self._chain.items():  # the queued epochs and the two before the first of them
            queued = sum(1 for k, _ in chain if k in queued_keys)
            self._chain[person] = chain[-(queued + 2):]

    def _finalise(self, key: int, estimate: gtsam.Values) -> None:
        p = self._meta.pop(key)
        x = np.asarray(estimate.atPoint3(key))
        self._final[key] = LiveEpoch(p.person, p.t_s, x, self._covariance(p, x, self._smoother.marginalCovariance(key)),
                                     tuple(int(c) for c in p.cameras))

    # ------------------------------------------------------------------ factors
    def _motion(self, graph: gtsam.NonlinearFactorGraph, p: _Pending) -> None:
        s = self.settings
        chain = self._chain[p.person]
        at = next((i for i, (k, _) in enumerate(chain) if k == p.key), -1)
        if s.motion_prior_sigma_a_m_s2 is None or at < 2:
            return
        last = chain[at - 2:at + 1]  # the three epochs ending at this one (a person may bring several at once)
        if any(k not in self._meta and k != p.key for k, _ in last):  # a neighbour already marginalised
            return
        factors.add_motion_prior(graph, [k for k, _ in last], np.array([t for _, t in last]),
                                 s.motion_prior_sigma_a_m_s2, s.motion_max_gap_s)

    def _height(self, graph, values, stamps, p: _Pending, horizon_s: float) -> None:
        """The person's height variable (a new one under the prior when they have none in the window) and this
        epoch at that height; the variable is re-stamped, so it stays in the window while the person is tracked.

        ``horizon_s``: this update marginalises every variable stamped before it (the smoother's newest stamp, of
        any person, minus the lag: ``_retire``'s rule). A person away for a while, or paired late and bringing
        epochs older than another person's, may find their variable gone although their own epochs are less than
        a lag apart."""
        s = self.settings
        index, last_s = self._heights.get(p.person, (None, -np.inf))
        fresh = index is None or last_s < horizon_s  # the old one left the window
        if fresh:
            index = self._next_height
            self._next_height += 1
            values.insert(keys.track_height(index), np.array([s.track_height_prior_m[0]]))
            factors.add_track_height_prior(graph, keys.track_height(index), s.track_height_prior_m)
        stamp = p.t_s if fresh else max(p.t_s, last_s)  # an older epoch must not move the stamp back
        self._heights[p.person] = (index, stamp)
        stamps.insert((keys.track_height(index), stamp))
        factors.add_track_height_epoch(graph, keys.track_height(index), p.key, self.plane, s.track_height_epoch_sigma_m)

    def _initial(self, p: _Pending, estimate: gtsam.Values, values: gtsam.Values) -> np.ndarray:
        """Start value (m): the rays' refinement when two or more cameras saw it, else the ray cut at the person's
        height (the prior's mean, or its estimate), else the person's last position."""
        C = len(self.models)
        if len(p.cameras) >= 2:
            uv = np.full((C, 1, 2), np.nan)
            cov = np.broadcast_to(np.eye(2), (C, 1, 2, 2)).copy()
            uv[p.cameras, 0], cov[p.cameras, 0] = p.uv_px, p.cov_px2
            x = refine_points(self.models, self.T, uv, cov).xyz_m[0]
            if np.all(np.isfinite(x)):
                return x
        c = int(p.cameras[0])
        xy = self.models[c].normalized_from_pixels(p.uv_px[:1])[0]
        T_wc = invert(self.T[c])
        origin, ray = T_wc[:3, 3], T_wc[:3, :3] @ np.array([xy[0], xy[1], 1.0])
        if self.plane is not None:
            h = self.settings.track_height_prior_m[0] if self.heights_on else 1.6
            key = keys.track_height(self._heights[p.person][0]) if p.person in self._heights else None
            if key is not None and estimate.exists(key):
                h = float(estimate.atVector(key)[0])
            n, d = factors.height_row(self.plane, h)
            denom = float(ray @ n)
            lam = (d - n @ origin) / denom if abs(denom) > 1e-9 else -1.0
            if lam > 0:
                return origin + lam * ray
        for k, _ in reversed(self._chain[p.person][:-1]):
            if estimate.exists(k):
                return np.asarray(estimate.atPoint3(k))
        return origin + 10.0 * ray

    # ------------------------------------------------------------------ covariance
    def _covariance(self, p: _Pending, x: np.ndarray, marginal: np.ndarray) -> np.ndarray:
        """The marginal plus the per-epoch reference-point and camera-pose terms (module docstring)."""
        s = self.settings
        H = np.zeros((3, 3))
        Gs, Bs = [], []
        for c, cov in zip(p.cameras.tolist(), p.cov_px2):
            _, J = project_with_jacobian(self.models[c], self.T[c], x[None])
            W = np.linalg.inv(cov)
            G = J[0].T @ W @ J[0]
            H += G
            Gs.append(G)
            if self.pose_cov is not None:
                Bs.append((c, J[0].T @ W @ pose_jacobian(J[0], self.T[c], x)))
        if self.heights_on:
            n, _ = factors.height_row(self.plane, 0.0)
            H += np.outer(n, n) / s.track_height_epoch_sigma_m**2
        try:
            Hinv = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            return marginal
        off, bias = s.offset_sigma_m or 0.0, s.reference_bias_sigma_m or 0.0
        S = np.diag([off**2 + bias**2, off**2 + bias**2, off**2])  # the bias is horizontal
        extra = sum((G @ S @ G.T for G in Gs), np.zeros((3, 3)))
        for c, B in Bs:
            extra += B @ self.pose_cov[c] @ B.T
        return marginal + Hinv @ extra @ Hinv.T


def pose_jacobian(J_point: np.ndarray, T_cam_world: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(2, 6) d(uv)/d(δ) for GTSAM's Pose3 tangent δ = (ω rad, v m) of ``T_world_cam`` (right perturbation, the
    order of ``poses.json``'s ``pose_cov``), from ``J_point`` (2, 3) = d(uv)/dX at the world point ``x`` (m).

    With ``T_world_cam · Exp(δ)`` the point in the camera frame ``p = Rᵀ (x − t)`` becomes ``p − ω × p − v`` to
    first order, so dp/dω = [p]×, dp/dv = −I, and d(uv)/dp = J_point R."""
    R, t = T_cam_world[:3, :3], T_cam_world[:3, 3]
    p = R @ x + t
    skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    J_cam = J_point @ R.T
    return np.hstack([J_cam @ skew, -J_cam])
