"""docs/walkthrough.md replayed: every ``sh`` block run in order in a fresh folder, every ``text`` block's lines
found in what the commands printed (``…`` matches anything within a line)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "walkthrough.md"


def blocks(text: str) -> list[tuple[str, str]]:
    """(kind, body) of the fenced blocks of ``text`` in order (kind ``sh`` or ``text``)."""
    return [(m.group(1), m.group(2)) for m in re.finditer(r"```(sh|text)\n(.*?)```", text, re.S)]


def line_pattern(line: str) -> re.Pattern:
    return re.compile("^" + ".*".join(re.escape(part) for part in line.strip().split("…")))


@pytest.mark.timeout(900)
def test_the_walkthrough_runs_as_written(tmp_path: Path):
    found = blocks(DOC.read_text(encoding="utf-8"))
    assert [k for k, _ in found].count("sh") >= 6 and "init" in found[1][1] and "check" in DOC.read_text()
    prelude = f"set -euo pipefail\nstereotrack() {{ {sys.executable} -m photogrammetry \"$@\"; }}\n"
    printed = ""
    for kind, body in found:
        if kind == "sh":
            result = subprocess.run(["bash", "-c", prelude + body], cwd=tmp_path, capture_output=True, text=True,
                                    env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(REPO), "HOME": str(Path.home()),
                                         "OPENBLAS_NUM_THREADS": "1"}, timeout=900)
            assert result.returncode == 0, (body, result.stderr[-2000:])
            printed = result.stdout
            continue
        lines = [x.strip() for x in printed.splitlines()]
        for want in body.strip().splitlines():
            pattern = line_pattern(want)
            assert any(pattern.search(x) for x in lines), (want, printed)
    assert (tmp_path / "courtyard" / "out" / "report" / "report.html").stat().st_size > 10_000
    assert (REPO / "docs" / "img" / "walkthrough_report.png").read_bytes()[:4] == b"\x89PNG"
