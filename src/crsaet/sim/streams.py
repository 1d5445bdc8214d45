"""A run's random streams (SPEC §8): independent generators by ``SeedSequence.spawn``."""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np

STREAMS = ("targets", "sensing", "intel", "comms", "planner")


class Streams(Mapping[str, np.random.Generator]):
    """Independent generators for one run (:data:`STREAMS`), derived with
    ``SeedSequence.spawn``; each is built when first read (the same stream either way: a
    child's state is fixed at the spawn), so a run that never draws from one (an env's
    planner stream) does not pay for it."""

    def __init__(self, seed: int) -> None:
        children = np.random.SeedSequence(seed).spawn(len(STREAMS))
        self._seeds = dict(zip(STREAMS, children, strict=True))
        self._made: dict[str, np.random.Generator] = {}

    def __getitem__(self, name: str) -> np.random.Generator:
        g = self._made.get(name)
        if g is None:
            g = self._made[name] = np.random.default_rng(self._seeds[name])
        return g

    def __iter__(self) -> Iterator[str]:
        return iter(STREAMS)

    def __len__(self) -> int:
        return len(STREAMS)


def rng_streams(seed: int) -> Streams:
    """Independent generators for one run, derived with ``SeedSequence.spawn``."""
    return Streams(seed)
