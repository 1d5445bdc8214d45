"""Scenario events (SPEC §8): UAV failures and target appearances.

Events of step k take effect at the start of step k: a UAV with ``fails_at = k`` takes no
part in step k or later (it and its maps are gone); a target with ``appears_at = k`` is
active from step k on and its intelligence report is issued at step k.
"""

from __future__ import annotations

from dataclasses import dataclass

from crsaet.config import Scenario


@dataclass(frozen=True)
class StepEvents:
    """What happens at the start of one step."""

    failures: tuple[int, ...]
    appearances: tuple[int, ...]


def events_at(scenario: Scenario, step: int) -> StepEvents:
    """The failures and appearances due at ``step``."""
    return StepEvents(
        failures=tuple(i for i, u in enumerate(scenario.uavs) if u.fails_at == step),
        appearances=tuple(j for j, t in enumerate(scenario.targets) if t.appears_at == step),
    )


def last_appearance(scenario: Scenario) -> int:
    """The step at which the last target appears."""
    return max(t.appears_at for t in scenario.targets)
