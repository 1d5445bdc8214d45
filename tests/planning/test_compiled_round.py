"""The separation round's compiled decisions on single commands (planning/compiled_round.py).

The rules of ``SeparationRound.decide`` on one candidate without a fallback, case by case on
hand-made inputs: a circle passes when the step's zone clearance, the circle's and the plan
margin are all >= 0; the passing circle with the larger margin is committed (ties: left);
a plan that cannot reach a neighbour passes only as the held circle's own loiter command.
The random fleets of test_separation.py check the same decisions against numpy's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crsaet.planning.round_kernels import round_kernel

NAN = math.nan
LOITER = np.array([0.3, -0.3])  # the loiter commands (left, right)


def decide(
    clear: float,
    circles: tuple[float, float],
    *,
    command: float = 0.1,
    held: int = 0,
    reached: bool = True,
) -> tuple[int, int, bool]:
    """Row 0 (UAV 0, no UAV in conflict range; UAV 1 within notify range) decided alone:
    (returned row, committed direction, plan written)."""
    uavs, skip = np.array([0]), np.zeros(1, dtype=bool)
    near = np.zeros((2, 2), dtype=bool)
    notify = np.array([[False, True], [True, False]])
    delivered = np.full((2, 2), reached)
    direction = np.array([held, 0])
    path = np.ones((1, 3, 3))[:, :, :2]
    centres = np.stack([np.full((1, 2), 10.0), np.full((1, 2), 20.0)])
    step, centre = np.zeros((2, 3, 2)), np.zeros((2, 2))
    row = round_kernel()(
        0, uavs, skip, np.array([clear]), np.array(circles, dtype=float)[:, None], near, notify,
        delivered, reached, direction, LOITER, np.array([command]), path, centres, step, centre,
        0.0, 0.0, 0.0,
    )  # fmt: skip
    written = bool(step[0].any())
    if written:
        assert np.array_equal(step[0], path[0])
        assert np.array_equal(centre[0], centres[direction[0], 0])
    return int(row), int(direction[0]), written


@pytest.mark.parametrize(
    ("clear", "circles", "want"),
    [
        (1.0, (1.0, 2.0), (1, 1, True)),  # the larger margin
        (1.0, (2.0, 1.0), (1, 0, True)),
        (1.0, (1.0, 1.0), (1, 0, True)),  # a tie: left
        (0.0, (0.0, 0.0), (1, 0, True)),  # zero passes
        (-1.0, (1.0, 1.0), (0, 0, False)),  # the step fails the zone rule: stop here
        (1.0, (-1.0, 1.0), (1, 1, True)),  # only the right circle passes
        (1.0, (1.0, -1.0), (1, 0, True)),
        (1.0, (-1.0, -1.0), (0, 0, False)),  # neither circle
        (1.0, (NAN, 1.0), (1, 1, True)),  # NaN fails its comparison
        (NAN, (1.0, 1.0), (0, 0, False)),
    ],
)
def test_a_circle_passes_when_both_zone_checks_pass(
    clear: float, circles: tuple[float, float], want: tuple[int, int, bool]
) -> None:
    assert decide(clear, circles) == want


@pytest.mark.parametrize(
    ("command", "held", "want"),
    [
        (0.1, 0, (0, 0, False)),  # a new plan that cannot be delivered: stop here
        (LOITER[1], 1, (1, 1, True)),  # the held circle's own command: it continues
        (LOITER[1] * (1 + 1e-6), 1, (1, 1, True)),  # np.isclose's tolerance
        (LOITER[1] * (1 + 2e-5), 1, (0, 1, False)),  # beyond it (rtol 1e-5)
        (LOITER[0], 1, (0, 1, False)),  # the other circle's command
    ],
)
def test_an_undelivered_plan_passes_only_as_the_held_circles_command(
    command: float, held: int, want: tuple[int, int, bool]
) -> None:
    # the left circle has the larger margin, but only the held one may pass
    assert decide(1.0, (5.0, 1.0), command=command, held=held, reached=False) == want
    assert decide(1.0, (5.0, 1.0), command=command, held=held)[:2] == (1, 0)  # delivered


@pytest.mark.parametrize("first_flies", [True, False])
def test_a_uav_checks_the_plans_committed_before_it_in_the_round(first_flies: bool) -> None:
    # UAV 0 moves next to where UAV 1 flies (50 m from UAV 1's held plan: it passes) and
    # commits; UAV 1's primed plan comes within 5 m of that new plan, so it must fail and
    # the round stop at row 1 with nothing of UAV 1 written. Without UAV 0 in the round,
    # UAV 1 checks against UAV 0's held plan, 1000 m away, and passes.
    uavs, skip = np.array([0, 1]), np.array([not first_flies, False])
    links = np.array([[False, True], [True, False]])
    direction = np.array([0, 0])
    held = np.zeros((2, 3, 3))
    held[1, :, 0] = 1000.0
    step, centre = held[:, :, :2], np.array([[0.0, 0.0], [1000.0, 0.0]])
    primed = np.zeros((2, 3, 3))
    primed[:, :, 0] = 1000.0
    primed[0, :, 1], primed[1, :, 1] = 50.0, 55.0
    path = primed[:, :, :2]
    centres = np.stack([path[:, 0, :], path[:, 0, :]])
    row = round_kernel()(
        0, uavs, skip, np.ones(2), np.ones((2, 2)), links, links, np.ones((2, 2), bool), True,
        direction, LOITER, np.zeros(2), path, centres, step, centre, 10.0, 0.0, 10.0,
    )  # fmt: skip
    if first_flies:
        assert row == 1
        assert np.array_equal(step[0], path[0]) and np.array_equal(centre[0], [1000.0, 50.0])
        assert np.array_equal(step[1], held[1, :, :2])  # UAV 1 keeps its held plan
        assert np.array_equal(centre[1], [1000.0, 0.0])
    else:
        assert row == 2
        assert np.array_equal(step[0], held[0, :, :2])
        assert np.array_equal(step[1], path[1])
