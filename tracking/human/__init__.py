"""The paper's human tracker: saliency-selected GMM background, LK motion confirmation, Kalman + Hungarian.

Public entry points: ``track_video`` and ``HumanTracker`` (``tracking.human.tracker``), the tracks table
``TracksTable`` with ``write_tracks_csv`` / ``read_tracks_csv`` (``tracking.human.tracks_io``).
"""

from tracking.human.tracker import HumanTracker, HumanTrackerSettings, robot_settings, track_video
from tracking.human.tracks_io import TracksTable, read_tracks_csv, write_tracks_csv

__all__ = ["HumanTracker", "HumanTrackerSettings", "TracksTable", "read_tracks_csv", "robot_settings",
           "track_video", "write_tracks_csv"]
