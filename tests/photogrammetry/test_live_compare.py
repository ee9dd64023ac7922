"""Live against batch (``live.finish.compare``): people matched first, then their epochs."""

from __future__ import annotations

import numpy as np

from photogrammetry.live.finish import compare
from photogrammetry.points import Trajectory


def _walk(track_id: int, t_s: np.ndarray, start_m, velocity_mps, sigma_m: float, rng=None, noise_m: float = 0.0
          ) -> Trajectory:
    xyz = np.asarray(start_m, float) + np.outer(t_s - t_s[0], velocity_mps)
    if rng is not None:
        xyz = xyz + rng.normal(0.0, noise_m, xyz.shape)
    cov = np.broadcast_to(sigma_m**2 * np.eye(3), (len(t_s), 3, 3)).copy()
    return Trajectory(track_id, t_s, np.arange(len(t_s)), xyz, cov, np.full(len(t_s), 2))


def test_people_are_matched_before_epochs_and_a_person_the_batch_lacks_is_not_compared():
    rng = np.random.default_rng(3)
    t = np.round(np.arange(0.0, 10.0, 0.1), 3)
    a = _walk(1, t, (0.0, 0.0, 1.0), (1.2, 0.0, 0.0), 0.05)
    b = _walk(2, t, (0.0, 5.0, 1.0), (0.0, -0.3, 0.0), 0.05)
    live_a = _walk(7, t, (0.0, 0.0, 1.0), (1.2, 0.0, 0.0), 0.05, rng, 0.02)
    xyz = live_a.xyz_m.copy()
    xyz[40:45, 0] += 0.3  # a stretch 6σ off: the same person still, counted as outside σ
    live_a = Trajectory(7, t, live_a.frame, xyz, live_a.cov_m2, live_a.n_views)
    live_c = _walk(8, t[50:], (3.0, 3.4, 1.0), (0.0, 0.3, 0.0), 0.05)  # nobody the batch has: 1.5-2 m from b
    out = compare([live_a, live_c], [a, b])
    assert out["live_epochs"] == 150 and out["batch_epochs"] == 200
    assert out["matched"] == 100 and out["live_without_batch"] == 50
    assert out["within_batch_sigma"] == 0.95  # the 5 epochs of the stretch fail, the rest pass
    assert out["within_batch_sigma_of_live"] == 95 / 150
    assert out["dh_median_m"] < 0.05


def test_a_live_track_may_follow_several_batch_tracks_of_one_person():
    t = np.round(np.arange(0.0, 6.0, 0.1), 3)
    whole = _walk(3, t, (1.0, 1.0, 1.0), (0.0, 1.0, 0.0), 0.04)
    first = Trajectory(1, t[:30], whole.frame[:30], whole.xyz_m[:30], whole.cov_m2[:30], whole.n_views[:30])
    rest = Trajectory(5, t[30:], whole.frame[30:], whole.xyz_m[30:] + [0.01, 0, 0], whole.cov_m2[30:],
                      whole.n_views[30:])
    out = compare([whole], [first, rest])
    assert out["matched"] == 60 and out["live_without_batch"] == 0 and out["within_batch_sigma"] == 1.0
