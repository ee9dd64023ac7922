"""A StageContext and solve stand-ins for running one stage's ``build`` without its upstream stages."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from photogrammetry.config import AdjustmentSection
from photogrammetry.points import Trajectory


def fake_adjust_context(tmp_path: Path, monkeypatch, *, sigma0: float, redundancy: int, scale: bool):
    """(context, solved trajectory) for ``stage_adjust.build`` with the observe/calibrate loads and the solve
    replaced: the solve returns one trajectory with trajectory σ0 ``sigma0`` over ``redundancy``."""
    from photogrammetry.adjustment.single_view import SingleViewSolution
    from photogrammetry.pipeline import stage_adjust

    n = 4
    solved = Trajectory(1, np.arange(n) * 0.1, np.arange(n), np.zeros((n, 3)),
                        np.tile(np.diag([1e-4, 2e-4, 3e-4]), (n, 1, 1)), np.full(n, 2))
    result = SimpleNamespace(qc={"trajectory": {"sigma0": sigma0, "redundancy": redundancy}}, warnings=(),
                             flagged=(), epochs_left_out=(), frame_label="stereo-left", camera_names=("left", "right"),
                             T_cam_world=np.stack([np.eye(4)] * 2), pose_cov=np.zeros((2, 6, 6)),
                             point_ids=np.array([], dtype=str), point_role=np.array([], dtype=str),
                             point_xyz_m=np.zeros((0, 3)), point_cov_m2=np.zeros((0, 3, 3)),
                             point_residual_m=np.zeros((0, 3)))
    sol = SingleViewSolution(result, [solved], None)
    monkeypatch.setattr(stage_adjust.artifacts, "observations", lambda ctx: (None, [], None))
    monkeypatch.setattr(stage_adjust.artifacts, "centroid_offset", lambda ctx: None)
    monkeypatch.setattr(stage_adjust.artifacts, "target_point", lambda ctx: "centroid")
    monkeypatch.setattr(stage_adjust.artifacts, "track_heights", lambda ctx: {})
    monkeypatch.setattr(stage_adjust.artifacts, "calibrations", lambda ctx: ({}, None))
    monkeypatch.setattr(stage_adjust, "solve_with_single_views", lambda *a, **k: sol)
    config = SimpleNamespace(adjustment=AdjustmentSection(scale_by_sigma0=scale))
    out = tmp_path / ("out" if not (tmp_path / "out").exists() else "out2")
    out.mkdir()
    return SimpleNamespace(config=config), solved
