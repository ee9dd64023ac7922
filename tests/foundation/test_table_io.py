"""Round trips of the stage-to-stage tables, and clear errors for damaged files."""

from __future__ import annotations

import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.points import Trajectory
from photogrammetry.table_io import read_observations, read_trajectories, write_observations, write_trajectories


def test_observations_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    rows = [("left" if i % 2 else "right", i, i * 0.1 + 1e-7, f"p{i % 3}", ("tie", "target", "control")[i % 3],
             *rng.uniform(0, 1000, 2), np.array([[0.3, 0.05], [0.05, 0.2]]) * (1 + i)) for i in range(20)]
    obs = Observations.from_rows(["left", "right"], rows)
    path = write_observations(tmp_path / "obs.csv", obs)
    back = read_observations(path)
    assert back.camera_names == obs.camera_names
    for attr in ("camera", "frame", "t_s", "point_id", "kind", "uv_px", "cov_px2"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(obs, attr))


def test_trajectory_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(4)
    a = rng.normal(size=(5, 3, 3))
    cov = a @ np.swapaxes(a, 1, 2) * 1e-4
    trajs = [Trajectory(1, np.arange(5) * 0.1, np.arange(5), rng.normal(size=(5, 3)), cov, [2, 2, 1, 2, 2]),
             Trajectory(7, [0.5], [5], [[1.0, 2.0, 3.0]], np.eye(3)[None] * 1e-4, [2], "stereo-left")]
    back = read_trajectories(write_trajectories(tmp_path / "t.csv", trajs))
    assert [t.track_id for t in back] == [1, 7] and back[1].frame_label == "stereo-left"
    for t, b in zip(trajs, back):
        np.testing.assert_array_equal(b.xyz_m, t.xyz_m)
        np.testing.assert_array_equal(b.cov_m2, t.cov_m2)
        np.testing.assert_array_equal(b.n_views, t.n_views)


def test_damaged_files_name_the_problem(tmp_path):
    bad = tmp_path / "obs.csv"
    bad.write_text("camera,frame\nleft,1\n")
    with pytest.raises(InputError, match="not an observations file"):
        read_observations(bad)
    bad.write_text("track_id,frame\n1,2\n")
    with pytest.raises(InputError, match="missing column"):
        read_trajectories(bad)
    bad.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(InputError, match="UTF-8"):
        read_trajectories(bad)
