"""Live mode in real time: demo presets played at their frame rate through ``stereotrack live``, same machine.

Run: ``.venv/bin/python -m benchmarks.bench_live [--presets paper-track1,two-people,distractors] [--seconds 20]``.

Each preset is rendered (cached, 1024×768, 10 fps, two cameras), run once in batch (``run_project``: the finished
calibration and network live mode needs), then played in real time through ``run_live`` with the page served,
frames recorded and the batch re-run on the recording. Reported per preset: the frame-to-position latency (from
the reference camera's frame becoming due to its epoch's positions being emitted; median, p95, max), frames
delivered against the files' frames (none may be dropped), the loop's busy time per epoch against decode-only
(both videos decoded, nothing else, measured in the same run: the ratio is the live work's cost in decodes), and
the final live trajectory against the batch re-run (live epochs with a batch epoch at their time, and the share of
those within the batch's 1 σ).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from photogrammetry.config import load_config
from photogrammetry.live.app import LiveOptions, run_live
from photogrammetry.pipeline.stages import run_project
from photogrammetry.scene import cached_render
from tracking.video import VideoReader


def decode_only_s(config) -> tuple[float, int]:
    """(s, frames of the first camera) to decode every camera's video once, nothing else."""
    t0 = time.perf_counter()
    frames = []
    for cam in config.cameras.values():
        n = 0
        for _ in VideoReader(cam.video):
            n += 1
        frames.append(n)
    return time.perf_counter() - t0, frames[0]


def bench(preset: str, seconds: float, root: Path) -> dict:
    scene = Path(cached_render(preset, 0, seconds).root)
    config = load_config(scene / "project.toml")
    run_dir = root / preset / "run"
    run_project(config, output=run_dir, show_progress=False)
    decode_s, frames = decode_only_s(config)
    summary = run_live(config, root / preset / "live", LiveOptions(emit=False), run_dir)
    busy_per_epoch = summary["busy_s"] / max(summary["epochs"], 1)
    delivered = {n: c["frames"] for n, c in summary["streams"].items()}
    comparison = summary.get("comparison") or {}
    return {"preset": preset, "frames": frames, "delivered": delivered,
            "lost": {n: c["lost_frames"] for n, c in summary["streams"].items()},
            "epochs": summary["epochs"], "positions": summary["positions"], "latency_ms": summary["latency_ms"],
            "busy_ms_per_epoch": 1e3 * busy_per_epoch, "decode_ms_per_epoch": 1e3 * decode_s / frames,
            "busy_over_decode": busy_per_epoch / (decode_s / frames), "wall_s": summary["wall_s"],
            "within_batch_sigma": comparison.get("within_batch_sigma"), "matched": comparison.get("matched"),
            "within_batch_sigma_of_live": comparison.get("within_batch_sigma_of_live"),
            "within_live_sigma": comparison.get("within_live_sigma"),
            "batch_epochs": comparison.get("batch_epochs"), "live_epochs": comparison.get("live_epochs"),
            "dh_median_mm": 1e3 * comparison.get("dh_median_m", 0.0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", default="paper-track1,two-people,distractors")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_live-") as tmp:
        for preset in args.presets.split(","):
            r = bench(preset, args.seconds, Path(tmp))
            results.append(r)
            lat = r["latency_ms"]
            print(f"{preset}: {r['epochs']} epochs, {r['positions']} positions; latency median {lat['median']:.0f} ms "
                  f"p95 {lat['p95']:.0f} ms max {lat['max']:.0f} ms; frames {r['delivered']} of {r['frames']} "
                  f"(lost {r['lost']}); busy {r['busy_ms_per_epoch']:.0f} ms/epoch = {r['busy_over_decode']:.1f}x "
                  f"decode-only ({r['decode_ms_per_epoch']:.1f} ms); vs batch: {r['matched']} of "
                  f"{r['live_epochs']} live epochs have one of the same person ({r['batch_epochs']} batch epochs), "
                  f"{100 * (r['within_batch_sigma'] or 0):.0f} % of those within its 1 sigma "
                  f"({100 * (r['within_batch_sigma_of_live'] or 0):.0f} % of all live epochs; "
                  f"{100 * (r['within_live_sigma'] or 0):.0f} % within the live 1 sigma), median "
                  f"{r['dh_median_mm']:.1f} mm", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
