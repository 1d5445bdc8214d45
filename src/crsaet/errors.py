"""The one error hierarchy of crs-aet.

Every error a user can cause (a malformed scenario, an impossible parameter, a missing
file, a foreign results database) is a :class:`CrsAetError`; the command line prints its
message as one ``error: ...`` line and exits with status 2, without a traceback.

:class:`InvariantError` is not one of them: a broken invariant is a bug, so the command line
shows its traceback and exits with status 1 (docs/user-guide.md, "Errors and exit status").
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


class CrsAetError(Exception):
    """Base class of every error raised on purpose by crs-aet."""


class ScenarioError(CrsAetError):
    """A scenario file or object is missing, malformed or physically impossible."""


class MethodError(CrsAetError):
    """An unknown method preset or an invalid method parameter."""


class StoreError(CrsAetError):
    """A results database that cannot be opened, is corrupt or belongs to something else."""


class ConfigDeprecationWarning(DeprecationWarning):
    """A configuration key that still works but has a new name (the message names it).

    The command line prints each one as one ``warning: ...`` line on stderr.
    """


class InvariantError(RuntimeError):
    """A checked model invariant was violated (a bug, never a user error).

    Deliberately not a :class:`CrsAetError`: code that handles a user's mistake by catching
    ``CrsAetError`` must never swallow a bug.
    """


class Interrupted(CrsAetError):
    """The user stopped a command (SIGINT or SIGTERM); the message says what was kept."""

    def __init__(self, message: str, signum: int = 2) -> None:
        super().__init__(message)
        self.signum = signum


_signal_seen = 0


def note_signal(signum: int) -> None:
    """Remember the signal that is stopping the command (set by the command line's handler)."""
    global _signal_seen
    _signal_seen = int(signum)


def signal_seen() -> int:
    """The signal that interrupted the command: the one noted, else SIGINT (2)."""
    return _signal_seen or 2


@contextmanager
def unwrapped_interrupts() -> Iterator[None]:
    """Raise a stop that other code wrapped (:func:`caused_by_interrupt`) as the
    ``KeyboardInterrupt`` it is, so that the caller's ``except KeyboardInterrupt`` says
    what was kept."""
    try:
        yield
    except Exception as exc:
        if caused_by_interrupt(exc):
            raise KeyboardInterrupt from exc
        raise


def caused_by_interrupt(exc: BaseException) -> bool:
    """``exc`` stems from a Ctrl-C or SIGTERM (a ``KeyboardInterrupt`` in its chain).

    Code called back from compiled code can receive the signal: numba then raises a
    ``SystemError`` whose cause is the ``KeyboardInterrupt``. Such an error is the user's
    stop, not a failed run or a bug. The chain is the one a traceback shows: the cause,
    else the context unless ``raise ... from None`` suppressed it.
    """
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        if cur.__cause__ is not None:
            cur = cur.__cause__
        else:
            cur = None if cur.__suppress_context__ else cur.__context__
    return False


class ActionError(CrsAetError, ValueError):
    """An environment action outside the env's action space (a wrong shape, an unknown
    agent, a value that is not finite, a turn index out of range). Also a ``ValueError``,
    as the spaces' own checks are; the episode is left as it was, so it can go on."""


class ExportError(CrsAetError):
    """A run folder, geo-reference or output that an export or an animation cannot use."""
