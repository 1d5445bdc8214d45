"""Allocation stage (SPEC §6): which UAV chases which target (track estimate).

Allocators, chosen by :class:`~crsaet.config.AllocatorKind`:

- ``imraa`` (:class:`Imraa`): the improved multi-round auction with utility propagation;
- ``dhba`` (:class:`Dhba`): one-hop distributed Hungarian assignment (baseline);
- ``none`` (:class:`NoAllocation`): nobody is assigned (baseline);
- ``oracle`` (:class:`Oracle`): IMRAA on ground-truth tracks (a reference bound; the
  engine passes tracks built by :func:`truth_tracks`).

Example:
    >>> from crsaet.config import AllocationConfig, Scenario
    >>> sc = Scenario.model_validate({"uavs": [{"position": [0, 0]}],
    ...                               "targets": [{"position": [0, 0]}]})
    >>> make_allocator(AllocationConfig(kind="dhba"), sc).name
    'dhba'
"""

from __future__ import annotations

from crsaet.allocation.base import Allocator
from crsaet.allocation.conflicts import Conflicts, conflict_terms, count_conflicts
from crsaet.allocation.dhba import Dhba
from crsaet.allocation.imraa import Imraa
from crsaet.allocation.none import NoAllocation
from crsaet.allocation.oracle import Oracle, truth_tracks
from crsaet.belief.assignment import Assignment
from crsaet.config import AllocationConfig, AllocatorKind, Scenario
from crsaet.errors import MethodError

__all__ = [
    "Allocator",
    "Assignment",
    "Conflicts",
    "Dhba",
    "Imraa",
    "NoAllocation",
    "Oracle",
    "conflict_terms",
    "count_conflicts",
    "make_allocator",
    "truth_tracks",
]


def make_allocator(config: AllocationConfig, scenario: Scenario) -> Allocator:
    """The allocator named by ``config.kind``, built for ``scenario``."""
    kind = AllocatorKind(config.kind)
    if kind is AllocatorKind.IMRAA:
        return Imraa(config, scenario)
    if kind is AllocatorKind.DHBA:
        return Dhba(config, scenario)
    if kind is AllocatorKind.ORACLE:
        return Oracle(config, scenario)
    if kind is AllocatorKind.NONE:
        return NoAllocation(config, scenario)
    raise MethodError(
        f"unknown allocator {config.kind!r}; choose one of "
        f"{', '.join(k.value for k in AllocatorKind)}"
    )
