"""CLI subcommands, one module each (discovered by ``photogrammetry.cli``)."""
