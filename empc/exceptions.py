"""Exceptions raised by :mod:`empc`.

Every exception subclasses :class:`EmpcError` *and* a builtin, so callers may catch either.
Bad arguments fall into three kinds, after the builtins they extend:

* :class:`ArgumentError` (a ``TypeError``): the argument is of the wrong type, or arguments
  that go together are not given together;
* :class:`DimensionError` (a ``ValueError``): an array has the wrong shape or size;
* :class:`InvalidValueError` (a ``ValueError``): the type and shape are right, the value is
  not (NaN or inf, a negative weight, a matrix that is not positive definite, an unknown
  option name, a point outside its set, a quantity that is undefined for these inputs).
"""

__all__ = [
    "EmpcError",
    "ArgumentError",
    "DimensionError",
    "InvalidValueError",
    "InfeasibleError",
    "UnboundedError",
    "SolverError",
    "FileFormatError",
    "ConvergenceError",
    "DivergenceError",
    "SamplingError",
    "RegionLimitError",
    "CodegenError",
]


class EmpcError(Exception):
    """Base class of every error raised by empc."""


class DimensionError(EmpcError, ValueError):
    """An array argument has the wrong shape, number of rows or columns, or length."""


class InvalidValueError(EmpcError, ValueError):
    """An argument of the right type and shape has a value outside its domain.

    NaN or inf entries, a negative or non-finite number where a positive one is needed, a
    weight that is not positive (semi)definite, an unknown option name, a point outside the
    set it must lie in, or inputs for which the requested quantity is undefined.
    """


class ArgumentError(EmpcError, TypeError):
    """An argument has the wrong type (an option that must be a bool, a number, an MPQP, ...).

    Also raised when arguments that only make sense together are not given together.
    """


class InfeasibleError(EmpcError, ValueError):
    """An optimization problem (or set) has no feasible point."""


class UnboundedError(EmpcError, ValueError):
    """A set or problem that must be bounded is not."""


class SolverError(EmpcError, RuntimeError):
    """A numerical backend failed or returned an unusable status."""


class FileFormatError(EmpcError, ValueError):
    """A saved file is corrupted, truncated, of a foreign format or of an unknown version."""


class CodegenError(EmpcError, ValueError):
    """A controller cannot be exported to C as asked (no region, no box bounds to clip to, ...)."""


class ConvergenceError(EmpcError, RuntimeError):
    """An iterative set computation did not converge within its iteration limit.

    Attributes
    ----------
    iterate : object
        The last iterate reached (e.g. a :class:`~empc.Polytope`), for inspection.
    """

    def __init__(self, message, iterate=None):
        super().__init__(message)
        self.iterate = iterate


class DivergenceError(EmpcError, RuntimeError):
    """An iterative computation left the finite numbers (a training loss became NaN or inf).

    Attributes
    ----------
    indices : tuple of int
        Which of the computations run together diverged (e.g. the nets of an ensemble).
    """

    def __init__(self, message, indices=()):
        super().__init__(message)
        self.indices = tuple(indices)


class SamplingError(EmpcError, RuntimeError):
    """A sampler could not produce the requested points (e.g. a vanishing acceptance rate)."""


class RegionLimitError(EmpcError, RuntimeError):
    """An enumeration that cannot stop early found more regions than its ``max_regions``
    (a net's activation regions: a partial set of them would be a wrong answer).

    Attributes
    ----------
    limit : int
        The ``max_regions`` passed.
    """

    def __init__(self, message, limit):
        super().__init__(message)
        self.limit = int(limit)
