"""empc: exact explicit model predictive control, fast lookup, and learning it.

The data flow is ``LinearMPC → MPQP → solve_explicit → Partition → lookup``; see the README.
"""

from . import examples, plotting, simulate
from .exceptions import (
                         ArgumentError,
                         CodegenError,
                         ConvergenceError,
                         DimensionError,
                         DivergenceError,
                         EmpcError,
                         FileFormatError,
                         InfeasibleError,
                         InvalidValueError,
                         RegionLimitError,
                         SamplingError,
                         SolverError,
                         UnboundedError,
)
from .codegen import CCodeReport
from .explicit import solve_explicit
from .invariant import (
                         max_control_invariant_set,
                         max_positive_invariant_set,
                         n_step_feasible_set,
                         pre_set,
)
from .mpc import LQR, LinearMPC
from .mpqp import MPQP, ConstraintLabel, LabelKind, QPSolution
from .online import OnlineSolutions, solve_online_batch
from .partition import EnumerationStatus, FacetKind, FacetSource, Partition, PartitionKind, Region
from .polytope import Polytope
from .sampling import (
                         grid,
                         hit_and_run,
                         paper_hit_and_run,
                         uniform_rejection,
)
from .verification import VerificationReport

__all__ = [
    "uniform_rejection",
    "paper_hit_and_run",
    "hit_and_run",
    "grid",
    "RegionLimitError",
    "SamplingError",
    "pre_set",
    "n_step_feasible_set",
    "max_positive_invariant_set",
    "max_control_invariant_set",
    "ArgumentError",
    "CCodeReport",
    "CodegenError",
    "ConstraintLabel",
    "ConvergenceError",
    "DimensionError",
    "DivergenceError",
    "EmpcError",
    "EnumerationStatus",
    "FacetKind",
    "FacetSource",
    "FileFormatError",
    "InfeasibleError",
    "InvalidValueError",
    "LabelKind",
    "LinearMPC",
    "LQR",
    "MPQP",
    "OnlineSolutions",
    "Partition",
    "PartitionKind",
    "Polytope",
    "QPSolution",
    "Region",
    "SolverError",
    "UnboundedError",
    "VerificationReport",
    "examples",
    "plotting",
    "simulate",
    "solve_explicit",
    "solve_online_batch",
]

__version__ = "0.1.0"
