"""``python -m fpik_pin.cli``."""

import sys

from fpik_pin.cli import main

sys.exit(main())
