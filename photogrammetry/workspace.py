"""The on-disk layout of a job's output folder, with atomic, resumable stage artifacts.

Each stage writes one folder ``<output>/<stage>/``. The folder is built under a temporary name and
renamed into place only when complete, together with ``stage.json`` recording the fingerprint (hash of
the stage's input files' contents, config, upstream fingerprints and code). A stage whose ``stage.json`` matches the
current fingerprint is *current* and is skipped; ``force=True`` redoes it. An interrupted write leaves
no partial folder behind (at worst a ``.tmp-*`` folder that the next run removes).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from photogrammetry.atomic import public_mode
from photogrammetry.errors import InputError

STAGE_FILE = "stage.json"
_TMP_PREFIX = ".tmp-"
_DISK_FULL = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT}  # out of space, over the file-size limit, over quota


def fingerprint(files: Mapping[str, Path | Sequence[Path]] | Iterable[Path] = (), settings: Any = None,
                upstream: Iterable[str] = (), code: str = "") -> str:
    """SHA-256 over the input files' contents, a JSON-able ``settings`` value, upstream hashes and a code digest.

    Principle: a stage is current when what it computes from is unchanged, wherever that lies on disk. A file
    enters by its *role* (the key of ``files``: ``video:left``; for a plain list its position) and its
    content, never by its path: moving or copying a project folder keeps every stage current, while giving a
    camera's video to another camera does not. A ``Path`` inside ``settings`` enters by its file name only.
    ``code`` is the digest of the program that builds the stage (``photogrammetry.code_digest``).
    """
    digest = hashlib.sha256()
    items = files.items() if isinstance(files, Mapping) else enumerate(files)
    for role, value in sorted(((str(k), v) for k, v in items), key=lambda kv: kv[0]):
        paths = [value] if isinstance(value, (str, os.PathLike)) else list(value)
        digest.update(f"{role}\0{len(paths)}\0".encode())
        for path in map(Path, paths):
            digest.update(_file_digest(path))
    digest.update(json.dumps(settings, sort_keys=True, default=_settings_default).encode())
    for item in upstream:
        digest.update(item.encode())
    digest.update(code.encode())
    return digest.hexdigest()


def _file_digest(path: Path) -> bytes:
    if not path.is_file():
        return b"<missing>"
    inner = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda h=handle: h.read(1 << 20), b""):
            inner.update(block)
    return inner.digest()


def _settings_default(value: Any) -> str:
    return value.name if isinstance(value, Path) else str(value)


@dataclass(frozen=True)
class StageRecord:
    """What ``stage.json`` says of a finished stage."""

    stage: str
    fingerprint: str
    finished_unix_s: float
    seconds: float
    summary: dict


class Workspace:
    """Owns ``root`` (the project's output folder)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{self.root}: cannot create the output folder ({exc.strerror}); "
                             "choose a writable [project] output") from exc
        if not os.access(self.root, os.W_OK):
            raise InputError(f"{self.root}: output folder is not writable; choose another [project] output")
        self._remove_stale_temporaries()

    def stage_dir(self, stage: str) -> Path:
        return self.root / stage

    def record(self, stage: str) -> StageRecord | None:
        """The finished stage's record, or None when it has not completed."""
        path = self.stage_dir(stage) / STAGE_FILE
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text())
            return StageRecord(**data)
        except (json.JSONDecodeError, TypeError):
            return None

    def is_current(self, stage: str, stage_fingerprint: str) -> bool:
        rec = self.record(stage)
        return rec is not None and rec.fingerprint == stage_fingerprint

    def write_stage(
        self,
        stage: str,
        stage_fingerprint: str,
        build: Callable[[Path], dict | None],
    ) -> StageRecord:
        """Run ``build(tmp_dir)`` to fill a fresh folder, then publish it atomically as ``<root>/<stage>``.

        ``build`` returns a JSON-able summary (or None). If it raises (or the process is interrupted), the
        temporary folder is removed and any previous artifact of the stage stays untouched.
        """
        start = time.perf_counter()
        tmp = None
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f"{_TMP_PREFIX}{stage}-", dir=self.root))
            os.chmod(tmp, public_mode(directory=True))  # mkdtemp's folder is private (700)
            summary = build(tmp) or {}
            rec = StageRecord(stage, stage_fingerprint, time.time(), time.perf_counter() - start, summary)
            (tmp / STAGE_FILE).write_text(json.dumps(rec.__dict__, indent=2, default=str))
            self._publish(tmp, self.stage_dir(stage))
        except BaseException as exc:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(exc, OSError) and exc.errno in _DISK_FULL:
                raise InputError(f"{self.root}: cannot write stage '{stage}' ({exc.strerror}); free disk space (or "
                                 "raise the file-size limit) and rerun: finished stages are kept") from exc
            raise
        return rec

    def _publish(self, tmp: Path, final: Path) -> None:
        old = None
        if final.exists():
            old = final.with_name(f"{_TMP_PREFIX}old-{final.name}-{os.getpid()}")
            os.replace(final, old)
        os.replace(tmp, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _remove_stale_temporaries(self) -> None:
        for path in self.root.glob(f"{_TMP_PREFIX}*"):
            if path.name.startswith(f"{_TMP_PREFIX}old-"):
                final = self.root / path.name[len(f"{_TMP_PREFIX}old-"):].rsplit("-", 1)[0]
                if not final.exists():  # interrupted between the two renames: restore the old artifact
                    os.replace(path, final)
                    continue
            shutil.rmtree(path, ignore_errors=True)
