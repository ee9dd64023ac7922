"""Clock offset between a GNSS log and video trajectories: which track carries the antenna, and when.

Measurement model. Epoch k of track j (video time ``t_k``, local ENU ``p_k``, covariance ``P_k``) is the
tracked point of the person who carries the antenna, seen by the log (its own clock) at ``t_k + τ``::

    q(t_k + τ) = p_k + b + R(h_k) L + e_k,      e_k ~ N(0, P_k + S(t_k + τ) + σ_m² I)

with probability 1 − ε; with probability ε (an identity switch of the tracker put another person's epochs
into the track, a gross error) it is anywhere in the volume the log spans (density u = 1/V). ``q``, ``S``:
the log's position and covariance, linear between its epochs — their covariances weighted (1 − w)² and w²
— plus the bridge variance ``(σ_a d0 d1 / 2)²`` of a walker accelerating with σ_a between them; the log is
never extrapolated. ``b``: a constant ENU offset (georeferencing bias, vertical lever arm; horizontally
N(0, σ_b²) when that is known, free otherwise; vertically free). ``L``: the antenna's horizontal offset
forward / left of the direction of motion ``h_k`` (prior N(L0, σ_L²)). ``σ_m²``: model variance (the
antenna's motion relative to the tracked point, stated σ that are too small), estimated.

Score. ℓ(j, τ) = N_j · [mean_k (log[(1 − ε) N_k / u + ε] − its value for a perfect fit at the stated
covariances) + the mean of those perfect-fit values over all the track's epochs] — the mean log-likelihood
per epoch the log reaches (at least ``MIN_OVERLAP`` of them), each epoch against its own best so that the
mean measures the fit and not which epochs the overlap holds (an offset gains nothing by moving imprecise
one-camera epochs out of the log's span), plus the track's potential, the same at every τ, so that tracks
of different length and precision compare — minus the priors' penalty, maximised over b, L, σ_m² and the
inlier weights (EM from two starts). The log-likelihood ratio against "the track is not the antenna's",
Σ_k log[(1 − ε) N_k / u + ε], decides whether any track matches. The density's normaliser uses the log's
covariance without the interpolation's gain: where between two log epochs a video epoch falls carries no
information on τ. Candidates are the whole tracks and, where a track has gaps longer than the segment gap,
each of its pieces (an identity switch across a gap).

Search: τ on a grid (``GRID_STEP_S``, every node at once: ``coarse_grid``) over the window (prior ± half-width, or
every τ at which a track meets the log), Brent around the best local maxima. A track is profiled only while its
bound (its epochs times its potential: no offset scores above it) can reach the best or the decisive set's margin,
so that the many short tracks of a long video cost nothing once a long one matches. σ_τ: from the Fisher information,
``κ / (−ℓ''(τ*))``, κ = 1 + 2 Σ ρ_k the variance inflation of the inlier residuals' correlation along the track, and at
least the half-width of the *decisive set* — every offset that the best does not beat at odds ``ODDS``:1 (of another
track: by more than that plus 2.33 σ of the difference of two independent log-likelihoods) — divided by sqrt(2 log
ODDS). The answer is *undetermined* (with the reason, never a number) when the decisive set holds separate clusters
(two offsets fit about equally well), when it reaches the end of the offsets at which the best track meets the log
(the motion does not bound τ: at constant velocity a clock offset is a constant displacement), when the best beats
"no track" by less than ``κ·log(ODDS)`` or matches fewer than ``MIN_MATCHED`` epochs. A forward antenna offset in
proportion to the speed (a head leaning with the gait) is a time shift too: it is in the estimate and cannot be told
from the clock.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from georef.gnss.coarse_grid import grid_profile
from photogrammetry.errors import InputError

GRID_STEP_S = 0.05  # coarse τ grid; every basin of the likelihood is wider than this (Brent refines it)
OUTLIER_PROBABILITY = 0.05  # ε: prior probability that a compared video epoch is not the antenna's person
ODDS = 100.0  # the best hypothesis must beat every distinct rival (and "no track") at these odds
MIN_OVERLAP = 0.5  # a hypothesis compares at least this fraction of the segment's epochs with the log
MIN_MATCHED = 5  # fewer inlier video epochs than this cannot separate τ from the offset b and the lever arm
VELOCITY_BASELINE_S = 0.5  # direction of motion: from positions this far apart
MIN_HEADING_SPEED_MPS = 0.2  # slower: no direction of motion (the lever arm is not applied)
EM_ITERATIONS = 8
COARSE_EM_ITERATIONS = 4
COARSE_EPOCHS = 150  # the coarse grid sees at most this many epochs of a segment (evenly thinned)
REFINED_PEAKS = 6  # local maxima refined on every epoch: the best few overall and each segment's best
COARSE_CHUNK = 256  # offsets scored at once by coarse_profile (memory ~ chunk × epochs × 100 floats)

# 1-σ horizontal, vertical (m) of a fix by quality where the log states none (receiver-typical values)
QUALITY_SIGMA_M = {"rtk-fixed": (0.02, 0.03), "rtk-float": (0.3, 0.5), "dgps": (0.5, 1.0), "ppp": (0.1, 0.2),
                   "sbas": (1.0, 2.0), "single": (2.5, 5.0), "dead-reckoning": (5.0, 10.0), "manual": (0.02, 0.03),
                   "reference": (0.02, 0.03), "unknown": (2.5, 5.0)}


@dataclass(frozen=True)
class Track:
    """A candidate carrier of the antenna: epochs on the video clock, local ENU, covariances (m²)."""

    track_id: int
    t_s: np.ndarray
    xyz_m: np.ndarray
    cov_m2: np.ndarray


@dataclass(frozen=True)
class Candidate:
    """A local maximum of the likelihood: track, offset (``t_log − t_video``, s), its score ℓ (the module
    docstring), the log-likelihood ratio against "no track", inlier video epochs."""

    track_id: int
    offset_s: float
    score: float
    log_lr: float
    matched: int

    def as_dict(self) -> dict:
        return {"track_id": self.track_id, "offset_s": self.offset_s, "score": self.score,
                "log_likelihood_ratio": self.log_lr, "matched_epochs": self.matched}


@dataclass(frozen=True)
class ClockEstimate:
    """Result of :func:`estimate_clock`.

    Attributes:
        status: ``estimated`` or ``undetermined`` (then ``offset_s`` / ``sigma_s`` are NaN and ``reason`` says
            why). track_id: the track that carries the antenna (-1 when undetermined).
        offset_s: ``t_log − t_video`` (s); sigma_s: its 1-σ; best_s: the best hypothesis's offset even when
            undetermined (information only).
        bias_enu_m: (3,) ``b``; lever_forward_left_m: (2,) ``L``; model_sigma_m: σ_m; inflation: κ.
        matched: inlier log epochs; n_log: log epochs; candidates: the distinct local maxima, best first.
    """

    status: str
    reason: str
    track_id: int
    offset_s: float
    sigma_s: float
    best_s: float
    bias_enu_m: np.ndarray
    lever_forward_left_m: np.ndarray
    model_sigma_m: float
    inflation: float
    matched: int
    n_log: int
    candidates: list[Candidate] = field(default_factory=list)

    @property
    def determined(self) -> bool:
        return self.status == "estimated"


def log_sigma_enu(quality: np.ndarray, sigma_enu_m: np.ndarray, t_s: np.ndarray | None = None,
                  enu_m: np.ndarray | None = None) -> np.ndarray:
    """(M, 3) 1-σ of the log's positions: the receiver's own where it states them; else, given the log's
    times and positions, measured from its own second differences (white noise of σ gives second differences
    of variance 6σ²; robust: 1.4826 · median absolute deviation; horizontal axes pooled), which also holds
    the walker's motion between epochs and so only errs on the safe side; else ``QUALITY_SIGMA_M``. The
    comparison weighs interpolated log positions by this σ: a σ stated too large would favour offsets at
    which the video epochs fall on log epochs."""
    table = np.array([QUALITY_SIGMA_M.get(str(q), QUALITY_SIGMA_M["unknown"]) for q in quality]).reshape(-1, 2)
    default = table[:, [0, 0, 1]]
    if t_s is not None and enu_m is not None and len(t_s) >= 8:
        t = np.asarray(t_s, dtype=np.float64)
        q = np.asarray(enu_m, dtype=np.float64)
        dt = np.diff(t)
        regular = np.abs(dt[1:] - dt[:-1]) <= 0.01 * np.median(dt)  # equal spacing on both sides
        d2 = (q[2:] - 2 * q[1:-1] + q[:-2])[regular]
        if d2.shape[0] >= 5:
            mad = 1.4826 * np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0) / np.sqrt(6.0)
            h = float(np.hypot(mad[0], mad[1]) / np.sqrt(2.0))
            default = np.tile([max(h, 1e-3), max(h, 1e-3), max(float(mad[2]), 1e-3)], (len(t), 1))
    s = np.asarray(sigma_enu_m, dtype=np.float64)
    return np.where(np.isfinite(s) & (s > 0), s, default)


class _Interpolator:
    """The log's position and covariance at any time between its epochs (see the module docstring)."""

    def __init__(self, t_s: np.ndarray, enu_m: np.ndarray, cov_m2: np.ndarray, accel_sigma_mps2: float):
        self.t, self.p, self.P, self.sa = t_s, enu_m, cov_m2, float(accel_sigma_mps2)
        self.median_cov = np.median(cov_m2, axis=0)

    def __call__(self, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At (K,) times: positions (K, 3), covariances (K, 3, 3), nominal covariances (K, 3, 3: the epochs'
        own, linear between them), reached (K,) bool (between two epochs; the log is never extrapolated)."""
        t = self.t
        k = np.searchsorted(t, tq, side="right")
        reached = (k >= 1) & (k <= t.size - 1)
        pos = np.zeros((tq.size, 3))
        cov = np.zeros((tq.size, 3, 3))
        nominal = np.zeros((tq.size, 3, 3))
        j = k[reached]
        t0, t1 = t[j - 1], t[j]
        w = (tq[reached] - t0) / (t1 - t0)
        pos[reached] = (1 - w)[:, None] * self.p[j - 1] + w[:, None] * self.p[j]
        # independent errors of the two epochs ((1 - w)² and w² of their covariances) and the bridge variance
        # (σ_a d0 d1 / 2)² of a walker accelerating with σ_a between them
        bridge = (self.sa * (tq[reached] - t0) * (t1 - tq[reached]) / 2) ** 2
        cov[reached] = ((1 - w)[:, None, None] ** 2 * self.P[j - 1] + w[:, None, None] ** 2 * self.P[j]
                        + bridge[:, None, None] * np.eye(3))
        nominal[reached] = (1 - w)[:, None, None] * self.P[j - 1] + w[:, None, None] * self.P[j]
        return pos, cov, nominal, reached


def offset_text(offset_s: float) -> str:
    """An offset for a message: as the log-clock time of video t = 0 (ISO, ms) when it is one (a log on a
    calendar time scale: more than 1e8 s, i.e. after 1973), else in seconds."""
    if abs(offset_s) > 1e8:
        stamp = dt.datetime.fromtimestamp(offset_s, tz=dt.UTC).isoformat(timespec="milliseconds")
        return f"video t = 0 at {stamp.replace('+00:00', 'Z')}"
    return f"{offset_s:.3f} s"


def segments(track, gap_s: float) -> list[Track]:
    """``track`` (anything with track_id, t_s, xyz_m, cov_m2) split at gaps longer than ``gap_s`` into
    :class:`Track` pieces of at least 2 epochs."""
    t = np.asarray(track.t_s, dtype=np.float64)
    cuts = np.flatnonzero(np.diff(t) > gap_s) + 1
    out = []
    for idx in np.split(np.arange(t.size), cuts):
        if idx.size >= 2:
            out.append(Track(int(track.track_id), t[idx], np.asarray(track.xyz_m, dtype=np.float64)[idx],
                             np.asarray(track.cov_m2, dtype=np.float64)[idx]))
    return out


def rival_margin(kappa: float, n_best: int, n_other: int) -> float:
    """How far below the best a hypothesis on *another* track (other data) may score by noise alone: the
    log-likelihood of k whitened residuals is −χ²_k / 2 + const with σ = sqrt(k / 2), so the difference of two
    independent ones has σ = sqrt((k_1 + k_2) / 2); k = 3 per epoch, inflated by κ; one-sided 1 % (2.33 σ)."""
    return 2.33 * float(np.sqrt(kappa * 3 * (n_best + n_other) / 2))


def headings(t: np.ndarray, enu: np.ndarray) -> np.ndarray:
    """(N, 2) unit direction of horizontal motion: central difference over ~VELOCITY_BASELINE_S, one-sided at
    the ends and next to gaps (never across a gap of more than 3 median steps); 0 where slower than
    MIN_HEADING_SPEED_MPS (no direction while standing) or without a neighbour in reach."""
    n = t.size
    out = np.zeros((n, 2))
    if n < 2:
        return out
    gap = 3.0 * float(np.median(np.diff(t)))
    half = VELOCITY_BASELINE_S / 2
    xy = enu[:, :2]

    def at(dt: float) -> np.ndarray:
        tq = t + dt
        j = np.clip(np.searchsorted(t, tq), 1, n - 1)
        t0, t1 = t[j - 1], t[j]
        ok = (tq >= t0) & (tq <= t1) & (t1 - t0 <= gap)
        w = np.where(t1 > t0, (tq - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)[:, None]
        out = (1 - w) * xy[j - 1] + w * xy[j]
        out[~ok] = np.nan
        return out

    ahead, behind = at(half), at(-half)
    has_a, has_b = np.isfinite(ahead[:, 0]), np.isfinite(behind[:, 0])
    v = np.zeros((n, 2))
    both, only_a, only_b = has_a & has_b, has_a & ~has_b, has_b & ~has_a
    v[both] = (ahead[both] - behind[both]) / (2 * half)
    v[only_a] = (ahead[only_a] - xy[only_a]) / half
    v[only_b] = (xy[only_b] - behind[only_b]) / half
    speed = np.linalg.norm(v, axis=1)
    moving = speed >= MIN_HEADING_SPEED_MPS
    out[moving] = v[moving] / speed[moving, None]
    return out


def lever_design(heading: np.ndarray) -> np.ndarray:
    """(N, 3, 5) design of a difference: offset east, north, up and a lever arm forward / left of the (N, 2)
    unit direction of motion."""
    A = np.zeros((heading.shape[0], 3, 5))
    A[:, 0, 0] = A[:, 1, 1] = A[:, 2, 2] = 1.0
    A[:, 0, 3], A[:, 1, 3] = heading[:, 0], heading[:, 1]
    A[:, 0, 4], A[:, 1, 4] = -heading[:, 1], heading[:, 0]
    return A


def correlation_inflation(residual: np.ndarray) -> float:
    """Variance inflation 1 + 2·Σ ρ_k of an estimate from (n, 3) residuals in time order that are correlated
    along the track: the mean autocorrelation of the three components, summed over lags until it first drops
    to ≤ 0."""
    r = residual - residual.mean(axis=0)
    denom = np.sum(r * r, axis=0)
    if r.shape[0] < 3 or np.any(denom <= 0):
        return 1.0
    total = 0.0
    for lag in range(1, r.shape[0] // 2):
        rho = float(np.mean(np.sum(r[lag:] * r[:-lag], axis=0) / denom))
        if rho <= 0:
            break
        total += rho
    return 1.0 + 2.0 * total


class _Scorer:
    """ℓ(j, τ) of the module docstring for one log and its priors, evaluated on the epochs of track j."""

    def __init__(self, log: _Interpolator, prior_mean, prior_precision, log_u):
        self.log = log
        self.mu, self.Lam, self.log_u = prior_mean, prior_precision, log_u
        self.log_eps, self.log_in = np.log(OUTLIER_PROBABILITY), np.log1p(-OUTLIER_PROBABILITY)

    def potential(self, track: Track) -> float:
        """The track's potential: the mean over all its epochs of an epoch's best ratio (a perfect fit, the log's
        median covariance where it does not reach), the same at every τ: what tracks of different length and
        precision compare by. No offset's ℓ exceeds ``n_scale`` times it (each epoch's ratio is at most its best;
        the priors' penalty is ≥ 0): the bound by which ``estimate_clock`` leaves out hopeless tracks."""
        every = np.linalg.slogdet(track.cov_m2 + self.log.median_cov)[1]
        return float(np.mean(np.logaddexp(self.log_in - 1.5 * np.log(2 * np.pi) - 0.5 * every - self.log_u,
                                          self.log_eps)))

    def fit(self, track: Track, head: np.ndarray, tau: float, iterations: int = EM_ITERATIONS,
            n_scale: int | None = None) -> dict:
        """EM at one τ: {'ll', 'theta', 'model_sigma', 'w' (N,), 'matched', 'whitened' (inliers' residuals)}; ``ll`` is
        the mean per epoch times ``n_scale`` (default: the track's epochs)."""
        pos, S, S_nominal, reached = self.log(track.t_s + tau)
        n = track.t_s.size
        out = {"ll": 0.0, "lr": 0.0, "theta": self.mu.copy(), "model_sigma": 0.0, "w": np.zeros(n), "matched": 0,
               "whitened": np.zeros((0, 3))}
        if reached.sum() < max(MIN_MATCHED, MIN_OVERLAP * n):
            out["ll"] = -np.inf
            return out
        d = pos[reached] - track.xyz_m[reached]
        C0 = track.cov_m2[reached] + S[reached]
        # the density's normaliser from the nominal covariance: where between two log epochs a query falls (the
        # sampling phase) is no information on τ, and the interpolation's smaller variance between epochs
        # must not make a ripple over the log's period that pulls the estimate to the midpoints
        logdet0 = np.linalg.slogdet(track.cov_m2[reached] + S_nominal[reached])
        tr0 = np.trace(C0, axis1=1, axis2=2)
        A = lever_design(head[reached])
        eye = np.eye(3)

        def weigh(r: np.ndarray, vm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """(inverse covariances, χ² per epoch, log inlier density ratio, inlier weights) with model
            variance ``vm``."""
            Ci = np.linalg.inv(C0 + vm * eye)
            m = np.sum(np.matmul(Ci, r[:, :, None])[:, :, 0] * r, axis=1)
            logdet = logdet0[1] if vm == 0 else np.linalg.slogdet(track.cov_m2[reached] + S_nominal[reached]
                                                                  + vm * eye)[1]
            a = self.log_in - 1.5 * np.log(2 * np.pi) - 0.5 * logdet - m / 2 - self.log_u
            return Ci, m, a, 1.0 / (1.0 + np.exp(np.clip(self.log_eps - a, -700, 700)))

        # each epoch's ratio is scored against its own best (a perfect fit at the stated covariances): the mean
        # per epoch then measures the fit, not the epochs' precision, and an offset gains nothing by moving
        # imprecise epochs (one camera, track ends) out of the log's span
        best = np.logaddexp(self.log_in - 1.5 * np.log(2 * np.pi) - 0.5 * logdet0[1] - self.log_u, self.log_eps)
        potential = self.potential(track)

        def em(theta: np.ndarray, w: np.ndarray | None) -> tuple:
            """EM from a start (``w`` None: the weights of ``theta``'s fit, the model variance from the median
            squared residual, isotropic: σ² χ²_3 with median 2.366 σ²) → (ℓ, θ, vm, w, r)."""
            r = d - A @ theta
            vm = max(0.0, float(np.median(np.sum(r * r, axis=1))) / 2.366 - float(np.median(tr0)) / 3)
            Ci, _, a, w0 = weigh(r, vm)
            w = w0 if w is None else w
            for _ in range(iterations):
                AtCi = np.matmul(A.transpose(0, 2, 1), Ci)
                N = np.einsum("n,nij->ij", w, np.matmul(AtCi, A)) + self.Lam + 1e-9 * np.eye(5)
                g = np.einsum("n,ni->i", w, np.matmul(AtCi, d[:, :, None])[:, :, 0]) + self.Lam @ self.mu
                theta = np.linalg.solve(N, g)
                r = d - A @ theta
                if w.sum() > 1e-9:  # moment estimate of the model variance: the residuals' excess over C0
                    vm = max(0.0, float(np.sum(w * (np.sum(r * r, axis=1) - tr0)) / (3 * w.sum())))
                Ci, _, a, w = weigh(r, vm)
            dev = theta - self.mu
            ratio = np.logaddexp(a, self.log_eps)
            ll = float((n_scale or n) * (np.mean(ratio - best) + potential) - 0.5 * dev @ self.Lam @ dev)
            return ll, theta, vm, w, r, float(np.sum(ratio))

        # two starts, the better kept (the mixture has local optima): a robust one, so that gross errors do not
        # steer the first fit (the median offset), and one with every epoch an inlier, so that a lever arm that
        # only all epochs together reveal (e.g. walking both ways) is not cut into halves
        robust = self.mu.copy()
        robust[:3] = np.median(d, axis=0)
        ll, theta, vm, w, r, lr = max(em(robust, None), em(self.mu.copy(), np.ones(d.shape[0])), key=lambda x: x[0])
        C = C0 + vm * eye
        wf = np.zeros(n)
        wf[reached] = w
        white = r / np.sqrt(np.einsum("nii->ni", C))
        out.update(ll=ll, lr=lr, theta=theta, model_sigma=float(np.sqrt(vm)), w=wf, matched=int(np.sum(w > 0.5)),
                   whitened=white[w > 0.5])
        return out


def score_bound(scorer: _Scorer, track: Track, n_scale: int) -> float:
    """An upper bound of the track's ℓ at every offset (``n_scale`` times ``_Scorer.potential``)."""
    return n_scale * scorer.potential(track)


def coarse_profile(scorer: _Scorer, track: Track, head: np.ndarray, taus: np.ndarray, iterations: int,
                   n_scale: int, chunk: int = COARSE_CHUNK) -> tuple[np.ndarray, np.ndarray]:
    """(G,) ℓ and (G,) log-likelihood ratio of ``_Scorer.fit`` at every offset of ``taus`` (G,), all at once
    (``coarse_grid.grid_profile``: the same EM on arrays of the offsets × the track's epochs)."""
    return grid_profile(scorer, track, lever_design(head), taus, iterations, n_scale,
                        max(MIN_MATCHED, MIN_OVERLAP * track.t_s.size), chunk)


def estimate_clock(tracks: list[Track], t_log: np.ndarray, enu_log: np.ndarray, sigma_log_m: np.ndarray, *,
                   prior_s: float | None = None, max_from_prior_s: float | None = None,
                   lever_prior_m: tuple[float, float] = (0.0, 0.0), lever_sigma_m: float = 0.1,
                   bias_sigma_m: float | None = None, accel_sigma_mps2: float = 0.5,
                   segment_gap_s: float = 1.0) -> ClockEstimate:
    """Which of ``tracks`` carries the antenna of the log (``t_log`` (M,) s on its clock, ``enu_log`` (M, 3),
    ``sigma_log_m`` (M, 3) 1-σ) and the clock offset ``t_log − t_video`` (see the module docstring).

    ``prior_s`` ± ``max_from_prior_s``: the search window (e.g. the UTC time of video t = 0 ± the clock's
    uncertainty); without them every offset at which a track reaches the log is searched. ``lever_prior_m``
    ± ``lever_sigma_m``: the antenna's horizontal offset forward / left of the tracked point while moving.
    ``bias_sigma_m``: how well the trajectory's horizontal position agrees with the log's apart from that
    lever arm (georeferencing bias; None = not at all: only changes of the velocity carry the offset).
    ``accel_sigma_mps2``: σ of a walker's acceleration, for the log's interpolation between its epochs.
    ``segment_gap_s``: each piece of a track between gaps longer than this is a candidate too (the tracker's
    association across such a gap may have switched identity).
    Raises InputError for unusable input; an answer the data cannot give is ``status`` ``undetermined``.
    """
    t_log = np.asarray(t_log, dtype=np.float64)
    q = np.asarray(enu_log, dtype=np.float64)
    sigma_q = np.asarray(sigma_log_m, dtype=np.float64)
    tracks = [tr for tr in tracks if len(tr.t_s) >= 2]
    if t_log.size < 2:
        raise InputError(f"clock offset: need at least 2 GNSS epochs, got {t_log.size}")
    if not tracks:
        raise InputError("clock offset: no trajectory to compare the GNSS log with")
    if lever_sigma_m <= 0 or (bias_sigma_m is not None and bias_sigma_m <= 0):
        raise InputError("clock offset: the lever-arm and bias σ must be positive (metres)")
    # log times relative to a reference near the answer: |t| ~ 1e9 s would cost Brent its precision
    t0_video = min(float(tr.t_s[0]) for tr in tracks)
    t1_video = max(float(tr.t_s[-1]) for tr in tracks)
    ref = float(np.round(t_log[0] - t0_video))
    tl = t_log - ref
    lo, hi = tl[0] - t1_video, tl[-1] - t0_video
    if prior_s is not None and max_from_prior_s is not None:
        lo, hi = max(lo, prior_s - max_from_prior_s - ref), min(hi, prior_s + max_from_prior_s - ref)
        if lo >= hi:
            raise InputError(f"clock offset: the log ({t_log[0]:.1f} .. {t_log[-1]:.1f} s) and the video do not "
                             f"overlap within {max_from_prior_s:g} s of the expected {offset_text(prior_s)}; check "
                             "[gnss] video_start_utc and max_clock_offset_s")
    span = np.ptp(q, axis=0)
    log_u = -float(np.log((span[0] + 2.0) * (span[1] + 2.0) * (span[2] + 1.0)))  # the log's extent + margins
    mu = np.array([0.0, 0.0, 0.0, float(lever_prior_m[0]), float(lever_prior_m[1])])
    lam = np.diag([0.0 if bias_sigma_m is None else bias_sigma_m**-2] * 2 + [0.0] + [lever_sigma_m**-2] * 2)
    S = np.einsum("ni,ij->nij", sigma_q**2, np.eye(3))
    scorer = _Scorer(_Interpolator(tl, q, S, accel_sigma_mps2), mu, lam, log_u)
    # candidates: every whole track, and where it has gaps longer than segment_gap_s also each piece
    pieces = []
    for tr in tracks:
        parts = segments(tr, segment_gap_s)
        pieces += [Track(int(tr.track_id), np.asarray(tr.t_s, dtype=np.float64), np.asarray(tr.xyz_m, dtype=np.float64),
                         np.asarray(tr.cov_m2, dtype=np.float64))] + (parts if len(parts) > 1 else [])
    tracks = pieces
    heads = [headings(tr.t_s, tr.xyz_m) for tr in tracks]

    # the coarse search on at most COARSE_EPOCHS epochs per segment (its ℓ scaled to the segment's epochs)
    coarse = [Track(tr.track_id, tr.t_s[::k], tr.xyz_m[::k], tr.cov_m2[::k])
              for tr in tracks for k in [max(1, int(np.ceil(tr.t_s.size / COARSE_EPOCHS)))]]
    coarse_heads = [h[:: max(1, int(np.ceil(h.shape[0] / COARSE_EPOCHS)))] for h in heads]

    def score(j: int, tau: float) -> dict:
        return scorer.fit(tracks[j], heads[j], tau)

    def score_coarse(j: int, tau: float) -> tuple[float, float]:
        f = scorer.fit(coarse[j], coarse_heads[j], tau, COARSE_EM_ITERATIONS, tracks[j].t_s.size)
        return f["ll"], f["lr"]

    grid = np.arange(lo, hi + GRID_STEP_S / 2, GRID_STEP_S)
    # no offset of a track scores above its bound (``_Scorer.potential``): the tracks are profiled in the order of
    # their bounds until the bound falls below the best score found, and after the decision every track left out
    # whose bound reaches the decisive set's margin is profiled too and the decision taken again (a long log
    # holds many short tracks, and profiling each over the whole log made the search quadratic in its length)
    bounds = [score_bound(scorer, coarse[j], tracks[j].t_s.size) for j in range(len(tracks))]
    profiles: list[np.ndarray | None] = [None] * len(tracks)
    ratios: list[np.ndarray | None] = [None] * len(tracks)

    def profile(j: int) -> None:
        profiles[j], ratios[j] = coarse_profile(scorer, coarse[j], coarse_heads[j], grid, COARSE_EM_ITERATIONS,
                                                tracks[j].t_s.size)

    running = -np.inf
    for j in sorted(range(len(tracks)), key=lambda j: -bounds[j]):
        if bounds[j] < running:
            break
        profile(j)
        if np.isfinite(profiles[j]).any():
            running = max(running, float(np.max(profiles[j][np.isfinite(profiles[j])])))
    nan3, nan2 = np.full(3, np.nan), np.full(2, np.nan)

    def undetermined(reason: str, best=None, candidates=()) -> ClockEstimate:
        return ClockEstimate("undetermined", reason, -1, float("nan"), float("nan"),
                             float(best[2] + ref) if best else float("nan"), nan3, nan2, float("nan"), float("nan"),
                             0, int(t_log.size), list(candidates))

    refined: dict[tuple[int, int], tuple[float, int, float]] = {}  # (track, grid index) → (ll, track, tau)

    def refined_maxima() -> list[tuple[float, int, float]]:
        """The profiled tracks' local maxima refined on every epoch (Brent around the node): the best
        ``REFINED_PEAKS`` overall and each track's best, best first."""
        peaks: list[tuple[float, int, int]] = []  # (coarse ll, track index, grid index) of every local maximum
        for j, (ll, lr) in enumerate(zip(profiles, ratios)):
            if ll is None:
                continue
            for k in range(grid.size):
                peak = (k == 0 or ll[k] >= ll[k - 1]) and (k == grid.size - 1 or ll[k] >= ll[k + 1])
                if np.isfinite(ll[k]) and lr[k] > 0 and peak:
                    peaks.append((float(ll[k]), j, k))
        peaks.sort(key=lambda m: -m[0])
        refine = set(range(min(REFINED_PEAKS, len(peaks))))
        refine |= {next(i for i, m in enumerate(peaks) if m[1] == j) for j in {m[1] for m in peaks}}
        for i, (_val, j, k) in enumerate(peaks):
            if i in refine and (j, k) not in refined:
                a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
                res = minimize_scalar(lambda x, j=j: min(-score(j, x)["ll"], 1e12), bounds=(a, b),
                                      method="bounded", options={"xatol": 1e-4})
                at_node = score(j, float(grid[k]))["ll"]
                refined[(j, k)] = ((-float(res.fun), j, float(res.x)) if -res.fun >= at_node
                                   else (at_node, j, float(grid[k])))
        return sorted((refined[(j, k)] for i, (_v, j, k) in enumerate(peaks) if i in refine), key=lambda m: -m[0])

    while True:
        maxima = refined_maxima()
        if not maxima:
            return undetermined("no track follows the GNSS log at any clock offset searched")
        best_ll, bj, btau = maxima[0]
        fit = score(bj, btau)
        kappa = correlation_inflation(fit["whitened"]) if fit["matched"] >= 3 else 1.0
        threshold = kappa * np.log(ODDS)
        # the decisive set: every offset (of any track) that the best does not beat at ODDS:1 (on the coarse scale)
        best_coarse = max(score_coarse(bj, btau)[0], float(np.max(profiles[bj][np.isfinite(profiles[bj])])))
        margin = [threshold + (0.0 if tracks[j].track_id == tracks[bj].track_id else rival_margin(
            kappa, tracks[bj].t_s.size, tracks[j].t_s.size)) for j in range(len(tracks))]
        late = [j for j in range(len(tracks)) if profiles[j] is None and bounds[j] >= best_coarse - margin[j]]
        if not late:
            break
        for j in late:
            profile(j)
    h = 0.01
    curv = (score(bj, btau - h)["ll"] + score(bj, btau + h)["ll"] - 2 * best_ll) / h**2
    # a kinked maximum (curvature not negative at the step h) is bounded by the decisive set below instead
    sigma = float(np.sqrt(kappa / -curv)) if curv < 0 else h / 2
    near = [grid[ll >= best_coarse - margin[j]] for j, ll in enumerate(profiles) if ll is not None]
    near.append(np.array([tau for val, j, tau in maxima if val >= best_ll - margin[j]]))
    decisive = np.unique(np.concatenate(near + [np.array([btau])]))
    clusters = np.split(decisive, np.flatnonzero(np.diff(decisive) > 2.5 * GRID_STEP_S) + 1)
    lo_d, hi_d = float(decisive[0]), float(decisive[-1])
    sigma = max(sigma, max(btau - lo_d, hi_d - btau) / np.sqrt(2 * np.log(ODDS)))  # Gaussian: ± σ·sqrt(2 log ODDS)
    seen: list[tuple[float, int, float]] = []
    for m in maxima:  # distinct candidates: one per track and basin
        if all(m[1] != s[1] or abs(m[2] - s[2]) > 2 * GRID_STEP_S for s in seen):
            seen.append(m)
    candidates = [Candidate(int(tracks[j].track_id), float(tau + ref), float(val), f["lr"], int(f["matched"]))
                  for val, j, tau in seen[:8] for f in [score(j, tau)]]
    best = maxima[0]
    if fit["matched"] < MIN_MATCHED:
        return undetermined(f"only {fit['matched']} video epochs fall on the GNSS log at the best offset (at least "
                            f"{MIN_MATCHED} are needed)", best, candidates)
    if fit["lr"] < threshold:
        return undetermined(f"no track follows the GNSS log convincingly (log-likelihood ratio {fit['lr']:.1f} "
                            f"against 'no track', {threshold:.1f} needed)", best, candidates)
    feasible = grid[np.isfinite(profiles[bj])]  # offsets at which the best segment overlaps the log enough
    if lo_d <= feasible[0] + GRID_STEP_S / 2 or hi_d >= feasible[-1] - GRID_STEP_S / 2:
        return undetermined(f"every offset from {offset_text(lo_d + ref)} to {offset_text(hi_d + ref)} fits "
                            f"(odds below {ODDS:g}:1), "
                            "up to the end of the search: the motion does not change speed or direction enough",
                            best, candidates)
    if len(clusters) > 1:
        inside = [c for c in clusters if c[0] - GRID_STEP_S <= btau <= c[-1] + GRID_STEP_S]
        rivals = [tau for val, _, tau in maxima if not any(c[0] - GRID_STEP_S <= tau <= c[-1] + GRID_STEP_S
                                                            for c in inside)]
        alt = rivals[0] if rivals else float(next(c for c in clusters if not any(c is i for i in inside))[0])
        return undetermined(f"clock offsets {offset_text(btau + ref)} and {offset_text(alt + ref)} fit about "
                            "equally well (odds "
                            f"below {ODDS:g}:1)", best, candidates)
    return ClockEstimate("estimated", "", int(tracks[bj].track_id), float(btau + ref), sigma, float(btau + ref),
                         fit["theta"][:3].copy(), fit["theta"][3:].copy(), float(fit["model_sigma"]), float(kappa),
                         int(fit["matched"]), int(t_log.size), candidates)
