"""``python -m ocra_drake.sim``: see :mod:`ocra_drake.sim.cli`."""

import sys

from ocra_drake.sim.cli import main

sys.exit(main())
