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


def wrapped(inner: BaseException, *, implicit: bool) -> SystemError:
    """A SystemError raised while ``inner`` was handled (implicit: ``__context__``) or from
    it (explicit: ``__cause__``), as a C extension wraps an error of code it called back."""
    try:
        try:
            raise inner
        except BaseException as exc:
            if implicit:
                raise SystemError("returned a result with an exception set")  # noqa: B904
            raise SystemError("returned a result with an exception set") from exc
    except SystemError as outer:
        return outer
    raise AssertionError("unreachable")


def test_an_error_caused_by_a_keyboard_interrupt_is_told_from_a_real_failure() -> None:
    from crsaet.errors import caused_by_interrupt

    assert caused_by_interrupt(KeyboardInterrupt())
    assert caused_by_interrupt(wrapped(KeyboardInterrupt(), implicit=False))
    assert caused_by_interrupt(wrapped(KeyboardInterrupt(), implicit=True))
    twice = wrapped(wrapped(KeyboardInterrupt(), implicit=False), implicit=True)
    assert caused_by_interrupt(twice)
    assert not caused_by_interrupt(wrapped(ValueError("bad"), implicit=False))
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ValueError("a deliberate conversion") from None
    except ValueError as converted:  # the traceback does not show the interrupt: nor here
        assert not caused_by_interrupt(converted)
    assert not caused_by_interrupt(RuntimeError("planner exploded"))
    loop = RuntimeError("a")
    other = RuntimeError("b")
    loop.__context__, other.__context__ = other, loop  # a cycle ends the walk
    assert not caused_by_interrupt(loop)


def test_unwrapped_interrupts_raise_a_wrapped_stop_as_keyboard_interrupt() -> None:
    from crsaet.errors import unwrapped_interrupts

    with pytest.raises(KeyboardInterrupt), unwrapped_interrupts():
        raise wrapped(KeyboardInterrupt(), implicit=False)
    with pytest.raises(ValueError, match="bad"), unwrapped_interrupts():
        raise ValueError("bad")  # any other error is left as it is
