"""``stereotrack demo``: render the embedded scene (cached), run the whole job on it, score it against truth."""

from __future__ import annotations

from pathlib import Path

NAME = "demo"
HELP = "render the embedded demo scene (cached), run the whole pipeline on it and print accuracy vs truth"
EXAMPLE = "stereotrack demo --preset paper-track2 --out demo_out"
PRESET_NAMES = ("paper-track1", "paper-track2", "two-people", "stop-and-go", "distractors", "three-cameras",
                "one-camera")


def add_arguments(parser) -> None:
    parser.add_argument("--preset", default="paper-track1", choices=PRESET_NAMES, help="scene (default paper-track1)")
    parser.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    parser.add_argument("--seconds", type=float, default=20.0, help="clip length (default 20 s)")
    parser.add_argument("--supersample", type=int, default=2, help="rays per pixel per axis (default 2)")
    parser.add_argument("--out", type=Path, default=Path("demo_out"), help="output folder (default demo_out)")


def run(args) -> int:
    from photogrammetry.pipeline.demo import run_demo
    from photogrammetry.pipeline.summary import print_summary

    result = run_demo(args.preset, args.seed, args.seconds, args.out, args.supersample,
                      progress=lambda msg: print(msg, flush=True))
    print(f"scene: {result.scene}")
    print_summary(result.output, result.run)
    acc = result.accuracy
    print(f"accuracy against the scene truth ({acc.get('reference_point')}; {acc.get('n_epochs')} epochs):")
    for key in ("seen_by_2", "seen_by_1", "overall"):
        s = acc.get(key)
        if s:
            print(f"  {key.replace('_', ' '):>10}: horizontal RMSE {1e3 * s['rmse_horizontal_m']:.1f} mm "
                  f"(95th pct {1e3 * s['p95_horizontal_m']:.1f} mm), vertical RMSE {1e3 * s['rmse_vertical_m']:.1f} mm,"
                  f" NEES/dof horizontal {s['nees_per_dof_horizontal']:.2f} (3D {s['nees_per_dof_3d']:.2f}),"
                  f" n={s['n']}")
    if "rtk_clock_offset" in acc:
        print(f"  RTK clock offset error: {1e3 * acc['rtk_clock_offset']['error_s']:.1f} ms")
    print(f"details: {result.output / 'demo_accuracy.json'}")
    return 0
