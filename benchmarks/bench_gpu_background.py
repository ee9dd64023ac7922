"""Per-frame cost of the tracker's coarse background model, OpenCV against the torch path (issue #17).

Run: ``.venv/bin/python -m benchmarks.bench_gpu_background [--frames 12] [--cameras 1 2 4 8]`` (cwd the
repository; needs ``pip install '.[gpu]'``, otherwise it says so and exits 0). For each input size (1920x1080 and
1024x768, i.e. coarse 480x270 and 256x192 at the tracker's scale 4) and each number N of cameras, one frame step
is: MOG2 ``apply`` at learning rate 0.01 and the 3x3 closing of its foreground (``mask == 255``), for all N
cameras. OpenCV runs one ``BackgroundSubtractorMOG2`` per camera, in turn; the torch path runs one
``BatchedMOG2`` over all N at once, numpy frames in and numpy closed masks out (host-device copies included),
on the CPU and, when torch sees one, on the GPU (synchronised). The frames are synthetic (a textured
background, sensor noise, a moving block, a lighting step), the models warmed up on 20 frames first; OpenCV
and torch get ``--threads`` CPU threads each (default 1).
Printed: the median milliseconds per frame step over ``--frames`` steps and each torch time's ratio to
OpenCV's, measured in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

SIZES = {"1920x1080": (270, 480), "1024x768": (192, 256)}  # coarse (h, w) at scale 4


def _frames(n_cameras: int, hw: tuple[int, int], n: int, seed: int = 0) -> list[np.ndarray]:
    """``n`` frame steps, each (N, h, w, 3) uint8."""
    rng = np.random.default_rng(seed)
    h, w = hw
    bg = np.stack([cv2.GaussianBlur(rng.uniform(40, 210, (h, w, 3)).astype(np.float32), (0, 0), 1.5)
                   for _ in range(n_cameras)])
    steps = []
    for i in range(n):
        f = bg + rng.normal(0, 2.5, bg.shape).astype(np.float32)
        x = (7 * i) % (w - 30)
        f[:, h // 3:h // 3 + 40, x:x + 20] = (60, 90, 160)
        if i % 15 > 10:
            f *= 1.1
        steps.append(np.clip(f, 0, 255).astype(np.uint8))
    return steps


def _time(step, frames: list[np.ndarray], warmup: int, sync=lambda: None) -> float:
    """Median ms of ``step(frames[i])`` over the frames after ``warmup``."""
    times = []
    for i, f in enumerate(frames):
        t0 = time.perf_counter()
        step(f)
        sync()
        if i >= warmup:
            times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _opencv(n_cameras: int):
    models = [cv2.createBackgroundSubtractorMOG2(200, 16.0, True) for _ in range(n_cameras)]
    kernel = np.ones((3, 3), np.uint8)
    started = [False]

    def step(frames: np.ndarray) -> None:
        rate = 0.01 if started[0] else 1.0
        started[0] = True
        for model, frame in zip(models, frames, strict=True):
            mask = model.apply(frame, learningRate=rate)
            cv2.morphologyEx((mask == 255).view(np.uint8), cv2.MORPH_CLOSE, kernel)

    return step


def _torch(device):
    import torch

    from tracking.gpu.mog2 import BatchedMOG2
    from tracking.gpu.morphology import close

    model = BatchedMOG2(200, 16.0, True, device)
    started = [False]

    def step(frames: np.ndarray) -> None:
        rate = 0.01 if started[0] else 1.0
        started[0] = True
        mask = model.apply(torch.from_numpy(frames).to(device, non_blocking=True), rate)
        close((mask == 255).to(torch.uint8), 3).cpu().numpy()

    return step


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=12, help="timed frame steps per case (after 20 warm-up)")
    ap.add_argument("--cameras", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--threads", type=int, default=1,
                    help="CPU threads of both OpenCV and torch (1: on a shared machine, torch's OpenMP threads spin "
                         "against other processes and its times become erratic)")
    args = ap.parse_args(argv)
    try:
        import kornia  # noqa: F401
        import torch
    except ImportError as exc:
        print(f"bench_gpu_background: skipped, {exc.name} is not installed (pip install '.[gpu]')")
        return 0
    cv2.setNumThreads(args.threads)
    torch.set_num_threads(args.threads)
    devices = [("torch-cpu", torch.device("cpu"), lambda: None)]
    if torch.cuda.is_available():
        devices.append(("cuda", torch.device("cuda"), torch.cuda.synchronize))
    print(f"torch {torch.__version__} ({torch.get_num_threads()} threads), OpenCV {cv2.__version__} "
          f"({cv2.getNumThreads()} threads); ms per frame step (MOG2 apply + 3x3 close, all cameras), median of "
          f"{args.frames}")
    header = f"{'input':>10} {'coarse':>8} {'N':>2} {'opencv ms':>10}"
    for name, _, _ in devices:
        header += f" {name + ' ms':>13} {'ratio':>6}"
    print(header)
    warmup = 20
    for size, hw in SIZES.items():
        for n in args.cameras:
            frames = _frames(n, hw, warmup + args.frames)
            ref = _time(_opencv(n), frames, warmup)
            line = f"{size:>10} {hw[1]}x{hw[0]:<4} {n:>2} {ref:>10.2f}"
            for _, device, sync in devices:
                ms = _time(_torch(device), frames, warmup, sync)
                line += f" {ms:>13.2f} {ms / ref:>6.1f}"
            print(line, flush=True)
    print("ratio: torch time / OpenCV time in this run (below 1: the torch path is faster)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
