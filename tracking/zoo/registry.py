"""Trackers by name: the built-in zoo, OpenCV's trackers found at run time, and plug-ins.

A third-party tracker needs no change to stereotrack: its distribution declares an entry point in the
group ``stereotrack.trackers`` whose name is the tracker's name and whose object is a class or factory
returning something with ``init(image, bbox) -> bool`` and ``update(image) -> (ok, bbox)``, e.g. in its
``pyproject.toml``::

    [project.entry-points."stereotrack.trackers"]
    my_tracker = "my_package.trackers:MyTracker"

Trackers missing from the installed OpenCV (or dlib) are listed as unavailable with the reason; asking
for one, or for an unknown name, raises InputError listing the available names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points

from tracking.errors import InputError
from tracking.zoo.base import DETECTION, SEQUENCE, Tracker
from tracking.zoo.dlib_tracker import DlibCorrelationTracker, dlib_availability
from tracking.zoo.gmm_human import GMMHumanTracker, gmm_human_availability
from tracking.zoo.hsv import HSVTracker
from tracking.zoo.opencv_trackers import OPENCV_FACTORIES, OpenCVTracker, probe_opencv
from tracking.zoo.pattern import PatternTracker
from tracking.zoo.simple_background import SimpleBackgroundTracker

ENTRY_POINT_GROUP = "stereotrack.trackers"


@dataclass(frozen=True)
class TrackerInfo:
    """One tracker the registry knows: whether it can be created here, and if not, why.

    ``kind`` is "detection", "sequence" or "unknown" (plug-ins that do not say); ``source`` is
    "stereotrack", "cv2", "cv2.legacy", "dlib" or "plugin <distribution> (<module:object>)".
    """

    name: str
    kind: str
    available: bool
    source: str
    reason: str = ""


@dataclass(frozen=True)
class _Entry:
    info: TrackerInfo
    factory: Callable[..., Tracker] | None


def normalize_name(name: str) -> str:
    """Canonical tracker name: lower case, '-' and ' ' as '_'."""
    return str(name).strip().lower().replace("-", "_").replace(" ", "_")


def _builtin_entries() -> dict[str, _Entry]:
    entries = {
        "simple_background": _Entry(TrackerInfo("simple_background", DETECTION, True, "stereotrack"),
                                    SimpleBackgroundTracker),
        "hsv": _Entry(TrackerInfo("hsv", DETECTION, True, "stereotrack"), HSVTracker),
        "pattern": _Entry(TrackerInfo("pattern", DETECTION, True, "stereotrack"), PatternTracker),
    }
    for name in OPENCV_FACTORIES:
        probe = probe_opencv(name)
        ok = probe.module is not None
        entries[name] = _Entry(TrackerInfo(name, SEQUENCE, ok, probe.module or "cv2", probe.reason),
                               _opencv_factory(name) if ok else None)
    reason = dlib_availability()
    entries["dlib"] = _Entry(TrackerInfo("dlib", SEQUENCE, not reason, "dlib", reason),
                             None if reason else DlibCorrelationTracker)
    reason = gmm_human_availability()
    entries["gmm_human"] = _Entry(TrackerInfo("gmm_human", DETECTION, not reason, "stereotrack", reason),
                                  None if reason else GMMHumanTracker)
    return entries


def _opencv_factory(name: str) -> Callable[..., Tracker]:
    def create() -> Tracker:
        return OpenCVTracker(name)

    return create


def _plugin_entries(taken: set[str]) -> dict[str, _Entry]:
    entries: dict[str, _Entry] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        name = normalize_name(ep.name)
        dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
        source = f"plugin {dist} ({ep.value})"
        if name in taken or name in entries:
            entries.setdefault(f"{name}@{dist}", _Entry(
                TrackerInfo(f"{name}@{dist}", "unknown", False, source, f"name {name!r} is already taken"), None))
            continue
        try:
            factory = ep.load()
        except Exception as exc:  # a broken plug-in is reported, never fatal
            entries[name] = _Entry(TrackerInfo(name, "unknown", False, source,
                                               f"loading failed: {type(exc).__name__}: {exc}"), None)
            continue
        if not callable(factory):
            entries[name] = _Entry(TrackerInfo(name, "unknown", False, source, "entry point is not callable"), None)
            continue
        kind = getattr(factory, "kind", "unknown")
        entries[name] = _Entry(TrackerInfo(name, kind if kind in (DETECTION, SEQUENCE) else "unknown", True,
                                           source), factory)
    return entries


def _entries() -> dict[str, _Entry]:
    entries = _builtin_entries()
    entries.update(_plugin_entries(set(entries)))
    return entries


def available_trackers() -> list[TrackerInfo]:
    """Every tracker known here (built-in, OpenCV, dlib, plug-ins), available or not, sorted by name."""
    return [entry.info for _, entry in sorted(_entries().items())]


def tracker_names() -> list[str]:
    """Names of the trackers that can be created here, sorted."""
    return [info.name for info in available_trackers() if info.available]


def create_tracker(name: str, **options: object) -> Tracker:
    """A new tracker by registry name, built with ``options`` (passed to its constructor).

    Raises InputError for an unknown or unavailable name (listing the available ones) and when a
    plug-in returns an object without ``init``/``update``.
    """
    key = normalize_name(name)
    entries = _entries()
    entry = entries.get(key)
    available = ", ".join(n for n, e in sorted(entries.items()) if e.info.available)
    if entry is None:
        raise InputError(f"unknown tracker {name!r}; available: {available}")
    if entry.factory is None:
        raise InputError(f"tracker {name!r} is unavailable here ({entry.info.reason}); available: {available}")
    try:
        tracker = entry.factory(**options)
    except TypeError as exc:
        raise InputError(f"tracker {name!r}: bad options {sorted(options)}: {exc}") from exc
    if not isinstance(tracker, Tracker):
        raise InputError(f"tracker {name!r} from {entry.info.source} has no init(image, bbox)/update(image)")
    return tracker


def tracker_kind(name: str) -> str:
    """"detection", "sequence" or "unknown" for a registry name (InputError when unknown)."""
    key = normalize_name(name)
    entry = _entries().get(key)
    if entry is None:
        raise InputError(f"unknown tracker {name!r}; available: {', '.join(tracker_names())}")
    return entry.info.kind
