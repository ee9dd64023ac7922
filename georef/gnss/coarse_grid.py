"""The RTK clock search's coarse grid, every offset at once: ``_Scorer.fit``'s EM (``georef.gnss.clock``) on
arrays of the offsets × the track's epochs: symmetric 3 × 3 covariances as their six entries (inverses and
determinants by cofactors, elementwise), the design [I | H] as matrix products over the epochs.

The epochs a hypothesis does not reach are masked out (their terms zero, their medians NaN-skipped), so each
offset's ℓ equals the node-by-node fit up to the order of floating-point sums (the coarse grid cost one EM per
node in Python: 19 000 of them for a 60 s track).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the scorer and track types of the clock module, which imports this one
    from georef.gnss.clock import Track, _Scorer

SYMMETRIC_INDEX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
FULL_FROM_SYMMETRIC = (0, 1, 2, 1, 3, 4, 2, 4, 5)  # row-major 3 × 3 entries from the six of symmetric_parts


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


def symmetric_parts(X: np.ndarray) -> tuple[np.ndarray, ...]:
    """The six distinct entries (00, 01, 02, 11, 12, 22) of (..., 3, 3) symmetric matrices, each contiguous."""
    return tuple(np.ascontiguousarray(X[..., i, j]) for i, j in SYMMETRIC_INDEX)


def inverse_and_det(parts: tuple[np.ndarray, ...], shift: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The inverse (six entries) and determinant of symmetric 3 × 3 matrices given by ``symmetric_parts`` plus
    ``shift`` (broadcast) times the identity, by the adjugate (well conditioned here: covariances of a few cm)."""
    a, b, c, e, f, i = parts
    a, e, i = a + shift, e + shift, i + shift
    A, B, C = e * i - f * f, c * f - b * i, b * f - c * e
    det = a * A + b * B + c * C
    s = 1.0 / det
    return (A * s, B * s, C * s, (a * i - c * c) * s, (b * c - a * f) * s, (a * e - b * b) * s), det


def quadratic3(inv: tuple[np.ndarray, ...], r: tuple[np.ndarray, ...]) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """(Q r, rᵀ Q r) for symmetric Q given by its six entries and r by its three components (elementwise: a
    batched matmul of 3 × 3 matrices is several times slower)."""
    q00, q01, q02, q11, q12, q22 = inv
    e = (q00 * r[0] + q01 * r[1] + q02 * r[2], q01 * r[0] + q11 * r[1] + q12 * r[2],
         q02 * r[0] + q12 * r[1] + q22 * r[2])
    return e, e[0] * r[0] + e[1] * r[1] + e[2] * r[2]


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
    G = M.shape[0]
    eye = np.eye(3)
    cov = np.broadcast_to(track.cov_m2, S.shape)
    d = np.where(M[..., None], pos - track.xyz_m, 0.0)
    d3 = (d[..., 0], d[..., 1], d[..., 2])
    C0 = symmetric_parts(np.where(M[..., None, None], cov + S, eye))
    nominal = symmetric_parts(np.where(M[..., None, None], cov + S_nom, eye))
    logdet0 = np.log(inverse_and_det(nominal, 0.0)[1])
    tr0 = C0[0] + C0[3] + C0[5]
    # the design is [I | H]: an offset (3) and the lever arm along the epoch's (3, 2) heading columns H, the same
    # at every τ; the normal equations' H blocks are then sums over epochs and axes, i.e. matrix products
    H = np.ascontiguousarray(design[:, :, 3:]).reshape(n * 3, 2)  # row 3k + i: epoch k, axis i
    HH = np.einsum("nja,nlb->njlab", H.reshape(n, 3, 2), H.reshape(n, 3, 2)).reshape(n * 9, 4)
    Mf = M.astype(float)
    const = sc.log_in - 1.5 * np.log(2 * np.pi) - sc.log_u

    def nanmedian(x: np.ndarray) -> np.ndarray:
        return np.nanmedian(np.where(M, x, np.nan), axis=1)

    def weigh(r, vm):
        Ci, _ = inverse_and_det(C0, vm[:, None])
        m = quadratic3(Ci, r)[1]
        logdet = np.log(inverse_and_det(nominal, vm[:, None])[1])
        a = const - 0.5 * logdet - m / 2
        w = 1.0 / (1.0 + np.exp(np.clip(sc.log_eps - a, -700, 700)))
        return Ci, a, np.where(M, w, 0.0)

    def residual(theta):
        r = d - theta[:, None, :3] - (theta[:, 3:] @ H.T).reshape(G, n, 3)
        return (r[..., 0], r[..., 1], r[..., 2])

    def normal_equations(w, Ci):
        """Σ_k w_k Aᵀ C⁻¹ A + Λ and Σ_k w_k Aᵀ C⁻¹ d + Λ μ for every τ, with A = [I | H_k]."""
        P = np.stack(Ci, axis=-1)[..., FULL_FROM_SYMMETRIC] * w[..., None]  # (G, n, 9): w C⁻¹, row-major 3 × 3
        Pd = np.stack(quadratic3(Ci, d3)[0], axis=-1) * w[..., None]  # (G, n, 3): w C⁻¹ d
        N = np.empty((G, 5, 5))
        N[:, :3, :3] = (np.ones((1, n)) @ P).reshape(G, 3, 3)
        N[:, :3, 3:] = P.reshape(G, n, 3, 3).transpose(0, 2, 1, 3).reshape(G, 3, n * 3) @ H
        N[:, 3:, :3] = np.swapaxes(N[:, :3, 3:], 1, 2)
        N[:, 3:, 3:] = (P.reshape(G, n * 9) @ HH).reshape(G, 2, 2)
        g = np.concatenate([(np.ones((1, n)) @ Pd)[:, 0], Pd.reshape(G, n * 3) @ H], axis=1)
        return N + sc.Lam + 1e-9 * np.eye(5), g + sc.Lam @ sc.mu

    def squared(r):
        return r[0] * r[0] + r[1] * r[1] + r[2] * r[2]

    best = np.logaddexp(const - 0.5 * logdet0, sc.log_eps)
    potential = sc.potential(track)

    def em(theta, w):
        r = residual(theta)
        vm = np.maximum(0.0, nanmedian(squared(r)) / 2.366 - nanmedian(tr0) / 3)
        Ci, a, w0 = weigh(r, vm)
        w = w0 if w is None else w
        for _ in range(iterations):
            N, g = normal_equations(w, Ci)
            theta = np.linalg.solve(N, g[..., None])[..., 0]
            r = residual(theta)
            wsum = w.sum(axis=1)
            moment = np.sum(w * (squared(r) - tr0), axis=1) / (3 * np.where(wsum > 1e-9, wsum, 1.0))
            vm = np.where(wsum > 1e-9, np.maximum(0.0, moment), vm)
            Ci, a, w = weigh(r, vm)
        dev = theta - sc.mu
        ratio = np.logaddexp(a, sc.log_eps)
        mean_gain = np.sum(Mf * (ratio - best), axis=1) / count
        return (n_scale * (mean_gain + potential) - 0.5 * np.einsum("gi,ij,gj->g", dev, sc.Lam, dev),
                np.sum(Mf * ratio, axis=1))

    robust = np.tile(sc.mu, (G, 1))
    robust[:, :3] = np.nanmedian(np.where(M[..., None], d, np.nan), axis=1)
    ll_r, lr_r = em(robust, None)
    ll_a, lr_a = em(np.tile(sc.mu, (G, 1)), Mf.copy())
    take_a = ll_a > ll_r  # max() of the two starts keeps the first (robust) on a tie
    ll[ok], lr[ok] = np.where(take_a, ll_a, ll_r), np.where(take_a, lr_a, lr_r)
    return ll, lr
