"""Every tracker setting reachable from the project's ``[tracking]`` section.

``[tracking]`` names the few settings most users touch (``config.TrackingSection``); every other field of the
tracker's settings (``tracking.human.tracker.HumanTrackerSettings`` and its nested components) can be set by
its own name, with its own unit (the field's suffix: ``_px`` full-resolution pixels, ``_s`` seconds,
``_px_s`` px/s, ...; the meaning is in the tracker dataclass' docstring): top-level fields in ``[tracking]``,
components as sub-tables, e.g.::

    [tracking]
    split_merged = false
    [tracking.tracks]
    confirm_min_age_s = 0.5

The config keeps them as ``(dotted path, value)`` pairs (``TrackingSection.knobs``); here they are checked
against the tracker's dataclasses (the core config does not import the tracker). Each knob has one name: a
field the section already names (``stop_hold_s`` is ``tracks.stop_hold_s``) is set only there. Unknown keys
and wrong types are refused with one line naming the file.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any

from photogrammetry.config import coerce_value
from photogrammetry.errors import InputError
from tracking.human.tracker import HumanTrackerSettings

SECTION_NAMES = {"tracks.stop_hold_s": "stop_hold_s", "tracks.max_coast_s": "max_coast_s",
                 "background.scale": "background_scale"}
"""Tracker fields that ``[tracking]`` names itself: dotted tracker path → the section's key."""


def checked_knobs(pairs: tuple[tuple[str, Any], ...], source: Path) -> tuple[tuple[str, Any], ...]:
    """``pairs`` (dotted path, TOML value) checked against the tracker's settings and converted to their
    types; InputError (one line, naming ``source``) on an unknown key, a group set as a value, a value set as
    a group or a wrong type."""
    out = []
    for path, value in pairs:
        parts = path.split(".")
        cls: Any = HumanTrackerSettings
        for depth, key in enumerate(parts):
            table = "[" + ".".join(["tracking", *parts[:depth]]) + "]"
            if path in SECTION_NAMES:
                raise InputError(f"{source}: {table} {key}: set it as [tracking] {SECTION_NAMES[path]} (one name "
                                 "per setting)")
            fields = {f.name for f in dataclasses.fields(cls)}
            if key not in fields:
                raise InputError(f"{source}: unknown key '{key}' in {table}; expected one of {sorted(fields)} "
                                 "(the tracker's settings, tracking/human)")
            hint = typing.get_type_hints(cls)[key]
            last = depth == len(parts) - 1
            if dataclasses.is_dataclass(hint) and last:
                raise InputError(f"{source}: {table} {key} is a group of settings: write it as the table "
                                 f"[tracking.{'.'.join(parts)}]")
            if not dataclasses.is_dataclass(hint) and not last:
                raise InputError(f"{source}: {table} {key} is one setting, not a table")
            if last:
                out.append((path, coerce_value(value, hint, source, table.strip("[]"), key, source.parent)))
            cls = hint
    return tuple(out)


def apply_knobs(settings: HumanTrackerSettings, pairs: tuple[tuple[str, Any], ...]) -> HumanTrackerSettings:
    """``settings`` with each ``(dotted path, value)`` of ``checked_knobs`` set."""
    for path, value in pairs:
        settings = _set(settings, path.split("."), value)
    return settings


def _set(obj: Any, parts: list[str], value: Any) -> Any:
    if len(parts) == 1:
        return dataclasses.replace(obj, **{parts[0]: value})
    return dataclasses.replace(obj, **{parts[0]: _set(getattr(obj, parts[0]), parts[1:], value)})
