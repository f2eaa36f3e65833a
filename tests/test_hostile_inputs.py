"""Hostile inputs (issue 16): each gets a typed error that says what is wrong, or a documented result."""

import numpy as np
import pytest

import empc
from empc.exceptions import ArgumentError, DimensionError, EmpcError, InvalidValueError, SamplingError


# ------------------------------------------------------------------------- the error hierarchy
@pytest.mark.parametrize("exc, builtin", [(ArgumentError, TypeError), (DimensionError, ValueError),
                                          (InvalidValueError, ValueError), (SamplingError, RuntimeError)])
def test_every_error_is_an_empc_error_and_a_builtin(exc, builtin):
    assert issubclass(exc, EmpcError) and issubclass(exc, builtin)


def test_the_three_kinds_of_bad_argument_are_distinct():
    assert not issubclass(InvalidValueError, DimensionError) and not issubclass(DimensionError, InvalidValueError)
    assert empc.InvalidValueError is InvalidValueError


def test_sampling_error_lives_in_exceptions_and_stays_importable_from_sampling():
    from empc.sampling import SamplingError as from_sampling

    assert from_sampling is SamplingError is empc.SamplingError
    assert SamplingError.__module__ == "empc.exceptions"
