"""The ``stereotrack`` command line: a thin shell over stage functions.

Subcommands are discovered from the modules of ``photogrammetry.commands``; each module defines
``NAME`` (str), ``HELP`` (one line), ``EXAMPLE`` (a shell line), ``add_arguments(parser)`` and
``run(args) -> int``. Project errors become one stderr line and exit code 2 (traceback with --debug).
"""

from __future__ import annotations

import os

# Multithreaded BLAS on small dense blocks made the adjustment ~10x slower on a shared 2-core machine
# (measured); the CLI runs single-threaded BLAS unless the user says otherwise. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import logging  # noqa: E402
import pkgutil  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from photogrammetry import commands  # noqa: E402
from photogrammetry.errors import InputError, OptimizationError  # noqa: E402

EXIT_USER_ERROR = 2


def project_errors() -> tuple[type[BaseException], ...]:
    """Exception types that are the user's to fix (printed as one line)."""
    from tracking.errors import InputError as TrackingInputError

    return (InputError, TrackingInputError, OptimizationError, FileNotFoundError, PermissionError,
            IsADirectoryError, NotADirectoryError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stereotrack",
        description="Georeferenced, precision-rated 3D trajectories from synchronized fixed-camera videos.",
        epilog="Example: stereotrack init courtyard && stereotrack run courtyard/project.toml",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="log more detail")
    from photogrammetry import __version__

    parser.add_argument("--version", action="version", version=f"stereotrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _command_modules():
        cmd = sub.add_parser(
            module.NAME,
            help=module.HELP,
            description=module.HELP,
            epilog=f"Example:\n  {module.EXAMPLE}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def _command_modules() -> list:
    modules = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        modules.append(importlib.import_module(f"{commands.__name__}.{info.name}"))
    return sorted(modules, key=lambda m: m.NAME)


OWN_LOGGERS = ("stereotrack", "photogrammetry", "tracking", "georef")


def configure_logging(verbose: bool) -> None:
    """INFO on the console; ``-v`` adds DEBUG of this program's own loggers only.

    Principle: ``-v`` is for reading what stereotrack does; the libraries it uses (matplotlib, PIL, numba,
    ...) log hundreds of DEBUG lines about fonts and plugins that drown it (363 matplotlib lines in one run),
    so they stay at INFO."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    for name in OWN_LOGGERS:
        logging.getLogger(name).setLevel(logging.DEBUG if verbose else logging.NOTSET)


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--origin -25.6,-49.3,900`` → ``--origin=-25.6,-49.3,900``: a value that starts with a minus sign and a
    digit after a long option is that option's value, as written (argparse takes it for an option unless it is
    one plain negative number). Principle: coordinates west and south are negative; they must work as typed."""
    out: list[str] = []
    for token in argv:
        prev = out[-1] if out else ""
        if (re.match(r"^-\.?\d", token) and prev.startswith("--") and "=" not in prev and prev != "--"):
            out[-1] = f"{prev}={token}"
        else:
            out.append(token)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = join_negative_values(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        configure_logging(args.verbose)
        if not getattr(args, "_run", None):
            parser.print_help()
            return EXIT_USER_ERROR
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("stereotrack: interrupted; finished stages are kept, rerun to resume", file=sys.stderr)
        return 130
    except project_errors() as exc:
        if debug:
            raise
        print(f"stereotrack: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename:
        text = f"{exc.strerror or exc}: {exc.filename}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())
