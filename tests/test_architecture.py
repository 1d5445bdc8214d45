"""Properties of the source tree that the architecture promises (docs/architecture.md)."""

from __future__ import annotations

from pathlib import Path

import crsaet

SRC = Path(crsaet.__file__).parent


def test_no_library_module_sets_a_matplotlib_backend() -> None:
    offenders = [
        str(p.relative_to(SRC)) for p in SRC.rglob("*.py") if "matplotlib.use(" in p.read_text()
    ]
    assert offenders == []
