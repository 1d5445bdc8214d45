"""Shortest Dubins paths (forward-only, bounded curvature), all six words.

A Dubins path joins two poses ``(x, y, heading)`` by three segments, each a left arc
``L``, a right arc ``R`` or a straight ``S``, of turning radius ``R``; the shortest one is
one of the six words LSL, RSR, LSR, RSL, RLR, LRL (Dubins 1957). It is the step motion of
SPEC §2 (paper Eq. 38-39).

The candidate lengths use the normalised formulation of Shkel and Lumelsky (2001): with
``d = |p1 - p0| / R``, ``theta = atan2(p1 - p0)``, ``alpha = heading0 - theta`` and
``beta = heading1 - theta``, each word has a closed form for its three normalised segment
lengths ``(t, p, q)``; for the CCC words only the solution with a middle arc longer than pi
is kept (the other one is never optimal). Everything is vectorised over leading axes.

Sampling is exact: a segment of signed curvature ``k / R`` (``k`` in {-1, 0, 1}) and arc
length ``u`` moves the pose along its chord, of length ``u sinc(k u / 2R)`` and direction
``heading + k u / 2R``, and turns it by ``k u / R``; one branch-free formula covers arcs and
straights, no numerical integration.

Example:
    >>> path = shortest_path((0.0, 0.0, 0.0), (0.0, 160.0, np.pi), radius=80.0)
    >>> round(path.length / np.pi, 9)  # a left half circle
    80.0
    >>> np.round(path.sample([path.length / 2, path.length]), 9).tolist()
    [[80.0, 80.0, 1.570796327], [0.0, 160.0, 3.141592654]]
    >>> shortest_path((0.0, 0.0, 0.0), (400.0, 200.0, 0.0), radius=80.0).word
    'LSR'
    >>> float(shortest_length(np.zeros((1, 3)), np.array([[100.0, 0.0, 0.0]]), 80.0)[0])
    100.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.geometry.angles import mod2pi, wrap

__all__ = [
    "TURNS",
    "WORDS",
    "DubinsPath",
    "DubinsPaths",
    "sample_segments",
    "shortest_length",
    "shortest_path",
    "shortest_paths",
]

WORDS: tuple[str, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
"""The six Dubins words, in the order of :attr:`DubinsPaths.word_index`."""

TURNS: NDArray[np.float64] = np.array(
    [[1, 0, 1], [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [-1, 1, -1], [1, -1, 1]],
    dtype=np.float64,
)
"""``(6, 3)`` turn direction of every segment of every word: +1 left, -1 right, 0 straight."""
TURNS.setflags(write=False)

_TWO_PI = 2.0 * math.pi
_ANGLE_SNAP = 1e-13
"""A normalised arc within this of 2 pi [rad] is a rounding artefact of a zero arc.

An arc is a sum of at most four angles of size <= 2 pi, each within a few ulp (9e-16) of
its value, so a true zero comes out at most ~1e-14 below 2 pi; the two closed forms below
that lose accuracy to cancellation are replaced where their error would approach that
(``_CANCEL_ANGLE``). Snapping a true arc of ``2 pi - x`` (``x < 1e-13``) moves the end of the
path by ``R x`` and drops a loop of ``2 pi R``. (At 1e-10, a goal on the start turned by
1e-10 rad, R = 21 m, got a path of 1.05e-9 m ending 1.05e-9 m off, instead of the loop of
2 pi R it takes.)
"""
_FEASIBLE = 16 * 2.220446049250313e-16
"""Relative miss of tangency still taken as tangent circles [-] (LSR, RSL, and CCC).

The discriminants err by a few ulp of ``dist^2``; circles a relative ``g`` short of (or
beyond) tangency taken as tangent shorten the word by about ``R sqrt(g)``, so this is kept
at rounding level (at 1e-12 an infeasible LSR beat the true optimum by 4e-6 R).
"""
_CANCEL_ANGLE = 2e-14
"""Error [rad] beyond which an angle is recomputed in a cancellation-free form.

It keeps every angle well inside ``_ANGLE_SNAP``. Where the expanded forms are better than
this they are kept, so answers away from tangent or concentric circles do not change in
the last bit.
"""
_POINT_TOL = 1e-13
"""Normalised distance below which two turning circles are taken as one [-].

The distance between centres is computed to ~1e-15; below this the direction between them
is noise, and taking them as one moves the end of the path by at most ``R 1e-13``. (At
1e-10, a goal 1e-12 m ahead turned by -1e-10 rad, R = 6 m, got a path of 1.2e-9 m ending
1.2e-9 m off, instead of the loop of 2 pi R it takes.)
"""


def _arc(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Reduce normalised arc angles [rad] to [0, 2 pi), snapping ``2 pi - eps`` to 0."""
    out = mod2pi(angle)
    return np.where(out > _TWO_PI - _ANGLE_SNAP, 0.0, out)


def _candidates(
    d: NDArray[np.float64], alpha: NDArray[np.float64], beta: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Normalised segment lengths of the six words.

    In the normalised frame (start at the origin, goal at ``(d, 0)``, radius 1) the left and
    right turning circles of a pose ``(x, y, h)`` are centred at ``(x, y) +- (-sin h, cos h)``.
    Every word is solved from the vector between the centres of its first and last circle,
    computed from its components (not from the expanded law of cosines, whose cancellation
    turns a rounding error of 1e-16 into a straight of 1e-8 at tangency).

    Args:
        d: ``(...)`` distance between the positions divided by the radius [-].
        alpha: ``(...)`` start heading relative to the line joining the positions [rad].
        beta: ``(...)`` goal heading relative to the same line [rad].

    Returns:
        ``(..., 6, 3)`` normalised lengths ``(t, p, q)`` [rad, or metres / R for the
        straight]; ``inf`` in every entry of an infeasible word.
    """
    sa, ca = np.sin(alpha), np.cos(alpha)
    sb, cb = np.sin(beta), np.cos(beta)
    out = np.empty((*d.shape, 6, 3), dtype=np.float64)

    # Same-side circles: LSL / RSR (outer tangent, always feasible), LRL / RLR (third circle).
    for w_csc, w_ccc, sign in ((0, 5, 1.0), (1, 4, -1.0)):
        cx = d + sign * (sa - sb)
        cy = sign * (cb - ca)
        dist = np.hypot(cx, cy)
        th = np.where(dist < _POINT_TOL, alpha, np.arctan2(cy, cx))
        out[..., w_csc, 0] = _arc(sign * (th - alpha))
        out[..., w_csc, 1] = dist
        out[..., w_csc, 2] = _arc(sign * (beta - th))
        # The middle circle touches both: cos of its turn is 1 - dist^2 / 8, dist <= 4.
        # For nearly concentric circles 1 - dist^2 / 8 cancels: arccos errs by 2.2e-16 /
        # dist, and for dist < 3e-8 the argument is 1 and a loop of the middle circle
        # vanishes from t. 2 asin(dist / 4) is the same angle without the cancellation.
        p = np.asarray(_TWO_PI - np.arccos(np.clip(1.0 - 0.125 * dist * dist, -1.0, 1.0)))
        small = np.asarray(dist * _CANCEL_ANGLE < 2.2e-16)
        p[small] = _TWO_PI - 2.0 * np.arcsin(0.25 * np.asarray(dist)[small])
        t = _arc(sign * (th - alpha) + 0.5 * p)
        seg = out[..., w_ccc, :]
        seg[..., 0] = t
        seg[..., 1] = p
        seg[..., 2] = _arc(sign * (beta - alpha) - t + p)
        seg[dist > 4.0 * (1.0 + _FEASIBLE)] = np.inf

    # Opposite-side circles: LSR / RSL (inner tangent, feasible when dist >= 2).
    for w, sign in ((2, 1.0), (3, -1.0)):
        cx = d + sign * (sa + sb)
        cy = -sign * (ca + cb)
        dist2 = cx * cx + cy * cy
        disc = np.asarray(dist2 - 4.0)
        # Near tangency dist2 - 4 cancels: p = sqrt(disc) errs by 4.4e-16 / p, and th by
        # half that. There cy^2 - 4 = (ca + cb - 2)(ca + cb + 2)
        # = -4 (sin^2 a/2 + sin^2 b/2)(cos^2 a/2 + cos^2 b/2) comes from half angles with
        # no cancellation (cx^2 is exact to rounding; a small cx is the true geometry).
        near = np.asarray(disc * _CANCEL_ANGLE**2 < 4.4e-16**2)
        ha, hb = 0.5 * np.asarray(alpha)[near], 0.5 * np.asarray(beta)[near]
        sh = np.sin(ha) ** 2 + np.sin(hb) ** 2
        ch = np.cos(ha) ** 2 + np.cos(hb) ** 2
        disc[near] = np.asarray(cx)[near] ** 2 - 4.0 * sh * ch
        p = np.sqrt(np.maximum(disc, 0.0))
        th = np.arctan2(cy, cx) - np.arctan2(-sign * 2.0, p)
        seg = out[..., w, :]
        seg[..., 0] = _arc(sign * (th - alpha))
        seg[..., 1] = p
        seg[..., 2] = _arc(sign * (th - beta))
        seg[disc < -_FEASIBLE * dist2] = np.inf
    return out


@dataclass(frozen=True)
class DubinsPaths:
    """Many shortest Dubins paths, as arrays (the result of :func:`shortest_paths`).

    Attributes:
        starts: ``(..., 3)`` start poses (x [m], y [m], heading [rad]).
        word_index: ``(...)`` index of each path's word in :data:`WORDS`.
        segments: ``(..., 3)`` segment lengths [m].
        radius: turning radius [m].
    """

    starts: NDArray[np.float64]
    word_index: NDArray[np.intp]
    segments: NDArray[np.float64]
    radius: float

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the batch (the leading axes)."""
        return tuple(self.word_index.shape)

    @property
    def lengths(self) -> NDArray[np.float64]:
        """``(...)`` total path lengths [m]."""
        return np.asarray(self.segments.sum(axis=-1), dtype=np.float64)

    @property
    def words(self) -> NDArray[np.str_]:
        """``(...)`` word of each path, e.g. ``"LSL"``."""
        return np.asarray(WORDS)[self.word_index]

    @property
    def turns(self) -> NDArray[np.float64]:
        """``(..., 3)`` turn direction of each segment: +1 left, -1 right, 0 straight."""
        return np.asarray(TURNS[self.word_index], dtype=np.float64)

    def sample(self, s: ArrayLike) -> NDArray[np.float64]:
        """Exact poses at arc lengths ``s`` [m], one per path (clamped to [0, length]).

        Args:
            s: arc lengths [m], broadcastable to ``self.shape``.

        Returns:
            ``(*self.shape, 3)`` poses (x [m], y [m], heading [rad] in (-pi, pi]).
        """
        return sample_segments(self.starts, self.turns, self.segments, self.radius, s)

    def sample_many(self, n: int, stop: ArrayLike | None = None) -> NDArray[np.float64]:
        """Exact poses at ``n >= 2`` equally spaced arc lengths along every path.

        Args:
            n: samples per path, both ends included.
            stop: arc length [m] of the last sample, broadcastable to ``self.shape``
                (clamped to each length); the full paths by default.

        Returns:
            ``(*self.shape, n, 3)`` poses (x [m], y [m], heading [rad] in (-pi, pi]).
        """
        if n < 2:
            raise ValueError(f"need at least 2 samples, got {n}")
        end = self.lengths if stop is None else np.asarray(stop, dtype=np.float64)
        s = np.asarray(end, dtype=np.float64)[..., None] * np.linspace(0.0, 1.0, n)
        return sample_segments(
            self.starts[..., None, :],
            self.turns[..., None, :],
            self.segments[..., None, :],
            self.radius,
            s,
        )

    def path(self, index: int | tuple[int, ...]) -> DubinsPath:
        """One path of the batch as a :class:`DubinsPath`."""
        start = self.starts[index]
        seg = self.segments[index]
        return DubinsPath(
            start=(float(start[0]), float(start[1]), float(start[2])),
            word=WORDS[int(self.word_index[index])],
            radius=self.radius,
            segments=(float(seg[0]), float(seg[1]), float(seg[2])),
        )


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins path: a start pose, a word and three segment lengths.

    Attributes:
        start: start pose (x [m], y [m], heading [rad]).
        word: one of :data:`WORDS`, e.g. ``"LSL"``.
        radius: turning radius R [m].
        segments: the three segment lengths [m] (arc lengths for the turns).
    """

    start: tuple[float, float, float]
    word: str
    radius: float
    segments: tuple[float, float, float]

    def __post_init__(self) -> None:
        if self.word not in WORDS:
            raise ValueError(f"unknown Dubins word {self.word!r}; allowed: {', '.join(WORDS)}")
        if not self.radius > 0.0:
            raise ValueError(f"turning radius must be positive, got {self.radius} m")
        if len(self.segments) != 3 or not all(x >= 0.0 for x in self.segments):
            raise ValueError(f"need three non-negative segment lengths, got {self.segments}")

    @property
    def length(self) -> float:
        """Total length [m]."""
        return float(sum(self.segments))

    @property
    def turns(self) -> NDArray[np.float64]:
        """``(3,)`` turn direction of each segment: +1 left, -1 right, 0 straight."""
        return np.asarray(TURNS[WORDS.index(self.word)], dtype=np.float64)

    @property
    def goal(self) -> NDArray[np.float64]:
        """``(3,)`` end pose (x [m], y [m], heading [rad] in (-pi, pi])."""
        return self.sample(self.length)

    def sample(self, s: ArrayLike) -> NDArray[np.float64]:
        """Exact poses at arc lengths ``s`` [m], clamped to [0, length].

        Args:
            s: a float or an array of arc lengths [m].

        Returns:
            ``(*np.shape(s), 3)`` poses (x [m], y [m], heading [rad] in (-pi, pi]).

        Example:
            >>> p = DubinsPath((0.0, 0.0, 0.0), "LSL", 1.0, (np.pi / 2, 2.0, 0.0))
            >>> np.round(p.sample([0.0, np.pi / 2, 10.0]), 12).tolist()
            [[0.0, 0.0, 0.0], [1.0, 1.0, 1.570796326795], [1.0, 3.0, 1.570796326795]]
        """
        return sample_segments(
            np.asarray(self.start, dtype=np.float64),
            self.turns,
            np.asarray(self.segments, dtype=np.float64),
            self.radius,
            s,
        )

    def sample_many(self, n: int) -> NDArray[np.float64]:
        """``(n, 3)`` poses at ``n >= 2`` equally spaced arc lengths, both ends included."""
        if n < 2:
            raise ValueError(f"need at least 2 samples, got {n}")
        return self.sample(np.linspace(0.0, self.length, n))

    def sample_every(self, ds: float) -> NDArray[np.float64]:
        """Poses spaced by at most ``ds`` [m] of arc length, both ends included.

        Returns:
            ``(ceil(length / ds) + 1, 3)`` poses.
        """
        if not ds > 0.0:
            raise ValueError(f"sample spacing must be positive, got {ds} m")
        return self.sample_many(max(2, math.ceil(self.length / ds) + 1))


def sample_segments(
    starts: ArrayLike,
    turns: ArrayLike,
    segments: ArrayLike,
    radius: float,
    s: ArrayLike,
    *,
    wrap_heading: bool = True,
) -> NDArray[np.float64]:
    """Exact poses along three-segment paths of constant-curvature pieces.

    Args:
        starts: ``(..., 3)`` start poses (x [m], y [m], heading [rad]).
        turns: ``(..., 3)`` turn direction of each segment (+1 left, -1 right, 0 straight).
        segments: ``(..., 3)`` segment lengths [m].
        radius: turning radius [m].
        s: arc lengths [m] broadcastable with the leading axes, clamped to [0, length].
        wrap_heading: wrap headings to (-pi, pi]; if False, the heading is the start
            heading plus the signed turn accumulated along the path [rad].

    Returns:
        ``(broadcast shape, 3)`` poses (x [m], y [m], heading [rad]).
    """
    q = np.asarray(starts, dtype=np.float64)
    k = np.asarray(turns, dtype=np.float64)
    seg = np.asarray(segments, dtype=np.float64)
    s_arr = np.asarray(s, dtype=np.float64)
    ends = np.cumsum(seg, axis=-1)
    s_arr = np.clip(s_arr, 0.0, ends[..., 2])
    x, y, h = q[..., 0], q[..., 1], q[..., 2]
    offset: NDArray[np.float64] | float = 0.0
    for j in range(3):
        u = np.clip(s_arr - offset, 0.0, seg[..., j])
        turn = k[..., j] * u / radius  # heading change over the piece [rad]
        chord = u * np.sinc(turn / (2.0 * math.pi))  # np.sinc(x) = sin(pi x) / (pi x)
        mid = h + 0.5 * turn
        x = x + chord * np.cos(mid)
        y = y + chord * np.sin(mid)
        h = h + turn
        offset = ends[..., j]
    return np.stack(np.broadcast_arrays(x, y, wrap(h) if wrap_heading else h), axis=-1)


def shortest_paths(q0: ArrayLike, q1: ArrayLike, radius: float) -> DubinsPaths:
    """Shortest Dubins paths between pose arrays, vectorised.

    Args:
        q0: ``(..., 3)`` start poses (x [m], y [m], heading [rad]).
        q1: ``(..., 3)`` goal poses, broadcastable with ``q0``.
        radius: minimum turning radius R [m].

    Returns:
        The paths, with the batch shape of ``q0`` and ``q1`` broadcast. Ties between words
        go to the first one in :data:`WORDS`; a goal equal to the start gives length 0.
    """
    if not radius > 0.0:
        raise ValueError(f"turning radius must be positive, got {radius} m")
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    if a.shape[-1:] != (3,) or b.shape[-1:] != (3,):
        raise ValueError(f"poses need a last axis of 3, got {a.shape} and {b.shape}")
    a, b = np.broadcast_arrays(a, b)
    dx = b[..., 0] - a[..., 0]
    dy = b[..., 1] - a[..., 1]
    theta = np.arctan2(dy, dx)
    d = np.hypot(dx, dy) / radius
    alpha = mod2pi(a[..., 2] - theta)
    beta = mod2pi(b[..., 2] - theta)
    cand = _candidates(d, alpha, beta)
    best = np.argmin(cand.sum(axis=-1), axis=-1)
    seg = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :] * radius
    return DubinsPaths(starts=np.array(a), word_index=best, segments=seg, radius=float(radius))


def shortest_path(q0: Sequence[float] | ArrayLike, q1: ArrayLike, radius: float) -> DubinsPath:
    """Shortest Dubins path from pose ``q0`` to pose ``q1``.

    Args:
        q0: start pose (x [m], y [m], heading [rad]).
        q1: goal pose (x [m], y [m], heading [rad]).
        radius: minimum turning radius R [m].
    """
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    if a.shape != (3,) or b.shape != (3,):
        raise ValueError(f"shortest_path takes two single poses, got {a.shape} and {b.shape}")
    return shortest_paths(a, b, radius).path(())


def shortest_length(q0: ArrayLike, q1: ArrayLike, radius: float) -> NDArray[np.float64]:
    """Lengths [m] of the shortest Dubins paths, vectorised.

    Args:
        q0: ``(n, 3)`` start poses (any leading shape works).
        q1: ``(n, 3)`` goal poses, broadcastable with ``q0``.
        radius: minimum turning radius R [m].

    Returns:
        ``(n,)`` lengths [m].
    """
    return shortest_paths(q0, q1, radius).lengths
