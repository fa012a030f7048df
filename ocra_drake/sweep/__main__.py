"""``python -m ocra_drake.sweep``: see :mod:`ocra_drake.sweep.cli`."""

import sys

from ocra_drake.sweep.cli import main

if __name__ == "__main__":
    sys.exit(main())
