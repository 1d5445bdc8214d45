"""A run's random streams (SPEC §8): independent generators by ``SeedSequence.spawn``."""

from __future__ import annotations

import operator
from collections.abc import Iterator, Mapping

import numpy as np

STREAMS = ("targets", "sensing", "intel", "comms", "planner")


class Streams(Mapping[str, np.random.Generator]):
    """Independent generators for one run (:data:`STREAMS`), the children of
    ``SeedSequence(seed).spawn(len(STREAMS))``; each is built when first read (the same
    stream either way: a child's state is fixed by the seed and its place), so a run that
    never draws from one (an env's planner stream) does not pay for it."""

    def __init__(self, seed: int) -> None:
        seed = operator.index(seed)  # an integer (numpy's too), as SeedSequence takes it
        if seed < 0:
            raise ValueError(f"a run's seed is a non-negative integer, got {seed}")
        self._seed = seed
        self._made: dict[str, np.random.Generator] = {}

    def __getitem__(self, name: str) -> np.random.Generator:
        g = self._made.get(name)
        if g is None:
            g = self._made[name] = child_stream(self._seed, _PLACE[name])
        return g

    def __iter__(self) -> Iterator[str]:
        return iter(STREAMS)

    def __len__(self) -> int:
        return len(STREAMS)


_PLACE = {name: i for i, name in enumerate(STREAMS)}


def child_stream(seed: int, i: int) -> np.random.Generator:
    """The generator of child ``i`` of ``SeedSequence(seed).spawn``, built alone: the child
    is ``SeedSequence(seed, spawn_key=(i,))`` (what ``spawn`` builds), without the parent
    and its other children; ``default_rng``'s bit generator (PCG64)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(i,))))


def rng_streams(seed: int) -> Streams:
    """Independent generators for one run, derived with ``SeedSequence.spawn``."""
    return Streams(seed)
