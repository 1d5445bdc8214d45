"""``python -m crsaet``: the ``crsaet`` command."""

from crsaet.cli import main

if __name__ == "__main__":  # not when a spawned worker process imports this module
    main()
