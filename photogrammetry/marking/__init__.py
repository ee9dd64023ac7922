"""The marking page: mark control points in each camera in a local browser page, review a run (``stereotrack mark``)."""
