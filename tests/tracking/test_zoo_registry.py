"""Registry: names, errors that list the available trackers, and plug-ins through the entry-point group."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest

from tests.tracking._zoo_helpers import scene
from tracking.errors import InputError
from tracking.zoo import ENTRY_POINT_GROUP, available_trackers, create_tracker, tracker_names
from tracking.zoo.registry import normalize_name, tracker_kind


def test_builtin_names_and_kinds():
    names = tracker_names()
    assert {"simple_background", "hsv", "pattern"} <= set(names)
    assert tracker_kind("Simple-Background") == "detection"
    assert normalize_name(" Median Flow ") == "median_flow"
    info = {i.name: i for i in available_trackers()}
    assert set(info) >= {"boosting", "mil", "kcf", "csrt", "tld", "medianflow", "mosse", "dlib"}
    for name in ("boosting", "mil", "kcf", "csrt", "tld", "medianflow", "mosse"):
        assert info[name].kind == "sequence"
        assert info[name].available == (name in names)
        assert info[name].available or info[name].reason


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(InputError, match=r"unknown tracker 'nope'; available: .*hsv.*pattern"):
        create_tracker("nope")
    with pytest.raises(InputError, match="bad options"):
        create_tracker("pattern", no_such_option=1)


def _write_plugin(root, dist: str, entry_lines: str, module: str, source: str) -> None:
    """A minimal installed distribution: <root>/<module>.py and <root>/<dist>-1.0.dist-info."""
    (root / f"{module}.py").write_text(textwrap.dedent(source))
    info = root / f"{dist}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{entry_lines}\n")


PLUGIN = '''
class CentreTracker:
    """Reports the box it was given, shifted by a fixed offset: enough to see it run."""
    kind = "detection"

    def __init__(self, dx=0.0):
        self.dx = dx

    def init(self, image, bbox):
        self.bbox = tuple(float(v) for v in bbox)
        return True

    def update(self, image):
        x, y, w, h = self.bbox
        return True, (x + self.dx, y, w, h)


def not_a_tracker():
    return object()
'''


def test_plugin_tracker_through_an_installed_entry_point(tmp_path, monkeypatch):
    _write_plugin(tmp_path, "acme_trackers",
                  "acme = acme_zoo:CentreTracker\nbroken = acme_zoo_missing:Nothing\nfake = acme_zoo:not_a_tracker",
                  "acme_zoo", PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "acme_zoo", raising=False)

    info = {i.name: i for i in available_trackers()}
    assert info["acme"].available and info["acme"].kind == "detection"
    assert info["acme"].source == "plugin acme_trackers (acme_zoo:CentreTracker)"
    assert not info["broken"].available and "ModuleNotFoundError" in info["broken"].reason
    assert "acme" in tracker_names() and "broken" not in tracker_names()

    frames, boxes, _ = scene(n_frames=2)
    tracker = create_tracker("acme", dx=3.0)
    assert tracker.init(frames[0], tuple(boxes[0]))
    ok, got = tracker.update(frames[1])
    assert ok and np.allclose(got, boxes[0] + (3, 0, 0, 0))
    with pytest.raises(InputError, match="unavailable.*ModuleNotFoundError"):
        create_tracker("broken")
    with pytest.raises(InputError, match="no init"):
        create_tracker("fake")


def test_plugin_cannot_shadow_a_builtin(tmp_path, monkeypatch):
    _write_plugin(tmp_path, "evil", "pattern = evil_zoo:CentreTracker", "evil_zoo", PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    info = {i.name: i for i in available_trackers()}
    assert info["pattern"].source == "stereotrack"
    assert not info["pattern@evil"].available and "already taken" in info["pattern@evil"].reason
