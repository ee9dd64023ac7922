"""Side stages: a stage marked ``side`` builds in another process while later independent stages run; its
error is the earlier stage's and wins, and a stage waiting on workers (``ctx.idle()``) stops at once on it."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from photogrammetry.errors import InputError
from photogrammetry.pipeline.runner import Stage, run_stages


def writes_pid(name: str, delay_s: float = 0.0, error: str | None = None):
    def build(ctx, out: Path):
        time.sleep(delay_s)
        if error is not None:
            raise InputError(error)
        (out / "pid.txt").write_text(str(os.getpid()))
        return {"stage": name}
    return build


def waits_idle(seconds: float):
    """A stage that waits like the track stage does on its workers, calling ``ctx.idle()``."""
    def build(ctx, out: Path):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ctx.idle()
            time.sleep(0.02)
        (out / "pid.txt").write_text(str(os.getpid()))
    return build


def reads_a(ctx, out: Path):
    (out / "pid.txt").write_text(ctx.artifact("a", "pid.txt").read_text())


def test_side_stage_builds_in_another_process_and_later_stages_get_its_artifact(tmp_path, toy_config):
    config = toy_config
    warmed = []
    stages = [Stage("a", writes_pid("a", 0.2), side=True), Stage("b", waits_idle(0.1)),
              Stage("c", reads_a, upstream=("a",))]
    summary = run_stages(config, stages, warm_up=lambda: warmed.append(1))
    out = tmp_path / "out"
    assert summary.actions == {"a": "ran", "b": "ran", "c": "ran"}
    assert list(summary.records) == ["a", "b", "c"] and summary.records["a"].summary == {"stage": "a"}
    assert int((out / "a" / "pid.txt").read_text()) != os.getpid()
    assert int((out / "b" / "pid.txt").read_text()) == os.getpid()
    assert (out / "c" / "pid.txt").read_text() == (out / "a" / "pid.txt").read_text()
    assert warmed == [1], "warm_up runs once, at the first idle() call"
    assert run_stages(config, stages).actions == {"a": "skipped", "b": "skipped", "c": "skipped"}


def test_a_failed_side_stage_stops_a_stage_waiting_on_its_workers(tmp_path, toy_config):
    stages = [Stage("a", writes_pid("a", error="calib/x.png: bad image"), side=True), Stage("b", waits_idle(30.0))]
    started = time.monotonic()
    with pytest.raises(InputError, match="bad image"):
        run_stages(toy_config, stages)
    assert time.monotonic() - started < 10.0
    out = tmp_path / "out"
    assert not (out / "a").exists() and not (out / "b").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp")]


def test_the_side_stage_error_wins_over_a_later_stage_error(tmp_path, toy_config):
    stages = [Stage("a", writes_pid("a", 0.3, error="first stage's error"), side=True),
              Stage("b", writes_pid("b", error="second stage's error"))]
    with pytest.raises(InputError, match="first stage's error"):
        run_stages(toy_config, stages)


def test_a_later_stage_error_is_raised_when_the_side_stage_succeeds(tmp_path, toy_config):
    stages = [Stage("a", writes_pid("a", 0.2), side=True), Stage("b", writes_pid("b", error="second stage's error"))]
    with pytest.raises(InputError, match="second stage's error"):
        run_stages(toy_config, stages)
    assert (tmp_path / "out" / "a" / "pid.txt").is_file(), "the side stage finished and was published"
