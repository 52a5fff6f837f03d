"""``python -m sb3_magail.cli``: the same as ``sb3-magail``."""

import sys

from sb3_magail.cli import main

sys.exit(main())
