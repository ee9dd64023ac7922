"""Adjustment speed and accuracy: GTSAM vs a scipy sparse-Jacobian bundle adjustment vs per-epoch DLT.

Run: ``.venv/bin/python -m benchmarks.bench_adjustment [--epochs 100 1000 10000]``. The synthetic paper rig
(tests/photogrammetry/_synthetic_rig.py: 1024x768, f ≈ 1300 px, base 2 m, 20° convergence, tracks at 6 m and
10 m, 12 control points σ 5 mm, 60 tie points, 0.5 px noise) with N target epochs (half per track). Methods,
all from the same PnP cameras and DLT points, scored on the epochs seen by both cameras:
- ``dlt``: cameras from PnP on the control marks, then per-epoch DLT (no adjustment, no covariances);
- ``scipy``: ``least_squares(trf, lsmr)`` over cameras, control, tie and target points with an analytic sparse
  Jacobian (aniposelib style, linear loss, no covariances);
- ``gtsam-joint``: ``adjust(mode="joint", robust="none")`` with per-epoch covariances;
- ``gtsam-2stage``: ``adjust()`` defaults (two-stage, Huber, data snooping) with per-epoch covariances;
- ``gtsam-joint-motion``: joint mode with the constant-velocity prior (0.5 m/s²), Huber, covariances (the cameras
  of the joint graph without the prior, the trajectory with it through them, their covariance propagated);
- ``gtsam-2stage-motion-offset``: two-stage with the motion prior and a centroid offset process (σ 2 cm, τ 1 s):
  the pipeline's default path, covariances by the Monte Carlo sandwich.
Prints seconds and 3D RMSE per method and their ratios to scipy measured in the same run (busy machine:
trust ratios).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy: small dense algebra
    os.environ.setdefault(_var, "1")  # on a busy 2-core machine multi-threaded BLAS was ~10x slower here

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402
from scipy.sparse import coo_matrix  # noqa: E402

from photogrammetry.adjustment import AdjustmentSettings, adjust  # noqa: E402
from photogrammetry.association import target_id  # noqa: E402
from photogrammetry.resection import resect  # noqa: E402
from photogrammetry.triangulation import triangulate_dlt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "photogrammetry"))
from _synthetic_rig import CAMERAS, make_rig, observe  # noqa: E402


def _setup(n_epochs: int, seed: int = 0):
    rig = make_rig(n_epochs=max(n_epochs // 2, 2), seed=seed)
    rng = np.random.default_rng(seed + 1)
    obs = observe(rig, rng)
    cps = rig.control_points(rng)
    truth = {}
    for tr in rig.tracks:
        truth.update({target_id(tr.track_id, t): x for t, x in zip(tr.t_s, tr.xyz_m)})
    return rig, obs, cps, truth


def _pnp(rig, obs, cps):
    coords = {cp.id: cp.coords for cp in cps}
    Ts = []
    for i, cam in enumerate(CAMERAS):
        m = (obs.camera == i) & (obs.kind == "control")
        Ts.append(resect(rig.calibrations[cam].camera, np.array([coords[p] for p in obs.point_id[m]]),
                         obs.uv_px[m])[0])
    return Ts


def _two_view_targets(obs):
    tgt = obs.of_kind("target")
    uv, ids = tgt.dense()
    both = np.all(np.isfinite(uv), axis=(0, 2))
    return uv[:, both], ids[both]


def _rmse(xyz, ids, truth):
    ref = np.array([truth[p] for p in ids])
    return float(np.sqrt(np.mean(np.sum((xyz - ref) ** 2, axis=1))))


def run_dlt(rig, obs, cps):
    Ts = _pnp(rig, obs, cps)
    uv, ids = _two_view_targets(obs)
    cams = [rig.calibrations[c].camera for c in CAMERAS]
    return triangulate_dlt(cams, Ts, uv), ids


def run_scipy(rig, obs, cps):
    """Joint bundle adjustment with scipy: parameters [rvec, tvec] per camera, then points (static, targets)."""
    cams = [rig.calibrations[c].camera for c in CAMERAS]
    Ts = _pnp(rig, obs, cps)
    uv_t, ids_t = _two_view_targets(obs)
    keep = (obs.kind != "target") | np.isin(obs.point_id, ids_t)
    o = obs.select(keep)
    ids = o.point_ids()
    col = {p: j for j, p in enumerate(ids.tolist())}
    pt = np.array([col[p] for p in o.point_id.tolist()])
    dense, _ = o.dense(ids)
    X0 = triangulate_dlt(cams, Ts, dense)
    coords = {cp.id: (cp.coords, cp.sigma_m) for cp in cps}
    ctrl = np.array([col[p] for p in coords if p in col])
    ctrl_xyz = np.array([coords[ids[j]][0] for j in ctrl])
    ctrl_sig = np.array([coords[ids[j]][1] for j in ctrl])
    X0[ctrl] = ctrl_xyz
    x0 = np.concatenate([np.concatenate([cv2.Rodrigues(T[:3, :3])[0].ravel(), T[:3, 3]]) for T in Ts] + [X0.ravel()])
    nc, n_obs = len(cams), len(o)
    w = 1.0 / o.sigma_px

    def split(x):
        return x[: 6 * nc].reshape(nc, 6), x[6 * nc:].reshape(-1, 3)

    def project(x):
        poses, X = split(x)
        uv = np.zeros((n_obs, 2))
        jac = np.zeros((n_obs, 2, 9))  # rvec, tvec, point
        for c in range(nc):
            m = o.camera == c
            p, J = cv2.projectPoints(X[pt[m]].reshape(-1, 1, 3), poses[c, :3], poses[c, 3:], cams[c].K, cams[c].dist)
            uv[m] = p.reshape(-1, 2)
            J = J.reshape(-1, 2, J.shape[1])
            R, _ = cv2.Rodrigues(poses[c, :3])
            jac[m, :, :6] = J[:, :, :6]
            jac[m, :, 6:] = J[:, :, 3:6] @ R
        return uv, jac

    def fun(x):
        uv, _ = project(x)
        r = ((uv - o.uv_px) * w[:, None]).ravel()
        return np.concatenate([r, ((split(x)[1][ctrl] - ctrl_xyz) / ctrl_sig).ravel()])

    def jac(x):
        _, J = project(x)
        J = J * w[:, None, None]
        rows = np.repeat(np.arange(2 * n_obs).reshape(n_obs, 2, 1), 9, axis=2)
        cols = np.concatenate([6 * o.camera[:, None] + np.arange(6), 6 * nc + 3 * pt[:, None] + np.arange(3)], axis=1)
        cols = np.broadcast_to(cols[:, None, :], (n_obs, 2, 9))
        r2 = 2 * n_obs + np.arange(3 * len(ctrl))
        c2 = (6 * nc + 3 * ctrl[:, None] + np.arange(3)).ravel()
        data = np.concatenate([J.ravel(), 1.0 / ctrl_sig.ravel()])
        return coo_matrix((data, (np.concatenate([rows.ravel(), r2]), np.concatenate([cols.ravel(), c2]))),
                          shape=(2 * n_obs + 3 * len(ctrl), len(x))).tocsr()

    sol = least_squares(fun, x0, jac=jac, method="trf", tr_solver="lsmr", x_scale="jac",
                        tr_options={"atol": 1e-12, "btol": 1e-12}, ftol=1e-10, xtol=1e-10)
    X = split(sol.x)[1]
    return X[[col[p] for p in ids_t]], ids_t


def run_gtsam(rig, obs, cps, **settings):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = adjust(obs, rig.calibrations, cps, AdjustmentSettings(**settings))
    xyz, ids = [], []
    for tr in res.trajectories:
        two = tr.n_views >= 2
        xyz.append(tr.xyz_m[two])
        ids += [target_id(tr.track_id, t) for t in tr.t_s[two]]
        if not np.all(np.isfinite(tr.cov_m2[two])):
            raise RuntimeError(f"track {tr.track_id}: covariances missing")
    return np.concatenate(xyz), np.array(ids)


METHODS = {
    "dlt": run_dlt,
    "scipy": run_scipy,
    "gtsam-joint": lambda r, o, c: run_gtsam(r, o, c, mode="joint", robust="none"),
    "gtsam-2stage": lambda r, o, c: run_gtsam(r, o, c),
    "gtsam-joint-motion": lambda r, o, c: run_gtsam(r, o, c, mode="joint", motion_prior_sigma_a_m_s2=0.5),
    "gtsam-2stage-motion-offset": lambda r, o, c: run_gtsam(r, o, c, motion_prior_sigma_a_m_s2=0.5,
                                                            offset_sigma_m=0.02, offset_tau_s=1.0),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--epochs", type=int, nargs="+", default=[100, 1000, 10000])
    args = parser.parse_args(argv)
    print(f"{'epochs':>7} {'method':>13} {'time_s':>8} {'rmse_mm':>8} {'t/scipy':>8} {'rmse/scipy':>10}")
    for n in args.epochs:
        rig, obs, cps, truth = _setup(n)
        rows = {}
        for name, fn in METHODS.items():
            t0 = time.perf_counter()
            xyz, ids = fn(rig, obs, cps)
            rows[name] = (time.perf_counter() - t0, _rmse(xyz, ids, truth))
        ts, rs = rows["scipy"]
        for name, (t, r) in rows.items():
            print(f"{n:>7} {name:>13} {t:8.3f} {1000 * r:8.2f} {t / ts:8.2f} {r / rs:10.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
