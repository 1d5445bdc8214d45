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


def test_no_source_file_is_longer_than_600_lines() -> None:
    long = {
        str(p.relative_to(SRC)): n
        for p in SRC.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 600
    }
    assert long == {}


def test_the_engine_has_no_oracle_branch() -> None:
    engine = (SRC / "sim" / "engine.py").read_text()
    assert "truth_tracks" not in engine and "ORACLE" not in engine
    assert not (SRC / "allocation" / "oracle.py").exists()
