"""Recycled output memory for the prediction of large batches of maps.

Each step a mission's prediction writes ``n_uav x M`` new values, and the maps they replace
are dropped right after. On a 10^6-cell grid that is 0.4 GB of fresh memory per step at 50
UAVs and 1.6 GB at 200; memory that large is mapped from, and returned to, the operating
system on every allocation, and its first write costs more than the arithmetic
(docs/performance.md, "Recycled prediction buffers"). A :class:`BufferPool` keeps the maps a
mission dropped; while it is active (``with pool.active():``) :func:`empty` takes its output
arrays from the pool instead of allocating them. The values are unaffected: every caller of
:func:`empty` writes each element before reading it, as with ``np.empty``.

The pool only keeps arrays nobody else holds (:meth:`BufferPool.reclaim`), so no array a
caller still has, or a view of it, ever changes under it.

Example:
    >>> pool = BufferPool()
    >>> a = np.zeros((2, 3))
    >>> pool.give(a)
    >>> with pool.active():
    ...     b = empty((3, 2))
    >>> bool(np.shares_memory(a, b)), pool.reused
    (True, 1)
    >>> empty((3, 2)).shape  # no pool active: a fresh array
    (3, 2)
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

_ACTIVE: ContextVar[BufferPool | None] = ContextVar("crsaet_buffer_pool", default=None)


class BufferPool:
    """At most one array a mission dropped, handed out again as an output of its size."""

    def __init__(self) -> None:
        self._free: NDArray[np.generic] | None = None
        self.reused = 0
        """How many arrays :meth:`take` handed out again."""

    def give(self, a: NDArray[np.generic]) -> None:
        """Keep ``a`` (replacing any array kept before) for a later :meth:`take`.

        ``a`` must own its memory and be writeable and C-contiguous; the caller guarantees
        that nothing else refers to it (:meth:`reclaim` checks).
        """
        if not _keepable(a):
            raise ValueError(
                "a buffer pool keeps only writeable contiguous arrays that own their memory"
            )
        self._free = a

    def reclaim(self, a: NDArray[np.generic], held: int) -> bool:
        """Keep the memory under ``a`` if the caller's ``held`` references are all it has.

        ``a`` may be a view: the array owning its memory is kept when nothing but ``a``
        refers to it. Returns whether the memory was kept.
        """
        if sys.getrefcount(a) != held + 2:  # + this call's argument + getrefcount's own
            return False
        owner = a
        while isinstance(owner.base, np.ndarray):
            owner = owner.base
            if sys.getrefcount(owner) != 3:  # the view's base, this name, getrefcount's
                return False
        if not _keepable(owner):
            return False
        self.give(owner)
        return True

    def take(self, shape: tuple[int, ...], dtype: DTypeLike) -> NDArray[np.generic] | None:
        """An array of ``shape`` and ``dtype`` on the kept memory (uninitialised), or None.

        A kept array of another size or type is dropped: a mission's batches only shrink
        (failed UAVs leave the batch), so it would not fit later either.
        """
        a, self._free = self._free, None
        if a is None or a.dtype != np.dtype(dtype) or a.size != int(np.prod(shape)):
            return None
        self.reused += 1
        return a.reshape(shape)

    @contextmanager
    def active(self) -> Iterator[BufferPool]:
        """Within the block (and this thread or task), :func:`empty` takes from this pool."""
        token = _ACTIVE.set(self)
        try:
            yield self
        finally:
            _ACTIVE.reset(token)


def _keepable(a: NDArray[np.generic]) -> bool:
    """Whether ``a`` owns its memory and is writeable and C-contiguous."""
    return a.base is None and bool(a.flags.c_contiguous and a.flags.writeable)


def empty(shape: tuple[int, ...], dtype: DTypeLike = np.float64) -> NDArray[Any]:
    """``np.empty(shape, dtype)``, on the active pool's memory when it has an array that fits."""
    pool = _ACTIVE.get()
    got = pool.take(shape, dtype) if pool is not None else None
    return got if got is not None else np.empty(shape, dtype)
