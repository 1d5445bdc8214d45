"""Range-limited communication (SPEC §2.1, §4): neighbour graph and observation exchange.

UAVs within R_comm are neighbours. Each step a UAV applies its own observations and those of
its one-hop neighbours, each exactly once; nothing else crosses, so a partitioned fleet keeps
diverging maps. Options: multi-hop relay within a connected component, a message loss rate
and a latency in steps.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components

from crsaet.config import CommsConfig, RelayKind
from crsaet.world.sensor import Observation


def neighbour_graph(
    xy: NDArray[np.float64], active: NDArray[np.bool_], radius: float, *, kernel: bool = False
) -> NDArray[np.bool_]:
    """Adjacency ``(n, n)`` of active UAVs within ``radius`` [m] of each other, no loops.

    ``kernel``: by the compiled :func:`crsaet.belief.kernels.graph` (the same graph).
    """
    if kernel:
        out = np.empty((xy.shape[0], xy.shape[0]), dtype=bool)
        graph_kernel()(xy, np.ascontiguousarray(active, dtype=bool), float(radius), out)
        return out
    r = xy[:, None, :] - xy[None, :, :]
    d = np.sqrt(np.add.reduce(r * r, axis=-1))  # np.linalg.norm's computation, less overhead
    adj = (d <= radius) & active[:, None] & active[None, :]
    np.fill_diagonal(adj, False)
    return np.asarray(adj)


@functools.cache
def graph_kernel() -> Callable[..., Any]:
    """:func:`crsaet.belief.kernels.graph`, loaded (or compiled) on first use for the
    layouts the engine passes: the ``(x, y)`` view of the poses, or a contiguous array."""
    from crsaet.belief.kernels import graph

    # two rows: a view of one row is contiguous to numba, and would leave the view's
    # layout to be compiled in a mission's step
    flags, out = np.zeros(2, dtype=bool), np.zeros((2, 2), dtype=bool)
    for xy in (np.zeros((2, 3))[:, :2], np.zeros((2, 2))):
        graph(xy, flags, 0.0, out)
    return graph


def delivery_matrix(
    neighbours: NDArray[np.bool_],
    active: NDArray[np.bool_],
    config: CommsConfig,
    rng: np.random.Generator,
) -> NDArray[np.bool_]:
    """``R[i, s]``: UAV i receives UAV s's observations of this step (diagonal = own)."""
    n = neighbours.shape[0]
    if config.relay is RelayKind.MULTI_HOP:
        _, label = connected_components(csr_array(neighbours), directed=False)
        reach = (label[:, None] == label[None, :]) & active[:, None] & active[None, :]
    else:
        reach = neighbours.copy()
    np.fill_diagonal(reach, False)
    if config.loss_rate > 0.0:
        reach &= rng.random((n, n)) >= config.loss_rate
    reach = reach | np.diag(active)
    return np.asarray(reach)


class Exchange:
    """Delivers observations between UAVs with optional latency.

    A message sent at step k over a link that exists at step k is applied at step
    k + latency by its receiver, if the receiver is still active then.
    """

    def __init__(self, n_uavs: int, config: CommsConfig) -> None:
        self.n_uavs = n_uavs
        self.config = config
        self._pending: deque[tuple[int, int, Observation]] = deque()

    def deliver(
        self,
        observations: list[Observation],
        neighbours: NDArray[np.bool_],
        active: NDArray[np.bool_],
        step: int,
        rng: np.random.Generator,
    ) -> list[list[Observation]]:
        """Per UAV, the observations it applies at ``step``."""
        reach = delivery_matrix(neighbours, active, self.config, rng)
        return self.route(observations, reach, active, step)

    def route(
        self,
        observations: list[Observation],
        reach: NDArray[np.bool_],
        active: NDArray[np.bool_],
        step: int,
    ) -> list[list[Observation]]:
        """:meth:`deliver` over the step's delivery matrix ``reach``
        (:func:`delivery_matrix`): each UAV's own observation, then its neighbours' in
        observation order (those sent ``latency`` steps ago after them)."""
        received: list[list[Observation]] = [[] for _ in range(self.n_uavs)]
        latency = self.config.latency
        senders = [o.uav for o in observations]
        # (observation, receiver) pairs in observation order, receivers ascending
        pairs = np.nonzero(reach[:, senders].T)
        for k, i in zip(pairs[0].tolist(), pairs[1].tolist(), strict=True):
            obs = observations[k]
            if i == obs.uav or latency == 0:
                received[i].append(obs)
            else:
                self._pending.append((step + latency, i, obs))
        while self._pending and self._pending[0][0] <= step:
            _, r, late = self._pending.popleft()
            if active[r]:
                received[r].append(late)
        return received
