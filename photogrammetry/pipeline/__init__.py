"""The end-to-end pipeline: stages calibrate → track → observe → adjust → georef → report."""

STAGE_NAMES = ("calibrate", "track", "observe", "adjust", "georef", "report")
