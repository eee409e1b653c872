"""The error kinds: one base, and kinds a caller can catch without catching the others."""

from __future__ import annotations

import pytest

import microflight
import trajgen
from microflight import (
    CompileError,
    FlightTimeout,
    InfeasibleError,
    InvalidInput,
    MicroflightError,
)


def test_the_base_is_no_value_error():
    assert issubclass(MicroflightError, Exception)
    assert not issubclass(MicroflightError, ValueError)


@pytest.mark.parametrize(("kind", "also"), [(InvalidInput, ValueError),
                                            (CompileError, RuntimeError),
                                            (FlightTimeout, TimeoutError)])
def test_each_kind_is_also_its_builtin(kind, also):
    assert issubclass(kind, MicroflightError) and issubclass(kind, also)


@pytest.mark.parametrize("kind", [InfeasibleError, CompileError, FlightTimeout])
def test_an_except_value_error_catches_no_failure_that_is_not_bad_input(kind):
    with pytest.raises(kind):
        try:
            raise kind("x")
        except ValueError:  # pragma: no cover - the point: this must not catch it
            pytest.fail(f"{kind.__name__} was caught as a ValueError")


def test_trajgen_infeasible_is_the_toolkit_kind():
    assert trajgen.InfeasibleError is microflight.InfeasibleError


def test_bad_input_raises_invalid_input():
    with pytest.raises(InvalidInput, match="times"):
        trajgen.min_snap([[0, 0, 0], [1, 0, 0]], [0.0, 0.0])
