"""``python -m tcement.bench``: the same as ``tcement bench``."""

import sys

from .cli import main

sys.exit(main())
