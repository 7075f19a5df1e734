"""``python -m adaptive_autonomy`` is ``aa``."""

import sys

from .cli import main

sys.exit(main())
