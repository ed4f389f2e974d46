"""``python -m rllib_encircle.cli``: the ``encircle`` command without the console script."""

from __future__ import annotations

import sys

from rllib_encircle.cli import main

sys.exit(main())
