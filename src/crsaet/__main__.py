"""``python -m crsaet``: the ``crsaet`` command."""

from crsaet.cli import main

main()
