"""The error hierarchy: user errors apart from bugs."""

from __future__ import annotations

import pytest

from crsaet.checks import TruthWallBreach
from crsaet.errors import CrsAetError, InvariantError, MethodError, ScenarioError


def test_a_broken_invariant_is_not_a_user_error() -> None:
    assert not issubclass(InvariantError, CrsAetError)
    assert not issubclass(TruthWallBreach, CrsAetError)
    with pytest.raises(InvariantError):  # a handler of user errors lets a bug through
        try:
            raise InvariantError("IMRAA assigned a UAV twice")
        except CrsAetError:
            pytest.fail("a user-error handler caught a bug")


def test_user_errors_share_one_base() -> None:
    assert issubclass(MethodError, CrsAetError) and issubclass(ScenarioError, CrsAetError)
