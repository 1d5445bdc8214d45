"""The one error hierarchy of crs-aet.

Every error a user can cause (a malformed scenario, an impossible parameter, a missing
file, a foreign results database) is a :class:`CrsAetError`; the command line prints its
message and exits non-zero without a traceback.
"""

from __future__ import annotations


class CrsAetError(Exception):
    """Base class of every error raised on purpose by crs-aet."""


class ScenarioError(CrsAetError):
    """A scenario file or object is missing, malformed or physically impossible."""


class MethodError(CrsAetError):
    """An unknown method preset or an invalid method parameter."""


class StoreError(CrsAetError):
    """A results database that cannot be opened, is corrupt or belongs to something else."""


class InvariantError(CrsAetError):
    """A checked model invariant was violated (a bug, never a user error)."""


class ExportError(CrsAetError):
    """A run folder, geo-reference or output that an export or an animation cannot use."""
