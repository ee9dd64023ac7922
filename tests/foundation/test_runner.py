"""Stage runner: skip current stages, redo from a stage, keep finished stages when a later one fails."""

from __future__ import annotations

from pathlib import Path

import pytest

from photogrammetry.errors import InputError
from photogrammetry.pipeline.runner import Stage, run_stages


def toy_stages(calls: list[str], fail_at: str | None = None) -> list[Stage]:
    def builder(name: str):
        def build(ctx, out: Path):
            calls.append(name)
            if name == fail_at:
                raise RuntimeError("boom")
            upstream = "" if name == "a" else ctx.artifact("a", "a.txt").read_text()
            (out / f"{name}.txt").write_text(name + upstream)
            return {"stage": name}
        return build

    return [Stage("a", builder("a"), inputs=lambda c: [c.cameras["left"].video]),
            Stage("b", builder("b"), upstream=("a",)), Stage("c", builder("c"), upstream=("b",))]


def test_second_run_skips_everything_and_input_change_reruns_downstream(tmp_path, toy_config):
    config, calls = toy_config, []
    first = run_stages(config, toy_stages(calls))
    assert first.actions == {"a": "ran", "b": "ran", "c": "ran"}
    assert run_stages(config, toy_stages(calls)).actions == {"a": "skipped", "b": "skipped", "c": "skipped"}
    config.cameras["left"].video.write_bytes(b"changed")
    assert run_stages(config, toy_stages(calls)).actions == {"a": "ran", "b": "ran", "c": "ran"}
    assert (tmp_path / "out" / "stereotrack.log").read_text().count("stage a: running") == 2


def test_from_stage_redoes_it_and_later_ones(tmp_path, toy_config):
    config, calls = toy_config, []
    run_stages(config, toy_stages(calls))
    calls.clear()
    assert run_stages(config, toy_stages(calls), from_stage="b").actions == {"a": "skipped", "b": "ran", "c": "ran"}
    assert calls == ["b", "c"]
    with pytest.raises(InputError, match="unknown stage"):
        run_stages(config, toy_stages(calls), from_stage="zzz")


def test_failure_keeps_finished_stages_and_resume_continues(tmp_path, toy_config):
    config, calls = toy_config, []
    with pytest.raises(RuntimeError):
        run_stages(config, toy_stages(calls, fail_at="b"))
    out = tmp_path / "out"
    assert (out / "a" / "a.txt").exists() and not (out / "b").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp")]
    calls.clear()
    assert run_stages(config, toy_stages(calls)).actions == {"a": "skipped", "b": "ran", "c": "ran"}


def test_from_stage_needs_earlier_stages_done(tmp_path, toy_config):
    with pytest.raises(InputError, match="not current"):
        run_stages(toy_config, toy_stages([]), from_stage="b")
