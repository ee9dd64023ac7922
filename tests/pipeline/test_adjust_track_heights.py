"""The adjust stage reads the heights the observe stage measured in one view (``association.json``'s optional
``track_heights``) and hands them to the adjustment as per-track priors."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from photogrammetry.config import AdjustmentSection
from photogrammetry.errors import InputError
from photogrammetry.pipeline import artifacts, stage_adjust


def _ctx(tmp_path: Path, association: dict):
    (tmp_path / "observe").mkdir(exist_ok=True)
    (tmp_path / "observe" / artifacts.ASSOCIATION).write_text(json.dumps(association))
    return SimpleNamespace(artifact=lambda stage, name: tmp_path / stage / name)


def test_track_heights_are_read_from_the_association_record(tmp_path: Path):
    ctx = _ctx(tmp_path, {"point": "head", "track_heights": {"3": [1.52, 0.04], "7": [1.71, 0.06]}})
    assert artifacts.track_heights(ctx) == {3: (1.52, 0.04), 7: (1.71, 0.06)}
    assert artifacts.track_heights(_ctx(tmp_path, {"point": "head"})) == {}  # written before heights were measured


@pytest.mark.parametrize("bad", [{"3": [1.52]}, {"3": 1.52}, {"x": [1.5, 0.1]}, ["1.5"]])
def test_a_malformed_track_heights_entry_names_the_file(tmp_path: Path, bad):
    with pytest.raises(InputError, match="association.json: track_heights"):
        artifacts.track_heights(_ctx(tmp_path, {"track_heights": bad}))


def test_the_heights_become_the_priors_of_those_tracks_height_variables():
    s = stage_adjust.trajectory_settings(AdjustmentSection(), None, "head", {3: (1.52, 0.04)})
    assert s.track_height_priors_m == {3: (1.52, 0.04)} and s.track_height_prior_m is not None
    assert stage_adjust.trajectory_settings(AdjustmentSection(), None, "head", {}).track_height_priors_m is None
    # no track height variables (the centroid, or the height prior switched off): nothing to be a prior of
    assert stage_adjust.trajectory_settings(AdjustmentSection(), None, "centroid", {3: (1.5, 0.1)}
                                            ).track_height_priors_m is None
    off = stage_adjust.trajectory_settings(AdjustmentSection(height_prior=False), None, "head", {3: (1.5, 0.1)})
    assert off.track_height_priors_m is None


def test_the_stage_passes_them_to_the_solve(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    from tests.pipeline._stage_fakes import fake_adjust_context

    ctx, _ = fake_adjust_context(tmp_path, monkeypatch, sigma0=1.0, redundancy=100, scale=True)
    solved = stage_adjust.solve_with_single_views  # the fake's solve
    seen = {}

    def capture(obs, calibrations, control, base, *args, **kwargs):
        seen["base"] = base
        return solved()

    monkeypatch.setattr(stage_adjust.artifacts, "target_point", lambda ctx: "head")
    monkeypatch.setattr(stage_adjust.artifacts, "track_heights", lambda ctx: {3: (1.52, 0.04)})
    monkeypatch.setattr(stage_adjust, "solve_with_single_views", capture)
    stage_adjust.build(ctx, tmp_path / "out")
    assert seen["base"].track_height_priors_m == {3: (1.52, 0.04)}
