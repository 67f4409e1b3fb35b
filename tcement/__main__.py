"""``python -m tcement``: the ``tcement`` command line."""

import sys

from .cli import main

sys.exit(main())
