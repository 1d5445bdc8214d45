"""Where results are written: output folders checked up front, strict JSON.

Every JSON file crs-aet writes is strict JSON (``allow_nan=False``): a non-finite number is
written as ``null`` with a ``<key>_note`` beside it saying what it was, so any JSON reader
can load the file and nobody mistakes the null for a missing key.

Example:
    >>> strict_json({"min_separation_m": float("inf"), "steps": 3})
    {'min_separation_m': None, 'min_separation_m_note': 'not a finite number (inf)', 'steps': 3}
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from crsaet.errors import CrsAetError


def _note(value: float) -> str:
    return f"not a finite number ({value!r})"


def strict_json(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (and noted beside it in dicts)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        out: dict[Any, Any] = {}
        for key, value in obj.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
                out[f"{key}_note"] = _note(value)
            else:
                out[key] = strict_json(value)
        return out
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (non-finite numbers become null with a note)."""
    return json.dumps(strict_json(obj), allow_nan=False, **kwargs)


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented strict JSON."""
    path.write_text(dumps(obj, indent=2) + "\n", encoding="utf-8")


@contextmanager
def replaced(path: Path) -> Iterator[Path]:
    """A file written whole or not at all: the body writes the path yielded (a hidden name
    beside ``path``, with its suffix, so writers that infer the format from it work), which
    then replaces ``path``; if the body raises (a stop included), the partial file goes."""
    part = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        yield part
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all (:func:`replaced`)."""
    with replaced(path) as part:
        part.write_text(text, encoding="utf-8")


def save_figure(fig: Any, path: Path, **kwargs: Any) -> None:
    """Save a matplotlib figure to ``path`` whole or not at all (:func:`replaced`), in the
    format its suffix names (PNG without one); ``kwargs`` go to ``savefig``."""
    path = Path(path)
    with replaced(path) as part:
        fig.savefig(part, format=path.suffix[1:].lower() or "png", **kwargs)


def prepare_out_dir(path: Path, option: str = "--out") -> Path:
    """Create the output folder ``path`` and prove it is writable, before any work is done.

    Raises:
        CrsAetError: ``path`` is a file, lies under a file, or cannot be created or written.
    """
    if path.exists() and not path.is_dir():
        raise CrsAetError(f"{option} {path}: is a file, not a folder; give a folder path")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise CrsAetError(
                    f"{option} {path}: {parent} is a file, so no folder can be made under it; "
                    "give a folder path"
                )
            break
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".crsaet-write-test-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CrsAetError(
            f"{option} {path}: cannot write there ({exc.strerror or exc}); give a writable folder"
        ) from None
    return path


def check_out_file(path: Path, option: str) -> Path:
    """Check that the file ``path`` can be created or replaced (its folder is made)."""
    if path.exists() and path.is_dir():
        raise CrsAetError(f"{option} {path}: is a folder; give a file path")
    prepare_out_dir(path.parent, option=option)
    if path.exists() and not os.access(path, os.W_OK):
        raise CrsAetError(
            f"{option} {path}: the file is not writable (read-only); give a writable path"
        )
    return path
