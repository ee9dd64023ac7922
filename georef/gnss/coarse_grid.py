"""The RTK clock search's coarse grid, every offset at once: ``_Scorer.fit``'s EM (``georef.gnss.clock``) on
arrays of the offsets × the track's epochs, with 3 × 3 determinants and inverses by cofactors.

The epochs a hypothesis does not reach are masked out (their terms zero, their medians NaN-skipped), so each
offset's ℓ equals the node-by-node fit up to the order of floating-point sums (the coarse grid cost one EM per
node in Python: 19 000 of them for a 60 s track).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the scorer and track types of the clock module, which imports this one
    from georef.gnss.clock import Track, _Scorer


def grid_profile(scorer: _Scorer, track: Track, design: np.ndarray, taus: np.ndarray, iterations: int,
                 n_scale: int, min_reached: float, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """(G,) ℓ and (G,) log-likelihood ratio at every offset of ``taus`` (G,), ``chunk`` offsets at a time.

    ``design``: (N, 3, 5) the lever-arm design of the track's epochs (``clock.lever_design``); ``min_reached``:
    the fewest epochs the log must reach for an offset to be scored (else ℓ = −inf)."""
    ll, lr = np.full(taus.size, -np.inf), np.zeros(taus.size)
    for lo in range(0, taus.size, chunk):
        part = slice(lo, min(lo + chunk, taus.size))
        ll[part], lr[part] = _chunk(scorer, track, design, taus[part], iterations, n_scale, min_reached)
    return ll, lr


def det3(X: np.ndarray) -> np.ndarray:
    """Determinants of (..., 3, 3) matrices (the cofactor expansion: one vector operation for any stack)."""
    return (X[..., 0, 0] * (X[..., 1, 1] * X[..., 2, 2] - X[..., 1, 2] * X[..., 2, 1])
            - X[..., 0, 1] * (X[..., 1, 0] * X[..., 2, 2] - X[..., 1, 2] * X[..., 2, 0])
            + X[..., 0, 2] * (X[..., 1, 0] * X[..., 2, 1] - X[..., 1, 1] * X[..., 2, 0]))


def inv3(X: np.ndarray) -> np.ndarray:
    """Inverses of (..., 3, 3) matrices by their adjugates (well conditioned here: covariances of a few cm)."""
    out = np.empty_like(X)
    for i in range(3):
        for j in range(3):
            r0, r1 = [k for k in range(3) if k != j]  # the cofactor of (j, i), transposed into (i, j)
            c0, c1 = [k for k in range(3) if k != i]
            out[..., i, j] = (-1) ** (i + j) * (X[..., r0, c0] * X[..., r1, c1] - X[..., r0, c1] * X[..., r1, c0])
    return out / det3(X)[..., None, None]


def _chunk(sc: _Scorer, track: Track, design: np.ndarray, taus: np.ndarray, iterations: int, n_scale: int,
           min_reached: float) -> tuple[np.ndarray, np.ndarray]:
    G, n = taus.size, track.t_s.size
    pos, S, S_nom, reached = sc.log((track.t_s[None, :] + taus[:, None]).ravel())
    pos, S, S_nom, M = pos.reshape(G, n, 3), S.reshape(G, n, 3, 3), S_nom.reshape(G, n, 3, 3), reached.reshape(G, n)
    count = M.sum(axis=1)
    ok = count >= min_reached
    ll, lr = np.full(G, -np.inf), np.zeros(G)
    if not ok.any():
        return ll, lr
    pos, S, S_nom, M, count = pos[ok], S[ok], S_nom[ok], M[ok], count[ok]
    eye = np.eye(3)
    cov = np.broadcast_to(track.cov_m2, S.shape)
    d = np.where(M[..., None], pos - track.xyz_m, 0.0)
    C0 = np.where(M[..., None, None], cov + S, eye)
    nominal = np.where(M[..., None, None], cov + S_nom, eye)
    logdet0 = np.log(det3(nominal))
    tr0 = np.trace(C0, axis1=2, axis2=3)
    A = np.broadcast_to(design, M.shape + (3, 5))
    At = np.swapaxes(A, -1, -2)
    Mf = M.astype(float)
    const = sc.log_in - 1.5 * np.log(2 * np.pi) - sc.log_u

    def nanmedian(x: np.ndarray) -> np.ndarray:
        return np.nanmedian(np.where(M, x, np.nan), axis=1)

    def weigh(r, vm):
        Ci = inv3(C0 + vm[:, None, None, None] * eye)
        m = np.sum((Ci @ r[..., None])[..., 0] * r, axis=-1)
        logdet = np.log(det3(nominal + vm[:, None, None, None] * eye))
        a = const - 0.5 * logdet - m / 2
        w = 1.0 / (1.0 + np.exp(np.clip(sc.log_eps - a, -700, 700)))
        return Ci, a, np.where(M, w, 0.0)

    best = np.logaddexp(const - 0.5 * logdet0, sc.log_eps)
    every = np.linalg.slogdet(track.cov_m2 + sc.log.median_cov)[1]
    potential = float(np.mean(np.logaddexp(const - 0.5 * every, sc.log_eps)))

    def em(theta, w):
        r = d - (A @ theta[:, None, :, None])[..., 0]
        vm = np.maximum(0.0, nanmedian(np.sum(r * r, axis=2)) / 2.366 - nanmedian(tr0) / 3)
        Ci, a, w0 = weigh(r, vm)
        w = w0 if w is None else w
        for _ in range(iterations):
            AtCi = At @ Ci
            N = np.sum(w[..., None, None] * (AtCi @ A), axis=1) + sc.Lam + 1e-9 * np.eye(5)
            g = np.sum(w[..., None] * (AtCi @ d[..., None])[..., 0], axis=1) + sc.Lam @ sc.mu
            theta = np.linalg.solve(N, g[..., None])[..., 0]
            r = d - (A @ theta[:, None, :, None])[..., 0]
            wsum = w.sum(axis=1)
            moment = np.sum(w * (np.sum(r * r, axis=2) - tr0), axis=1) / (3 * np.where(wsum > 1e-9, wsum, 1.0))
            vm = np.where(wsum > 1e-9, np.maximum(0.0, moment), vm)
            Ci, a, w = weigh(r, vm)
        dev = theta - sc.mu
        ratio = np.logaddexp(a, sc.log_eps)
        mean_gain = np.sum(Mf * (ratio - best), axis=1) / count
        return (n_scale * (mean_gain + potential) - 0.5 * np.einsum("gi,ij,gj->g", dev, sc.Lam, dev),
                np.sum(Mf * ratio, axis=1))

    robust = np.tile(sc.mu, (M.shape[0], 1))
    robust[:, :3] = np.nanmedian(np.where(M[..., None], d, np.nan), axis=1)
    ll_r, lr_r = em(robust, None)
    ll_a, lr_a = em(np.tile(sc.mu, (M.shape[0], 1)), Mf.copy())
    take_a = ll_a > ll_r  # max() of the two starts keeps the first (robust) on a tie
    ll[ok], lr[ok] = np.where(take_a, ll_a, ll_r), np.where(take_a, lr_a, lr_r)
    return ll, lr
