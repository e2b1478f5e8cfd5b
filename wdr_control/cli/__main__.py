"""``python -m wdr_control.cli``."""

import sys

from .main import main

sys.exit(main())
