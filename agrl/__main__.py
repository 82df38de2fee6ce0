"""``python -m agrl``: the ``agrl`` command (:func:`agrl.cli.main`) run by a given interpreter,
e.g. an environment's whose scripts are not on ``PATH``."""

import sys

from agrl.cli import main

if __name__ == "__main__":
    sys.exit(main())
