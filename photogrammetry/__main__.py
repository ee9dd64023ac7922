"""``python -m photogrammetry`` = the ``stereotrack`` command."""

import sys

from photogrammetry.cli import main

sys.exit(main())
