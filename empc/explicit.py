"""``solve_explicit``: the explicit (piecewise-affine) solution of a strictly convex mpQP.

Two enumerators share this front door:

* ``"combinatorial"`` (the default, :mod:`empc._combinatorial`): the connected-graph search
  over active sets on the least-distance form of the mpQP, with one small feasibility problem
  per candidate and no facet or vertex computed during the search (Arnström & Axehill 2024);
* ``"geometric"`` (:mod:`empc._geometric`): the facet-crossing walk of Tøndel, Johansen &
  Bemporad (2003), kept as an independent cross-check.
"""

import numbers

import numpy as np

from ._validation import as_count, as_positive
from .exceptions import ArgumentError, InvalidValueError
from .mpqp import MPQP

__all__ = ["solve_explicit", "METHODS"]

#: The enumerators ``solve_explicit`` can run, by ``method`` name.
METHODS = ("combinatorial", "geometric")


def _as_time_limit(value):
    # bool is an int subclass: time_limit=True would silently mean one second
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ArgumentError(f"time_limit must be a number of seconds, got {value!r}")
    value = float(value)
    if not value > 0:
        raise InvalidValueError(f"time_limit must be positive, got {value!r}")
    return value


def solve_explicit(mpqp, *, method="combinatorial", region_tol=1e-8, max_regions=100_000,
                   time_limit=np.inf, executor=None, progress=False, exhaustive=False, step=1e-6,
                   active_tol=None):
    r"""Compute the explicit (piecewise-affine) solution of a strictly convex mpQP.

    Parameters
    ----------
    mpqp : MPQP
        With ``H ≻ 0`` and a bounded feasible parameter set (give it a ``domain`` otherwise).
    method : {"combinatorial", "geometric"}
        The enumerator (see the module docstring).  Both return the same full-dimensional
        regions; ``"geometric"`` is kept as an independent cross-check.
    region_tol : float
        A critical region counts as full-dimensional, and is output, when its Chebyshev
        radius exceeds ``region_tol`` times the longest side of the feasible set's bounding
        box.  Thinner sets are still searched through (``"combinatorial"``).
    max_regions : int
        Stop with ``status = REGION_LIMIT`` once this many regions are found; never more are
        returned.
    time_limit : float
        Stop with ``status = TIME_LIMIT`` after this many seconds (checked before every
        candidate active set).  Every region returned is exact either way.
    executor : concurrent.futures.Executor, optional
        Test the search's candidate active sets on this executor's workers, in chunks, e.g. a
        ``ProcessPoolExecutor`` or a Dask ``distributed.Client(...).get_executor()``
        (:mod:`empc._parallel`); the search itself and its limits stay in this process, and
        so does the feasible set but for its LPs.  The result is the serial run's, region for
        region and in the same order, limits and feasible set included.  ``"combinatorial"``
        only.
    progress : bool
        Print a live line (regions, candidates, frontier, rate, elapsed) to stderr.
        ``"combinatorial"`` only.
    exhaustive : bool
        Switch off every pruning rule of the search (face-restricted moves and circuit
        swaps): every subset and superset of every feasible active set is tested.  Slow; for
        checking the pruning.  ``"combinatorial"`` only.
    step : float
        ``"geometric"`` only: distance, relative to the bounding box, of the point placed
        across a facet.
    active_tol : float, optional
        ``"geometric"`` only: slack below which a constraint counts as active when an active
        set is read off an online QP solution; defaults to ``step / 100`` (absolute).

    Returns
    -------
    Partition
        ``status`` is ``COMPLETE`` only when the search was exhausted.  ``stats`` holds the
        counters of the search (candidates, feasibility problems, seconds, ...); for
        ``"combinatorial"``, ``by_daqp`` counts the candidates whose compiled test was not
        certified and that DAQP decided, and ``tasks`` (with an executor) the chunks of
        candidates sent to its workers.

    Raises
    ------
    ArgumentError
        If ``mpqp`` is not an :class:`MPQP`, an option has the wrong type, or an option of
        ``"combinatorial"`` is given with ``"geometric"``.
    InvalidValueError
        If an option has a bad value.
    InfeasibleError
        If the feasible parameter set has an empty interior.
    UnboundedError
        If the feasible parameter set is unbounded.

    Notes
    -----
    Combinatorial: D. Arnström, D. Axehill, "A High-Performant Multi-Parametric Quadratic
    Programming Solver", CDC 2024 (arXiv 2404.05511), on the connected graph of optimal active
    sets of Gupta, Bhartiya & Nataraj, "A novel approach to multiparametric quadratic
    programming", Automatica 47(9), 2011.  Geometric: Tøndel, Johansen & Bemporad, Automatica
    39(3), 2003, with facet covering after Spjøtvold et al., Automatica 42(12), 2006.
    """
    if not isinstance(mpqp, MPQP):
        raise ArgumentError(f"mpqp must be an MPQP, got {type(mpqp).__name__}")
    if method not in METHODS:
        raise InvalidValueError(f"method must be one of {METHODS}, got {method!r}")
    region_tol = as_positive(region_tol, "region_tol")
    max_regions = as_count(max_regions, "max_regions", minimum=1)
    time_limit = _as_time_limit(time_limit)
    for name, flag in (("progress", progress), ("exhaustive", exhaustive)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ArgumentError(f"{name} must be a bool, got {flag!r}")
    step = as_positive(step, "step")
    active_tol = None if active_tol is None else as_positive(active_tol, "active_tol")
    if method == "geometric":
        if executor is not None or progress or exhaustive:
            raise ArgumentError("executor, progress and exhaustive apply to method='combinatorial' only")
        from ._geometric import solve_geometric

        return solve_geometric(mpqp, region_tol=region_tol, step=step, active_tol=active_tol,
                               max_regions=max_regions, time_limit=time_limit)
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ArgumentError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    from ._combinatorial import solve_combinatorial

    return solve_combinatorial(mpqp, region_tol=region_tol, max_regions=max_regions, time_limit=time_limit,
                               executor=executor, progress=bool(progress), exhaustive=bool(exhaustive))
