"""The RTK clock search's coarse grid: every offset at once (``coarse_profile``) against one EM per node (the
loop over ``_Scorer.fit`` it replaced), in the same run.

Run: ``.venv/bin/python -m benchmarks.bench_rtk_clock [--lengths 20,60,180]``. A synthetic walker (turning, 1.3 m/s)
tracked at 10 frames/s with 3 cm noise, its antenna logged at 10 Hz 0.8 m above it over the video ± 5 s, no
prior on the offset: ``estimate_clock`` searches every offset at which the track meets the log. Reported per
length: seconds of the whole estimate with each coarse scorer, the ratio, and whether both chose the same offset.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import georef.gnss.clock as clock

TRUE_OFFSET_S = 3.7


def walker(t: np.ndarray) -> np.ndarray:
    """A walk that turns (its heading changes with t), local ENU m."""
    heading = 0.35 * t + 0.8 * np.sin(0.5 * t)
    step = 1.3 * 0.01 * np.column_stack([np.sin(heading), np.cos(heading)])
    fine = np.cumsum(step, axis=0)
    return np.column_stack([fine, np.zeros(len(t))])


def case(seconds: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    t_fine = np.arange(-20.0, seconds + 20.0, 0.01)
    path = walker(t_fine)

    def at(t):
        return np.column_stack([np.interp(t, t_fine, path[:, k]) for k in range(3)])

    t_video = np.arange(0.0, seconds, 0.1)
    cov = np.tile(np.eye(3) * 0.03**2, (t_video.size, 1, 1))
    track = clock.Track(1, t_video, at(t_video) + rng.normal(0, 0.03, (t_video.size, 3)), cov)
    t_log = TRUE_OFFSET_S + np.arange(-5.0, seconds + 5.0, 0.1)
    enu = at(t_log - TRUE_OFFSET_S) + [0.0, 0.0, 0.8] + rng.normal(0, 0.01, (t_log.size, 3))
    return [track], t_log, enu, np.full((t_log.size, 3), 0.01)


def loop_profile(scorer, track, head, taus, iterations, n_scale, chunk=None):
    """The baseline: one ``_Scorer.fit`` per node."""
    fits = [scorer.fit(track, head, float(t), iterations, n_scale) for t in taus]
    return np.array([f["ll"] for f in fits]), np.array([f["lr"] for f in fits])


def timed(args) -> tuple[float, clock.ClockEstimate]:
    t0 = time.perf_counter()
    est = clock.estimate_clock(*args)
    return time.perf_counter() - t0, est


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", default="20,60,180", help="video lengths (s)")
    lengths = [float(v) for v in ap.parse_args().lengths.split(",")]
    vectorised = clock.coarse_profile
    print(f"{'length s':>8s} {'nodes':>6s} {'all at once s':>13s} {'per node s':>10s} {'ratio':>6s} same offset")
    for seconds in lengths:
        args = case(seconds)
        clock.coarse_profile = vectorised
        fast, est_fast = timed(args)
        clock.coarse_profile = loop_profile
        slow, est_slow = timed(args)
        clock.coarse_profile = vectorised
        nodes = int((args[1][-1] - args[1][0] + seconds) / clock.GRID_STEP_S)
        same = est_fast.status == est_slow.status and abs(est_fast.best_s - est_slow.best_s) < 1e-6
        print(f"{seconds:8.0f} {nodes:6d} {fast:13.2f} {slow:10.2f} {slow / fast:6.1f} {same} "
              f"({est_fast.status} {est_fast.offset_s:.4f} s, true {TRUE_OFFSET_S})", flush=True)


if __name__ == "__main__":
    main()
