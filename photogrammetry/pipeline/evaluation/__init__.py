"""Scoring of pipeline runs against the truth of rendered scenes (``photogrammetry.scene``), and the OpenCV-only
baseline beside it. Wiring-level code (it reads the track stage's tables, georef's geodesy and the scene
truth), so it lives under ``photogrammetry.pipeline``, where the layering rule allows those imports.

Modules, one job each:
- ``estimates``: the exported trajectory of a run, in the truth ENU frame;
- ``trajectory_score``: per-epoch errors against the true reference point, their statistics, NEES, classes;
- ``coverage``: moments a person is wholly in a view, and the share that got a position;
- ``tracker_score``: the tracks tables against the truth masks (recall, px errors, MOT box sequences);
- ``opencv_baseline``: calibrateCamera / stereoCalibrate / solvePnP / triangulatePoints of true centroids;
- ``member``: all of the above for one run; ``ensemble``: pooling and the markdown table;
  ``figures``: the PNG figure.
"""
