"""``python -m gyrovert.mavlink_bridge.cli``: the ``gyrovert`` command without the console script."""

import sys

from . import main

sys.exit(main())
