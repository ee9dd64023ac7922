"""Errors of the tracking package (which imports nothing from photogrammetry or georef)."""


class InputError(ValueError):
    """Bad tracking input (video, bounding box, tracker name): says what was expected and the fix."""
