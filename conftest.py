"""pytest's configuration for every run under this folder (the tests and the doctests of
``src/crsaet``): each pytest-xdist worker compiles into its own numba cache.

numba's cache index is not safe for two processes that compile different signatures of one
function at once (both may number their entry 1 and write the same data file), so the
workers of a parallel run (``-n auto``, pyproject's ``addopts``) keep one cache each,
``.numba_cache/gwN``. It is set here, before numba is imported, and the ``crsaet``
subprocesses the tests start inherit it.
"""

from __future__ import annotations

import os
from pathlib import Path

_WORKER = os.environ.get("PYTEST_XDIST_WORKER")
if _WORKER:
    _base = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).parent / ".numba_cache")
    os.environ["NUMBA_CACHE_DIR"] = str(Path(_base) / _WORKER)
