"""The combinatorial search spread over an executor by cutting the parameter set into boxes.

The feasible set's longest side is cut into as many slabs ("boxes") as the executor has
workers, and each box's mpQP (the mpQP with the box's rows added to its domain) is searched
apart, with no shared state, by :func:`empc._combinatorial.search_regions`.  A critical region
of a box's mpQP with active set ``A`` is the region of ``A`` cut by the box, so every region of
the whole problem is found in a box it meets, as one piece or as several:

* a region found whole (no cut among its facets) is the whole problem's region, kept as found;
* a region cut by a box's rows is solved again on the whole problem from the candidate that
  found it (:func:`empc._candidates.evaluate`), so that it is exact, once.

A piece of a region holds a ball at least half as wide as the region's (a cut leaves one side
of the ball at least half of it), so the boxes are searched with half the thinness bound, and
every region whose radius is near the bound is decided again on the whole problem too: the
result has exactly the regions of the serial search, ordered by active set.

On coupled_masses N=10 the two halves held 8,788 and 8,178 pieces of the 14,623 regions
(``benchmarks/RESULTS.md``, session 10): the cut duplicates 16 % of the regions, and the
halves cost about the same.
"""

import sys
import time
from dataclasses import replace

import numpy as np

from ._candidates import Kind
from . import _combinatorial
from ._combinatorial import _COUNTER, _outcomes, finish, search_regions, shared_problem
from ._mpldp import to_mpldp
from .exceptions import InfeasibleError
from .partition import EnumerationStatus, FacetKind
from .polytope import Polytope

#: Each cut is moved by this fraction of a box's width off the box's even split, so that it
#: lies on no facet of a problem symmetric about the middle of its feasible set.
CUT_OFFSET = 0.0137
#: Boxes where the executor does not tell its number of workers.
DEFAULT_BOXES = 2
#: A region whose radius is below this many times the thinness bound is decided again on the
#: whole problem (its pieces were searched with half the bound).
NEAR_THIN = 4.0


def solve_in_boxes(mpqp, *, region_tol, max_regions, time_limit, executor, progress, exhaustive, clock):
    """:func:`empc._combinatorial.solve_combinatorial` on ``executor``, one box per worker."""
    t0 = clock()
    deadline = t0 + time_limit
    P = to_mpldp(mpqp)
    region_radius = 2.0 * region_tol  # in P's units, as the serial search
    bound_x = region_radius * P.s  # the same bound in the units of x
    boxes = _boxes(mpqp, P, _workers(executor))
    futures = [executor.submit(search_box, box, bound_x / 2.0, max_regions, max(0.0, deadline - clock()),
                               exhaustive) for box in boxes]
    found, again, statuses = {}, {}, []
    stats = dict(boxes=len(boxes), resolved=0)
    first_cut = mpqp.domain.n_constraints if mpqp.domain is not None else 0
    origin_row = {int(j): i for i, j in enumerate(P.origin)}
    for i, future in enumerate(futures):
        regions, candidates, status, box_stats = future.result()
        statuses.append(status)
        for name, value in box_stats.items():
            stats[name] = stats.get(name, 0) + value
        for region, rows in zip(regions, candidates):
            key = region.active_set
            if _is_cut(region, first_cut) or region.radius <= NEAR_THIN * bound_x or key in again:
                found.pop(key, None)
                again[key] = rows
            else:
                found[key] = region
        if progress:
            sys.stderr.write(f"box {i + 1} of {len(boxes)}: {len(regions):,} regions\n")
    if any(j not in origin_row for rows in again.values() for j in rows):
        raise AssertionError("a box's mpLDP has a row the whole problem's has not")  # to_mpldp merges by rows only
    status = _combined(statuses)
    if again and clock() > deadline:  # the pieces are not regions of the whole problem
        status = EnumerationStatus.TIME_LIMIT
    else:
        stats["resolved"] = len(again)
        candidates = [tuple(sorted(origin_row[j] for j in rows)) for rows in again.values()]
        shared = shared_problem(P, mpqp) if len(candidates) >= 2 * _combinatorial.CHUNK else None  # else here
        for out in _outcomes(P, mpqp, candidates, executor, region_radius, exhaustive, shared):
            stats[_COUNTER[out.kind]] += 1
            if out.kind is Kind.REGION:
                found.setdefault(out.region.active_set, out.region)
            elif out.kind is not Kind.THIN:
                raise AssertionError(f"a region of a box's mpQP is a {out.kind.name} set of the whole problem")
    regions = sorted(found.values(), key=lambda r: r.active_set)
    if len(regions) > max_regions:
        regions, status = regions[:max_regions], EnumerationStatus.REGION_LIMIT
    return finish(mpqp, P, regions, status, stats, t0, clock, region_tol)


def search_box(mpqp, bound_x, max_regions, time_limit, exhaustive):
    """The regions of a box's mpQP whose Chebyshev radius exceeds ``bound_x`` (units of x),
    the candidate each came from (rows of the mpQP), the status and the counters; a task for
    an executor.  A box that holds no interior point of the feasible set has no region."""
    t0 = time.perf_counter()
    try:
        P = to_mpldp(mpqp)
        search = search_regions(mpqp, P, bound_x / P.s, max_regions, t0 + time_limit, False, exhaustive,
                                time.perf_counter)
    except InfeasibleError:
        return [], [], EnumerationStatus.COMPLETE, {}
    candidates = [tuple(int(j) for j in P.origin[list(active)]) for active in search.candidates]
    return search.regions, candidates, search.status, search.stats


def _boxes(mpqp, P, n):
    """``n`` mpQPs, each ``mpqp`` with its domain cut to one slab of the feasible set's
    bounding box along its longest side (``P``'s box, in the units of x)."""
    lo, hi = P.centre + P.s * P.lo, P.centre + P.s * P.hi
    axis = int(np.argmax(hi - lo))
    width = (hi[axis] - lo[axis]) / n
    cuts = lo[axis] + width * (np.arange(1, n) + CUT_OFFSET)
    A0, b0 = (mpqp.domain.A, mpqp.domain.b) if mpqp.domain is not None else (np.zeros((0, mpqp.nx)), np.zeros(0))
    e = np.zeros(mpqp.nx)
    e[axis] = 1.0
    out = []
    for i in range(n):
        A, b = [A0], [b0]
        if i > 0:  # x_axis ≥ cut
            A.append(-e[None])
            b.append([-cuts[i - 1]])
        if i < n - 1:  # x_axis ≤ cut
            A.append(e[None])
            b.append([cuts[i]])
        out.append(replace(mpqp, domain=Polytope(np.vstack(A), np.concatenate(b))))
    return out


def _is_cut(region, first_cut):
    """Whether a box's row (a domain row from ``first_cut`` on) bounds ``region``."""
    return any(s.kind is FacetKind.DOMAIN and s.index >= first_cut for sources in region.facet_sources
               for s in sources)


def _workers(executor):
    """The executor's number of workers where it tells it (a ``concurrent.futures`` pool, a
    Dask ``ClientExecutor``), else ``DEFAULT_BOXES``."""
    n = getattr(executor, "_max_workers", None)
    if n is None:
        client = getattr(executor, "_client", None)
        try:
            n = sum(client.nthreads().values()) if client is not None else None
        except Exception:  # a client that cannot say: the default
            n = None
    return max(2, int(n)) if n else DEFAULT_BOXES


def _combined(statuses):
    """The status of a search made of boxes: complete when each box is."""
    for worse in (EnumerationStatus.TIME_LIMIT, EnumerationStatus.REGION_LIMIT):
        if worse in statuses:
            return worse
    return EnumerationStatus.COMPLETE
