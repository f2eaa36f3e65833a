"""Exceptions raised by :mod:`empc`.

Every exception subclasses :class:`EmpcError` *and* a builtin, so callers may catch either
(``except ValueError`` keeps working for shape errors).
"""

__all__ = [
    "EmpcError",
    "ArgumentError",
    "DimensionError",
    "InfeasibleError",
    "UnboundedError",
    "SolverError",
    "FileFormatError",
    "ConvergenceError",
    "CodegenError",
]


class EmpcError(Exception):
    """Base class of every error raised by empc."""


class DimensionError(EmpcError, ValueError):
    """An argument has the wrong shape, or contains NaN / inf, or is otherwise malformed."""


class ArgumentError(EmpcError, TypeError):
    """An argument has the wrong type (an option that must be a bool, a number, an MPQP, ...)."""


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
