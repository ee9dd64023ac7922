"""Execute the notebooks with nbclient and store them with their outputs (``pip install -e .[notebooks]``).

    python notebooks/execute.py                      # all five, in place
    python notebooks/execute.py 03_static_grid_thesis --workdir out/nb   # one, keeping what it writes

Each notebook runs in a fresh ``python3`` kernel whose current folder is a temporary folder (or
``--workdir``), so what it writes (demo outputs, tracker evaluations) stays out of the repository; the
shared data is found through ``STEREOTRACK_SHARED_DATA``, set here to ``../shared/data`` beside the
repository unless already set. ``tests/foundation/test_notebooks.py`` uses ``execute`` too.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
NAMES = ("01_calibration_table1", "02_demo_trajectory_table2_fig5", "03_static_grid_thesis", "04_tracker_tables",
         "meva_triangulate")


def execute(nb, workdir: Path, timeout: int = 1800):
    """Run every code cell of the nbformat node ``nb`` in place in a ``python3`` kernel started in ``workdir``.

    The kernel imports this checkout's packages (the repository is put first on its PYTHONPATH) and raises
    ``nbclient.exceptions.CellExecutionError`` on the first failing cell."""
    import nbclient

    path = os.environ.get("PYTHONPATH")
    kernel_env = {"PYTHONPATH": str(REPO) + (os.pathsep + path if path else ""),
                  "STEREOTRACK_SHARED_DATA": os.environ.get("STEREOTRACK_SHARED_DATA",
                                                            str(REPO.parent / "shared" / "data"))}
    saved = {key: os.environ.get(key) for key in kernel_env}
    os.environ.update(kernel_env)  # the kernel inherits this process's environment
    try:
        nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                                resources={"metadata": {"path": str(workdir)}}).execute()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return nb


def main(argv: list[str] | None = None) -> int:
    import nbformat

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", default=list(NAMES), help="notebook names (default: all)")
    parser.add_argument("--workdir", type=Path, help="current folder of the kernels (default: a temporary one)")
    parser.add_argument("--timeout", type=int, default=1800, help="seconds per cell (default 1800)")
    args = parser.parse_args(argv)
    for name in args.names:
        path = HERE / f"{Path(name).stem}.ipynb"
        nb = nbformat.read(path, as_version=4)
        with tempfile.TemporaryDirectory(prefix="stereotrack-nb-") as tmp:
            workdir = args.workdir.resolve() if args.workdir else Path(tmp)
            workdir.mkdir(parents=True, exist_ok=True)
            execute(nb, workdir, args.timeout)
        nbformat.write(nb, path)
        print(f"{path.name}: {path.stat().st_size / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
