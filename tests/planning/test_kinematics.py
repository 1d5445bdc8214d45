"""Kinematics are built once per step model and equal a fresh build."""

from __future__ import annotations

import numpy as np

from crsaet.geometry.loiter import Loiter
from crsaet.planning.motion import PlanningMotion
from crsaet.planning.safety import Kinematics, default_step_model, model_views
from crsaet.scenarios import resolve


def test_a_step_model_shares_its_views_and_they_equal_a_fresh_build() -> None:
    sc = resolve("scenario1")
    a, b = Kinematics.build(sc, 16), Kinematics.build(sc, 8)
    assert a.model is b.model  # the world's shared step model
    assert a.motion is b.motion and a.loiter is b.loiter
    assert a.guard is not b.guard and a.guard.samples == 16 and b.guard.samples == 8
    fresh_motion, fresh_loiter = PlanningMotion(a.model), Loiter.from_model(a.model)
    cmds = np.linspace(-a.max_turn, a.max_turn, 101)
    for got, want in zip(a.motion.local(cmds), fresh_motion.local(cmds), strict=True):
        assert np.array_equal(got, want)
    assert np.array_equal(a.loiter.centers, fresh_loiter.centers)
    assert np.array_equal(a.loiter.commands, fresh_loiter.commands)
    assert a.loiter.radius == fresh_loiter.radius
    # another model (other kinematics) gets its own views
    other = resolve("scenario1").model_copy(deep=True)
    other_model = default_step_model(other.model_copy(update={"step_seconds": 2.0}))
    assert other_model is not a.model
    motion, loiter = model_views(other_model)
    assert motion is not a.motion and loiter.radius != a.loiter.radius
