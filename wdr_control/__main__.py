"""``python -m wdr_control``: the ``wdr-control`` command (:func:`wdr_control.cli.main`)."""

import sys

from .cli.main import main

if __name__ == "__main__":
    sys.exit(main())
