"""``python -m philc``: the ``philc`` command."""

import sys

from .cli import main

sys.exit(main())
