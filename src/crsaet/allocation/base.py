"""The allocation stage protocol (SPEC §6).

An allocator assigns each active UAV at most one target from the UAVs' track estimates.
The result is an :class:`~crsaet.belief.assignment.Assignment` (a typed result object, never
a bare array), which lives in belief/ because the planners read it too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig, Scenario
from crsaet.registry import Registry


class Allocator(Protocol):
    """Assigns targets (track estimates) to UAVs."""

    name: str

    def allocate(self, knowledge: Knowledge, tracks: Tracks) -> Assignment:
        """Return the assignment for this step; inactive UAVs get -1."""
        ...


AllocatorFactory = Callable[[AllocationConfig, Scenario], Allocator]
"""Builds an allocator from the method's allocation parameters and the (redacted) scenario."""

ALLOCATORS: Registry[AllocatorFactory] = Registry("crsaet.allocators", "allocator")
"""Allocators by name (``allocation.kind``); entry-point group ``crsaet.allocators``."""
