"""The tracker zoo (thesis chapter 4): one interface, trackers by name, and their evaluation."""

from tracking.zoo.base import BBox, Tracker, bbox_centre, check_bbox, parse_bbox
from tracking.zoo.registry import ENTRY_POINT_GROUP, TrackerInfo, available_trackers, create_tracker, tracker_names

__all__ = [
    "BBox", "ENTRY_POINT_GROUP", "Tracker", "TrackerInfo", "available_trackers", "bbox_centre", "check_bbox",
    "create_tracker", "parse_bbox", "tracker_names",
]
