"""``python -m tcement``: the ``tcement`` command line."""

from .cli import entry

entry()
