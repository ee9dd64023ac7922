"""``stereotrack batch`` on a local Dask cluster of 2 workers: four short sequences of two rigs and a corrupt one.

Each sequence's outputs must be byte-identical to a serial ``stereotrack run`` of it (the JSON records that hold
wall-clock times are compared without those times); the corrupt one fails alone with its one-line reason; a
rig is calibrated once; a second batch skips every stage.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from photogrammetry.cli import main
from photogrammetry.scene import render_scene

pytest.importorskip("distributed", reason="dask.distributed not installed (the dev extra has it)")

from photogrammetry.batch.report import write_batch_report  # noqa: E402
from photogrammetry.batch.runner import run_batch  # noqa: E402

TIMED_JSON = {"adjust/qc.json", "report/report.json", "georef/trajectory.meta.json"}  # + every stage.json
TIME_KEYS = {"seconds", "finished_unix_s", "started_unix_s", "timings_s", "created_utc"}


def _project(scene: Path, calib_from: Path, folder: Path, video_dir: Path | None = None) -> Path:
    text = (scene / "project.toml").read_text()
    for key in ("gcp/", "rtk/"):
        text = text.replace(f'"{key}', f'"{scene}/{key}')
    text = text.replace('"video/', f'"{video_dir or scene / "video"}/').replace('"calib/', f'"{calib_from}/calib/')
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "project.toml").write_text(text)
    return folder / "project.toml"


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("site")
    scenes = [root / f"scene{seed}" for seed in (1, 2)]
    for seed, scene in zip((1, 2), scenes):
        render_scene("paper-track2", seed, 5.0, scene, supersample=1, size=(640, 480))
    projects = [_project(scenes[0], scenes[0], root / "day1"), _project(scenes[1], scenes[0], root / "day2"),
                _project(scenes[0], scenes[0], root / "day3"), _project(scenes[1], scenes[1], root / "day4")]
    broken = root / "broken-video"
    broken.mkdir()
    for name in ("left.avi", "right.avi", "timestamps.csv"):
        data = (scenes[0] / "video" / name).read_bytes()
        (broken / name).write_bytes(data[:3000] if name == "left.avi" else data)
    projects.append(_project(scenes[0], scenes[0], root / "day5", broken))
    return {"root": root, "projects": projects}


@pytest.fixture(scope="module")
def batch(site) -> dict:
    return run_batch(site["projects"], site["root"] / "batch", None, 2)


def _comparable(path: Path, rel: str):
    if rel in TIMED_JSON or rel.endswith("stage.json"):
        return _without_times(json.loads(path.read_text()))
    return path.read_bytes()


def _without_times(value):
    if isinstance(value, dict):
        return {k: _without_times(v) for k, v in value.items() if k not in TIME_KEYS}
    if isinstance(value, list):
        return [_without_times(v) for v in value]
    return value


def test_each_sequence_matches_its_serial_run_and_the_corrupt_one_fails_alone(site, batch):
    records = {r["name"]: r for r in batch["sequences"]}
    assert [r["status"] for r in batch["sequences"]] == ["ok"] * 4 + ["failed"]
    assert "left.avi" in records["day5"]["reason"] and "\n" not in records["day5"]["reason"]
    for project, record in zip(site["projects"][:4], batch["sequences"][:4]):
        serial = site["root"] / "serial" / record["name"]
        assert main(["run", str(project), "--out", str(serial)]) == 0
        out = Path(record["output"])
        files = sorted(p.relative_to(serial).as_posix() for p in serial.rglob("*") if p.is_file())
        assert "georef/trajectory.csv" in files and "report/report.html" in files
        for rel in files:
            if rel == "stereotrack.log":
                continue
            assert _comparable(out / rel, rel) == _comparable(serial / rel, rel), f"{record['name']}: {rel}"


def test_a_rig_is_calibrated_once_and_a_second_batch_skips_every_stage(site, batch):
    assert sorted(map(sorted, batch["rigs"])) == [["day1", "day2", "day3", "day5"], ["day4"]]
    assert len(list((site["root"] / "batch/.rigs").iterdir())) == 2  # each rig calibrated once, in its folder
    assert all(r.get("calibration_shared") for r in batch["sequences"][:4])  # every sequence adopts it
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:  # an existing one
        again = run_batch(site["projects"][:4], site["root"] / "batch", cluster.scheduler_address)
    assert again["cluster"] == cluster.scheduler_address
    for record in again["sequences"]:
        assert set(record["actions"].values()) == {"skipped"}, record


def test_the_batch_report_lists_every_sequence_and_the_failure(site, batch, tmp_path):
    paths = write_batch_report(batch, tmp_path / "report")
    rows = list(csv.DictReader(paths["csv"].open()))
    assert [r["name"] for r in rows] == ["day1", "day2", "day3", "day4", "day5"]
    assert rows[4]["status"] == "failed" and "left.avi" in rows[4]["reason"]
    for row, record in zip(rows[:4], batch["sequences"]):  # the sequence's own report, not recomputed
        report = json.loads((Path(record["output"]) / "report/report.json").read_text())
        assert float(row["check_rmse_m"]) == report["adjustment"]["network"]["check_rmse_m"]
        assert int(row["epochs"]) == report["trajectory"]["n_epochs"] > 0
    doc = json.loads(paths["json"].read_text())
    assert doc["ok"] == 4 and doc["failed"] == 1 and doc["distributions"]["epochs"]["n"] == 4
    assert "day5" in paths["html"].read_text() and "failed" in paths["html"].read_text()


def test_the_cli_exits_non_zero_when_a_sequence_failed(site, tmp_path, capsys):
    code = main(["batch", str(site["projects"][4]), "--workers", "1", "--out", str(tmp_path / "o"), "--report",
                 str(tmp_path / "r")])
    assert code == 1
    out = capsys.readouterr().out
    assert "day5: FAILED" in out and "0 done, 1 failed" in out and (tmp_path / "r/batch.html").is_file()


def _environ(name: str) -> str | None:
    import os

    return os.environ.get(name)


def test_local_workers_keep_the_adaptive_mmap_threshold():
    """Dask's MALLOC_TRIM_THRESHOLD_ fixes glibc's mmap threshold (every frame-sized array mapped and zeroed
    anew: tracking 1.6x slower in a worker); the local cluster's workers start without it, the rest of Dask's
    worker environment (one BLAS thread) kept."""
    import os

    from distributed import Client

    from photogrammetry.batch.runner import MALLOC_TRIM, local_cluster

    before = os.environ.get(MALLOC_TRIM)
    os.environ[MALLOC_TRIM] = "65536"  # what an earlier default cluster of this process leaves in its environment
    try:
        cluster = local_cluster(1)
        assert os.environ[MALLOC_TRIM] == "65536"  # this process's own environment as it was
        try:
            with Client(cluster) as client:
                assert client.submit(_environ, MALLOC_TRIM).result() is None
                assert client.submit(_environ, "OPENBLAS_NUM_THREADS").result() == "1"
        finally:
            cluster.close()
    finally:
        if before is None:
            os.environ.pop(MALLOC_TRIM, None)
        else:
            os.environ[MALLOC_TRIM] = before
