"""empc: exact explicit model predictive control, fast lookup, and learning it.

The data flow is ``LinearMPC → MPQP → solve_explicit → Partition → lookup``; see the README.
"""

from . import examples
from .exceptions import (ConvergenceError, DimensionError, EmpcError, FileFormatError, InfeasibleError,
                         SolverError, UnboundedError)
from .explicit import solve_explicit
from .mpc import LinearMPC
from .mpqp import MPQP, ConstraintLabel, QPSolution
from .partition import EnumerationStatus, FacetSource, Partition, Region
from .polytope import Polytope

__all__ = [
    "ConstraintLabel",
    "ConvergenceError",
    "DimensionError",
    "EmpcError",
    "EnumerationStatus",
    "FacetSource",
    "FileFormatError",
    "InfeasibleError",
    "LinearMPC",
    "MPQP",
    "Partition",
    "Polytope",
    "QPSolution",
    "Region",
    "SolverError",
    "UnboundedError",
    "examples",
    "solve_explicit",
]

__version__ = "0.1.0"
