"""numpy's own float64 loops, called from compiled code, give the ufuncs' values bit for bit.

The loops are read from numpy's ufunc objects (crsaet/geometry/ufunc_loops.py); every
kernel that calls them is compared with its numpy form in its own tests (fusion in
tests/sim/test_kernels.py, the step model in tests/geometry/test_step_kernel.py, the
observations in tests/env/test_env_api.py, target motion in tests/world/test_targets.py).
Here: the loops themselves, the check that guards them, and the engine's numpy forms when
the loops are not at hand.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crsaet.geometry import compiled
from crsaet.geometry import ufunc_loops as ul

# The project's pinned numpy has every loop; a numpy without them is the fallback below.
TABLE = ul.loop_table()


def bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Every value and sign bit equal, NaN as NaN."""
    nan = np.isnan(a)
    return bool(
        np.array_equal(nan, np.isnan(b))
        and np.array_equal(a[~nan], b[~nan])
        and np.array_equal(np.signbit(a), np.signbit(b))
    )


def test_the_table_has_every_function_of_this_numpy() -> None:
    assert TABLE is not None
    assert TABLE.shape == (len(ul.FUNCTIONS), 2)
    assert (TABLE[:, 0] != 0).all()
    # one (loop, data) pair per function: numpy's generic loops are shared, told apart by data
    assert len({(int(f), int(d)) for f, d in TABLE}) == len(ul.FUNCTIONS)


@pytest.mark.parametrize("name", ul.FUNCTIONS)
def test_each_loop_gives_the_ufunc_values(name: str) -> None:
    """Random values over a wide range, strided inputs (as numpy passes a column of a pose
    array), in place, and a second operand repeated (as numpy passes a scalar)."""
    assert TABLE is not None
    uf = getattr(np, name)
    row = ul.FUNCTIONS.index(name)
    fn, data = int(TABLE[row, 0]), int(TABLE[row, 1])
    rng = np.random.default_rng(row)
    x = np.concatenate([rng.uniform(-12.0, 12.0, 3000), rng.uniform(0.0, 1.0, 3000)])
    with np.errstate(all="ignore"):
        if uf.nin == 1:
            out = np.empty(x.size)
            ul.call1(fn, data, x, out)
            assert bits_equal(out, uf(x))
            view = x.reshape(-1, 3)[:, 1]  # stride of three values
            out = np.empty(view.size)
            ul.call1(fn, data, view, out)
            assert bits_equal(out, uf(view))
            inplace = x.copy()
            ul.call1(fn, data, inplace, inplace)
            assert bits_equal(inplace, uf(x))
        else:
            y = rng.permutation(x)
            out = np.empty(x.size)
            ul.call2(fn, data, x, y, out)
            assert bits_equal(out, uf(x, y))
            for c in (2.0 * np.pi, -1.5, 1e-3):
                ul.call2(fn, data, x, np.full(x.size, c), out)
                assert bits_equal(out, uf(x, c))


def test_the_check_refuses_a_loop_of_another_function() -> None:
    assert TABLE is not None
    assert ul.check(TABLE)
    for a, b in [("tanh", "sin"), ("log", "log1p"), ("cos", "sin"), ("arctan2", "hypot")]:
        bad = TABLE.copy()
        bad[ul.FUNCTIONS.index(a)] = TABLE[ul.FUNCTIONS.index(b)]
        assert not ul.check(bad), (a, b)


def test_a_ufunc_without_a_float64_loop_has_none() -> None:
    assert ul.float64_loop(np.bitwise_and) is None  # integer and boolean loops only
    assert ul.float64_loop(np.vectorize(np.tanh)) is None  # type: ignore[arg-type]  # not a ufunc
    assert ul.float64_loop(np.tanh) is not None


def test_loops_gives_the_rows_in_the_order_asked() -> None:
    assert TABLE is not None
    rows = ul.loops(("sin", "log"))
    assert rows is not None
    assert np.array_equal(rows, TABLE[[ul.FUNCTIONS.index("sin"), ul.FUNCTIONS.index("log")]])
    assert not rows.flags.writeable


def test_a_call_without_a_loop_or_with_unequal_lengths_is_refused() -> None:
    assert TABLE is not None
    with pytest.raises(ValueError, match="no loop"):
        ul.call1(0, 0, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="differ in length"):
        ul.call1(int(TABLE[0, 0]), 0, np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="differ in length"):
        ul.call2(int(TABLE[-1, 0]), 0, np.zeros(3), np.zeros(2), np.zeros(3))


def test_without_numpy_loops_the_engine_takes_its_numpy_forms(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A numpy whose loops cannot be read (or fail the check): the kernels that call them
    step aside, and a mission and an env episode give the numpy forms' values."""
    from crsaet.belief import reports
    from crsaet.env import observations, parallel_env
    from crsaet.planning import round_kernels
    from crsaet.scenarios import resolve
    from crsaet.sim import kernels
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method
    from crsaet.world import targets, world

    factories = (
        compiled.step_kernel,
        kernels.bayes_kernel,
        observations.observation_kernel,
        targets.motion_kernel,
        world.flight_kernel,
        round_kernels.paths_kernel,
        round_kernels.zone_kernels,
        reports.bump_kernel,
    )

    def episode() -> list[bytes]:
        env = parallel_env("scenario2", max_steps=12)
        obs, _ = env.reset(seed=3)
        out = [obs[a]["neighbours"].tobytes() for a in sorted(obs)]
        while env.agents:
            obs, *_ = env.step({a: np.full(1, 0.3) for a in env.agents})
            out += [
                obs[a]["neighbours"].tobytes() + obs[a]["belief"].tobytes() for a in sorted(obs)
            ]
        return out

    sc, method = resolve("scenario2"), get_method("crs-aet+")
    with_loops = Mission(sc, method, 1, max_steps=15).run().deterministic_dict()
    episode_with = episode()
    monkeypatch.setattr(ul, "loops", lambda names: None)
    for f in factories:
        f.cache_clear()
    try:
        assert all(f() is None for f in factories)
        without = Mission(sc, method, 1, max_steps=15).run().deterministic_dict()
        reference = Mission(sc, method, 1, max_steps=15, kernels=False).run().deterministic_dict()
        episode_without = episode()
    finally:
        monkeypatch.undo()
        for f in factories:
            f.cache_clear()
    assert without == reference == with_loops
    assert episode_without == episode_with


_LOAD = """
from crsaet.belief.reports import bump_kernel
from crsaet.env.observations import observation_kernel
from crsaet.geometry.compiled import step_kernel
from crsaet.planning.round_kernels import paths_kernel, zone_kernels
from crsaet.sim.kernels import bayes_kernel
from crsaet.world.targets import motion_kernel
from crsaet.world.world import flight_kernel

kernels = (step_kernel, bayes_kernel, observation_kernel, motion_kernel, flight_kernel,
           paths_kernel, zone_kernels, bump_kernel)
assert all(load() is not None for load in kernels), "numpy's loops not found"
"""


def test_a_second_process_loads_the_kernels_from_the_cache(tmp_path: Path) -> None:
    """The kernels that call numpy's loops are cached: in a fresh numba cache the first
    process compiles them (and ``call1``, ``call2`` for the layouts they pass), a second
    loads them all and writes nothing. (A kernel calling a compiled function it held in a
    closure was compiled again in every process: seconds at every env's construction.)"""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}

    def files() -> dict[str, int]:
        return {str(f.relative_to(tmp_path)): f.stat().st_mtime_ns for f in tmp_path.rglob("*")}

    def run() -> None:
        r = subprocess.run([sys.executable, "-c", _LOAD], env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr[-2000:]

    run()
    first = files()
    assert sum(name.endswith(".nbc") for name in first) >= 6
    run()
    assert files() == first
