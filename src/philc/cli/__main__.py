"""``python -m philc.cli``: the ``philc`` command."""

import sys

from .main import main

sys.exit(main())
