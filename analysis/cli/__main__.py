"""``python -m analysis.cli``: the ``swarmpath`` command."""

import sys

from . import main

sys.exit(main())
