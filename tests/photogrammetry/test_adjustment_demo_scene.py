"""Demo scene (rendered paper rig) with the true reference-point pixels + 0.5 px noise: RMSE vs prediction, NEES.

Slow: renders (or reuses from the cache) 12 s of ``paper-track1`` / ``paper-track2`` at 1024x768. The scene's
control coordinates are exact, so survey noise of their declared σ is drawn here (otherwise the predicted
camera uncertainty is honest for a survey but pessimistic for this scene).
"""

from __future__ import annotations

import csv
import warnings

import cv2
import numpy as np
import pytest

from photogrammetry.adjustment import AdjustmentSettings, adjust
from photogrammetry.association import target_id
from photogrammetry.camera import Calibration
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint
from photogrammetry.tiepoints import tie_observations

NAMES = ("left", "right")


def _read(path):
    with open(path, encoding="utf-8") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def _problem(folder, rng):
    from photogrammetry.scene import load_truth

    tr = load_truth(folder)
    cal = {n: Calibration(tr.cameras[n], {"fx": 0.5, "fy": 0.5, "cx": 0.5, "cy": 0.5}, 0.2) for n in NAMES}
    cps = []
    for r in _read(folder / "gcp" / "gcp_enu.csv"):
        sig = np.array([float(r["sigma_xy"]), float(r["sigma_xy"]), float(r["sigma_z"])])
        xyz = np.array([float(r["e"]), float(r["n"]), float(r["u"])]) + rng.normal(0, sig)
        cps.append(ControlPoint(r["id"], xyz, "local-enu", sig, r["role"]))
    rows = [(r["camera"], -1, 0.0, r["id"], "control", float(r["u"]), float(r["v"]), float(r["sigma_px"]))
            for r in _read(folder / "gcp" / "gcp_pixels.csv")]
    t = tr.trajectory
    left = t["camera"] == "left"
    t_left = dict(zip(zip(t["frame"][left].tolist(), t["track_id"][left].tolist()), t["t_s"][left].tolist()))
    truth: dict[tuple[int, int], list] = {}
    for n in NAMES:
        sel = t["camera"] == n
        X = np.stack([t[f"centroid_{a}"][sel] for a in "enu"], axis=1)
        T = tr.T_cam_world[n]
        pc = X @ T[:3, :3].T + T[:3, 3]
        uv = tr.cameras[n].project(pc)
        w, h = tr.cameras[n].size
        ok = (pc[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        uv = uv + rng.normal(0, 0.5, uv.shape)
        frame, tid, ts = t["frame"][sel], t["track_id"][sel], t["t_s"][sel]
        for j in np.flatnonzero(ok):
            key = (int(frame[j]), int(tid[j]))
            rows.append((n, key[0], float(ts[j]), target_id(key[1], t_left[key]), "target", uv[j, 0], uv[j, 1], 0.5))
            truth.setdefault((key[1], key[0]), []).append(X[j])
    caps = [cv2.VideoCapture(str(folder / "video" / f"{n}.avi")) for n in NAMES]
    frames = [[c.read()[1] for _ in range(8)] for c in caps]
    obs = Observations.concat([Observations.from_rows(NAMES, rows), tie_observations(frames[0], frames[1])])
    return obs, cal, cps, truth


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["paper-track2", "paper-track1"])
def test_true_pixels_on_the_demo_scene(preset):
    pytest.importorskip("photogrammetry.scene")
    from photogrammetry.scene import cached_render

    folder = cached_render(preset, seed=1, seconds=12.0, supersample=1, size=(1024, 768)).root
    nees_all = []
    for k in range(3):
        obs, cal, cps, truth = _problem(folder, np.random.default_rng(k))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            res = adjust(obs, cal, cps, AdjustmentSettings())
        tr = res.trajectories[0]
        two = tr.n_views >= 2
        ref = np.array([np.mean(truth[(tr.track_id, int(f))], axis=0) for f in tr.frame[two]])
        err = tr.xyz_m[two] - ref
        cov = tr.cov_m2[two]
        rmse = np.sqrt(np.mean(np.sum(err**2, axis=1)))
        pred = np.sqrt(np.mean(np.trace(cov, axis1=1, axis2=2)))
        assert rmse < 1.3 * pred, (preset, k, rmse, pred)
        nees_all.append(np.mean(np.einsum("ni,nij,nj->n", err, np.linalg.inv(cov), err)) / 3)
    assert 0.5 < np.mean(nees_all) < 2.0, nees_all
