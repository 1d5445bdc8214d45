"""The step model's compiled table look-up gives numpy's values bit for bit.

``StepModel.paths(..., kernel=True)`` and ``advance(..., kernel=True)`` against the numpy
form of the same model, on random and edge commands and poses, for a model without table
breakpoints (the paper's fleet) and one with two. The kernels' users are compared with
their numpy forms too: ``SeparationGuard(kernels=False)`` in tests/planning/test_separation.py
and ``Mission(kernels=False)`` in tests/sim/test_engine.py.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from crsaet.geometry.step import StepModel


@functools.cache
def model(kind: str) -> StepModel:
    if kind == "paper":  # d = 125 m, R_min = 80 m, dpsi_max = pi/4: no breakpoint
        return StepModel(125.0, 80.0, np.pi / 4)
    m = StepModel(125.0, 45.0, np.pi)  # two changes of word on (0, pi]
    assert m._break_hi.size == 2
    return m


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Shape, dtype and every bit (NaN as NaN: its payload is not a result)."""
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    nan = np.isnan(a)
    return bool((nan == np.isnan(b)).all() and a[~nan].tobytes() == b[~nan].tobytes())


def commands(m: StepModel, rng: np.random.Generator, k: int) -> np.ndarray:
    """Uniform commands beyond the bounds, then every edge: the bounds, zeros of both signs,
    infinities, the table's nodes (both signs) and its breakpoints."""
    edges = [0.0, -0.0, m.max_turn, -m.max_turn, 2.0 * m.max_turn, np.inf, -np.inf]
    nodes = m.nodes
    return np.concatenate(
        [
            rng.uniform(-1.2 * m.max_turn, 1.2 * m.max_turn, k),
            edges,
            nodes,
            -nodes,
            m._break_hi,
            m._break_lo,
            -m._break_hi,
        ]
    )


def poses(rng: np.random.Generator, k: int) -> np.ndarray:
    q = np.column_stack(
        [rng.uniform(-5e4, 5e4, k), rng.uniform(-5e4, 5e4, k), rng.uniform(-7.0, 7.0, k)]
    )
    edge = np.array([np.pi, -np.pi, 0.0, -0.0])
    q[: min(k, 4), 2] = edge[: min(k, 4)]
    return q


@pytest.mark.parametrize("kind", ["paper", "breakpoints"])
@pytest.mark.parametrize("n", [1, 4, 16])
def test_paths_are_numpys_bit_for_bit(kind: str, n: int) -> None:
    m = model(kind)
    rng = np.random.default_rng(7 + n)
    a = commands(m, rng, 20_000)
    q = poses(rng, a.size)
    assert same(m.paths(q, a, n, kernel=True), m.paths(q, a, n))


@pytest.mark.parametrize("kind", ["paper", "breakpoints"])
def test_advance_is_numpys_bit_for_bit(kind: str) -> None:
    m = model(kind)
    rng = np.random.default_rng(3)
    a = commands(m, rng, 20_000)
    q = poses(rng, a.size)
    assert same(m.advance(q, a, kernel=True), m.advance(q, a))


def test_broadcast_shapes_scalars_and_a_nan_pose() -> None:
    m = model("paper")
    rng = np.random.default_rng(5)
    one = np.array([10.0, -20.0, 1.0])
    many = rng.uniform(-1.0, 1.0, 7)
    grid = rng.uniform(-1.0, 1.0, (2, 3))
    nan_pose = poses(rng, 3)
    nan_pose[1] = [np.nan, 0.0, np.nan]
    cases: list[tuple[np.ndarray, np.ndarray | float]] = [
        (one, many),  # one pose, many commands
        (poses(rng, 6).reshape(2, 3, 3), grid),  # leading axes
        (poses(rng, 2)[:, None, :], grid[:, :1].T),  # broadcast both ways
        (nan_pose, np.array([0.1, 0.2, 0.3])),
        (one, 0.3),  # scalars
    ]
    for q, a in cases:
        for n in (1, 16):
            assert same(m.paths(q, a, n, kernel=True), m.paths(q, a, n)), (q, a, n)
        assert same(m.advance(q, a, kernel=True), m.advance(q, a)), (q, a)


def test_the_zone_guard_checks_the_same_steps_and_circles_with_the_kernels() -> None:
    from crsaet.planning.safety import Kinematics, ZoneGuard
    from crsaet.scenarios import resolve

    sc = resolve("scenario1")  # three no-fly zones
    kin = Kinematics.build(sc, 16)
    fast = ZoneGuard(sc, kin.model, kin.loiter, 16)
    ref = ZoneGuard(sc, kin.model, kin.loiter, 16, kernels=False)
    assert fast.kernels and fast.active
    rng = np.random.default_rng(11)
    centre = fast.centers[rng.integers(fast.centers.shape[0], size=4000)]
    q = np.column_stack(
        [centre + rng.normal(0.0, 600.0, centre.shape), rng.uniform(-np.pi, np.pi, 4000)]
    )
    a = rng.uniform(-kin.max_turn, kin.max_turn, 4000)
    got, want = fast.step_clearance(q, a), ref.step_clearance(q, a)
    assert (got[0] < 0.0).any() and (got[0] >= 0.0).any()  # steps that enter and clear
    for x, y in zip(got, want, strict=True):
        assert same(x, y)
    # the circles from the end poses (a strided view) and from the start poses, and the
    # UAVs near enough to need the check: the compiled checks give numpy's values
    end = got[1]
    assert not end.flags.c_contiguous
    for p in (end, q):
        circles = fast.circle_clearance(p)
        assert (circles < 0.0).any() and (circles >= 0.0).any()
        assert same(circles, ref.circle_clearance(p))
        near = fast.near(p)
        assert near.any() and not near.all() and same(near, ref.near(p))


def test_the_kernels_run_and_leave_a_nan_command_to_numpy() -> None:
    """``table_poses`` itself: the kernels' poses for finite commands (read-only inputs
    included), None at a NaN command, where numpy's rules apply (it refuses it)."""
    from crsaet.geometry.compiled import table_poses

    m = model("breakpoints")
    node, slope = m._path_table(16)
    rng = np.random.default_rng(2)
    a = commands(m, rng, 500)
    q = poses(rng, a.size)
    q.setflags(write=False)
    got = table_poses(q, a, node, slope, m._pieces)
    assert got is not None and same(got, m.paths(q, a, 16))
    a[7] = np.nan
    assert table_poses(q, a, node, slope, m._pieces) is None
    with np.errstate(invalid="ignore"):  # numpy's cast of NaN to an index
        for kernel in (False, True):
            with pytest.raises(IndexError):
                m.paths(q, a, 16, kernel=kernel)
