"""Project errors: the CLI turns these into one stderr line and exit code 2."""


class InputError(ValueError):
    """Bad user input: says what was expected, what came, and (where known) the file and the fix."""


class OptimizationError(RuntimeError):
    """A solver failed (did not converge, singular system); names the offending key where known."""
