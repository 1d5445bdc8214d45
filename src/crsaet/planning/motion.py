"""Planning motion (SPEC §2): the world's step model, composed over a whole horizon.

:class:`PlanningMotion` looks up all P step outcomes of a swarm of candidate horizons at
once in the step model's uniform table (:meth:`StepModel.uniform_table
<crsaet.world.uav.StepModel.uniform_table>`, through the :class:`StepMotion` protocol) and
composes them step by step with :func:`crsaet.geometry.pose.compose`, the world's own pose
composition; :class:`Loiter` gives the terminal loiter circles of the border cost and the
separation guarantee. The planner holds no kinematics of its own.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.geometry.angles import wrap
from crsaet.geometry.loiter import Loiter, StepMotion
from crsaet.geometry.pose import compose

F64 = NDArray[np.float64]

__all__ = ["Loiter", "PlanningMotion", "StepMotion"]


class PlanningMotion:
    """Whole-horizon rollouts for swarms of candidates, on the world's step model.

    The step outcome ``(dx, dy, dheading)`` in the UAV frame depends on the command only
    (SPEC §2). The look-up interpolates the step model's uniform table linearly in the
    command (index arithmetic, no search), so all P steps of a swarm need one look-up; the
    poses are then composed step by step as the world composes them. It agrees with
    :meth:`StepModel.rollout` to well under a millimetre (tested).

    Args:
        model: the step model the world moves the UAVs with.
    """

    def __init__(self, model: StepMotion) -> None:
        self.model = model
        self.step_distance = float(model.step_distance)
        self.max_turn = float(model.max_turn)
        self._scale = (self.NODES - 1) / (2.0 * self.max_turn)
        # Rows: value and slope of dx, dy, dheading; one gather per look-up.
        self._table = model.uniform_table(self.NODES)

    NODES = 8193
    """Nodes of the step model's uniform table the look-ups use (~2e-5 m from it)."""

    def lookup_constants(self) -> tuple[F64, float, float]:
        """The table, scale and offset :meth:`local` uses: the node of a command ``c`` is
        ``c * scale + offset`` (for compiled look-ups that must round as it does)."""
        return self._table, self._scale, self.max_turn * self._scale

    def local(self, dpsi: F64) -> tuple[F64, F64, F64]:
        """Step outcomes ``(dx [m], dy [m], dheading [rad])`` of commands (clamped)."""
        s = np.multiply(dpsi, self._scale)
        s += self.max_turn * self._scale
        np.maximum(s, 0.0, out=s)  # ufuncs: np.clip's Python wrapper costs more here
        np.minimum(s, self.NODES - 1, out=s)
        i = s.astype(np.intp)
        np.minimum(i, self.NODES - 2, out=i)
        s -= i
        t = self._table.take(i, axis=1)  # (6, ...)
        out = t[3:] * s
        out += t[:3]
        return out[0], out[1], out[2]

    def rollout_steps(self, poses: F64, dpsi: F64) -> tuple[F64, F64, F64]:
        """Horizon states in step-major layout.

        Args:
            poses: ``(N, 3)`` start poses.
            dpsi: ``(P, N)`` commands, step-major.

        Returns:
            ``x, y, psi`` each ``(P + 1, N)``; row 0 is the start, ``psi`` is not wrapped.
        """
        dx, dy, dh = self.local(dpsi)
        p, n = dpsi.shape
        psi = np.empty((p + 1, n))
        x = np.empty((p + 1, n))
        y = np.empty((p + 1, n))
        psi[0] = poses[:, 2]
        x[0] = poses[:, 0]
        y[0] = poses[:, 1]
        for q in range(p):  # P is small: row-wise sums beat cumsum's overhead
            np.add(psi[q], dh[q], out=psi[q + 1])
        c = np.cos(psi[:-1])
        s = np.sin(psi[:-1])
        for q in range(p):
            x[q + 1], y[q + 1] = compose(x[q], y[q], c[q], s[q], dx[q], dy[q])
        return x, y, psi

    def rollout(self, poses: ArrayLike, dpsi_seq: ArrayLike) -> F64:
        """Poses after each step, like :meth:`StepModel.rollout`.

        Args:
            poses: ``(n, 3)`` start poses.
            dpsi_seq: ``(n, K, P)`` commands (K candidates per pose).

        Returns:
            ``(n, K, P, 3)`` poses, heading wrapped to (-pi, pi].
        """
        q = np.asarray(poses, dtype=np.float64)
        seq = np.asarray(dpsi_seq, dtype=np.float64)
        n, k, p = seq.shape
        flat = np.ascontiguousarray(seq.reshape(n * k, p).T)
        x, y, psi = self.rollout_steps(np.repeat(q, k, axis=0), flat)
        out = np.stack([x[1:], y[1:], wrap(psi[1:])], axis=-1)  # (P, N, 3)
        return np.ascontiguousarray(out.transpose(1, 0, 2)).reshape(n, k, p, 3)
