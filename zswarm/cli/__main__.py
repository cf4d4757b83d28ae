"""``python -m zswarm.cli``: what the launcher's children run (the same as the ``zswarm`` script)."""

import sys

from zswarm.cli import main

sys.exit(main())
