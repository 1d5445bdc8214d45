"""Allocation stage (SPEC §6): which UAV chases which target (track estimate).

Allocators, chosen by :class:`~crsaet.config.AllocatorKind`:

- ``imraa`` (:class:`Imraa`): the improved multi-round auction with utility propagation;
- ``dhba`` (:class:`Dhba`): one-hop distributed Hungarian assignment (baseline);
- ``none`` (:class:`NoAllocation`): nobody is assigned (baseline).

The ``oracle`` reference is IMRAA on tracks fed with the truth, a choice of tracks and not
an allocator (:mod:`crsaet.sim.truth`).

Example:
    >>> from crsaet.config import AllocationConfig, Scenario
    >>> sc = Scenario.model_validate({"uavs": [{"position": [0, 0]}],
    ...                               "targets": [{"position": [0, 0]}]})
    >>> make_allocator(AllocationConfig(kind="dhba"), sc).name
    'dhba'
"""

from __future__ import annotations

from crsaet.allocation.base import ALLOCATORS, Allocator, AllocatorFactory
from crsaet.allocation.conflicts import Conflicts, conflict_terms, count_conflicts
from crsaet.allocation.dhba import Dhba
from crsaet.allocation.imraa import Imraa
from crsaet.allocation.none import NoAllocation
from crsaet.belief.assignment import Assignment
from crsaet.config import AllocationConfig, AllocatorKind, Scenario

__all__ = [
    "ALLOCATORS",
    "Allocator",
    "AllocatorFactory",
    "Assignment",
    "Conflicts",
    "Dhba",
    "Imraa",
    "NoAllocation",
    "conflict_terms",
    "count_conflicts",
    "make_allocator",
]


ALLOCATORS.register(AllocatorKind.IMRAA, Imraa)
ALLOCATORS.register(AllocatorKind.DHBA, Dhba)
ALLOCATORS.register(AllocatorKind.NONE, NoAllocation)


def make_allocator(config: AllocationConfig, scenario: Scenario) -> Allocator:
    """The allocator registered under ``config.kind``, built for ``scenario``."""
    return ALLOCATORS.get(config.kind)(config, scenario)
