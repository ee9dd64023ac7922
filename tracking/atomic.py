"""Atomic text writes for the tracking package (which may not import photogrammetry's twin of this)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def public_mode() -> int:
    """The mode ``open()`` gives a new file (0666 less the umask): what a temporary file (``mkstemp``: 600) is
    set to before it is renamed into place as an output."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` via a temporary file in the same folder and a rename; returns the path."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, public_mode())  # mkstemp's file is private (600)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
