"""The combinatorial connected-graph enumerator (``solve_explicit(method="combinatorial")``).

The optimal active sets of a strictly convex mpQP form a connected graph when two sets are
neighbours if one is the other plus one constraint (Gupta, Bhartiya & Nataraj 2011).  The
search starts from the active set at a deep interior parameter and, in waves, tests every
neighbour not yet seen (:mod:`empc._candidates`): no point across a facet is computed, each
candidate costs one small LP, and only an output region gets its facets and vertices (one
compiled walk).  Pruning rules cut the candidates, each
checked against the unpruned search (``exhaustive=True``) in the tests:

* **face-restricted moves**: from a full-dimensional region, add only a constraint whose slack
  row is a facet of it and drop only one whose multiplier row is (a change of optimal active set
  happens on the region's boundary, where that row's slack or multiplier vanishes);
* **circuit swaps**: from an LICQ-violating set, drop only the constraints of the linear
  dependency, so that every child is independent again;
* **signed swaps**: where a region's add ``j`` makes its set dependent, go straight to the swaps
  ``A ∪ {j} − {q}`` with ``q`` of the circuit on the other side of ``j`` (the dual simplex
  ratio test, :func:`empc._candidate.region_swaps`): the other swaps are infeasible.  On
  coupled_masses(N=10) the search tests 49,202 candidates instead of 87,235;
* **swaps that cannot leave on the facet**: of those swaps, drop ``q`` where another row of
  the circuit reaches zero first at every vertex of the facet (the vertices come from the
  walk that finds the region's facets), so on the whole facet: coupled_masses(N=10) then
  tests 15,960 candidates instead of 36,455, with the same regions.

Lower-dimensional sets are searched through but not output; a set identically weakly active
with another gives the same region, output once.

Notes
-----
D. Arnström, D. Axehill, "A High-Performant Multi-Parametric Quadratic Programming Solver",
CDC 2024 (arXiv 2404.05511); A. Gupta, S. Bhartiya, P. S. V. Nataraj, "A novel approach to
multiparametric quadratic programming", Automatica 47(9), 2011.
"""

import bisect
import contextlib
import gc
import sys
import time
from typing import NamedTuple

import numpy as np

from . import _daqp
from ._candidates import Kind, evaluate_packed, with_regions
from ._critical_region import reaches, stacked_rows
from ._hrep import minimal_rows, plane_table, quantize, quantized_unique, row_hashes, twin_groups
from ._mpldp import to_mpldp
from ._supports import certified_supports
from .exceptions import InfeasibleError, SolverError, UnboundedError
from .partition import EnumerationStatus, FacetKind, Partition
from .polytope import Polytope
from .solvers import LPStatus, solve_lp

#: Candidates the serial search evaluates at once: at first, and at most (a chunk doubles while
#: it takes less than CHUNK_SECONDS): fewer calls, each with its fixed costs, while the work
#: done past a deadline stays about one chunk's time.  On coupled_masses(N=10) chunks of 1,024
#: took 3.27 s against 3.72 s with chunks of 64 (process time, best of 3, in one process).
SERIAL_CHUNK = 64
MAX_CHUNK = 1024
CHUNK_SECONDS = 0.02
#: Multipliers below this (relative) leave a row out of the start set.
START_MULTIPLIER_TOL = 1e-9
#: Seconds between two progress lines.
PROGRESS_EVERY = 0.5
#: A facet hyperplane supports the feasible set when an LP over the set reaches past it by no
#: more than this (relative to the box).  DAQP's answer (primal tolerance 1e-6) decides only
#: outside ``BOUNDARY_TOL`` of the facet; within it cddlib's certified LP decides against
#: ``SUPPORT_TOL``: a facet of a region beside a slab thinner than ``region_tol`` has no mirror,
#: and when DAQP decided alone such a facet cut the 6-state random_mpc(8, N=2) feasible set by
#: 3.8e-5 although a region lay beyond it.  A facet that does not support the feasible set but
#: has no region beyond it borders a part of the feasible set that holds no region (slivers of
#: nearly dependent active sets, random_mpc(143)): it stays, so that the domain never claims
#: states that no region holds.
BOUNDARY_TOL = 1e-5
SUPPORT_TOL = 1e-9
#: Quantum of the hyperplane keys that pair a facet with its mirror in a neighbour.
PLANE_QUANTUM = 1e-9
#: Two rows of the feasible set this close (unit normals, offsets relative to the box) are
#: tested for redundancy: on random_mpc(0, nx=6, N=3) 13 of its 1,086 rows lay within 3.5e-8
#: of another row, and the redundancy LPs removed them.
TWIN_TOL = 1e-6


def _interior_point(mpqp, P):
    """A parameter deep inside the feasible set: ``max t`` with every row held with margin ``t``."""
    G, w, S = mpqp.G, mpqp.w, mpqp.S
    nz, nx = mpqp.nz, mpqp.nx
    PA = P.theta_A / P.s  # rows in x, with norms 1 / s
    pb = P.theta_b + P.theta_A @ P.centre / P.s
    rows = np.linalg.norm(np.hstack([G, S]), axis=1) > 0
    G, w, S = G[rows], w[rows], S[rows]
    scale = np.linalg.norm(np.hstack([G, S]), axis=1)
    A = np.block([[G / scale[:, None], -S / scale[:, None], np.ones((len(w), 1))],
                  [np.zeros((len(pb), nz)), PA * P.s, np.ones((len(pb), 1))],
                  [np.zeros((1, nz + nx)), np.ones((1, 1))]])
    b = np.concatenate([w / scale, pb * P.s, [1.0]])
    c = np.zeros(nz + nx + 1)
    c[-1] = -1.0
    res = solve_lp(c, A, b)
    if res.status is LPStatus.UNBOUNDED:
        raise UnboundedError("the feasible parameter set is unbounded: give the MPQP a bounded domain")
    if not res.optimal or -res.fun <= 0:
        raise InfeasibleError("the mpQP's feasible parameter set has an empty interior")
    return res.x[nz:nz + nx]


class _Progress:
    def __init__(self, enabled, clock):
        self.enabled, self.clock = enabled, clock
        self.t0 = self.last = clock()

    def show(self, regions, candidates, frontier, final=False):
        if not self.enabled:
            return
        now = self.clock()
        if final or now - self.last >= PROGRESS_EVERY:
            self.last = now
            elapsed = max(now - self.t0, 1e-9)
            sys.stderr.write(f"\rregions {regions:,}  candidates {candidates:,}  frontier {frontier:,}  "
                             f"{candidates / elapsed:,.0f} candidates/s  {elapsed:.1f} s" + ("\n" if final else ""))
            sys.stderr.flush()


def _feasible_set(mpqp, regions, scale, executor=None, blocks=()):
    """The feasible parameter set from the regions' facets (their union is convex; their rows
    stacked from ``blocks``, the batches they were made from, :func:`empc._critical_region.stacked_rows`).

    A facet hyperplane with regions on both sides cuts the union.  The others support it:
    a domain or parameter row by definition; a primal facet where multipliers on its
    region's active set and the facet's constraint certify it
    (:func:`empc._supports.certified_supports`, no LP); another facet if an LP over the
    feasible set reaches no further than the facet (a check: a facet without a mirror facet
    in a neighbour lies on the boundary unless rounding split the hyperplane keys, or a slab
    too thin to be a region lies beyond).  On coupled_masses(N=10) the certificates decide
    1,178 of the 1,212 rows that took an LP each, and the 34 LPs left find each row cutting;
    the feasible set then took 62 ms against 123 ms (best of 5, in one process).

    A region's facet on a hyperplane that supports the feasible set is a facet of it too (the
    region's facet, of dimension ``n - 1``, lies in it), so where Qhull cannot decide the
    rows, only the other rows kept go through the redundancy LPs of
    :func:`empc._hrep.minimal_rows`: a row within :data:`TWIN_TOL` of another one, and a row
    kept without support.  The LPs go by groups of near twins (:func:`empc._hrep.twin_groups`),
    the rows that can be redundant through each other, each group against all other rows,
    and are taken in as one sequence of LPs would (a row whose proof used a row another group
    dropped is tested again); on ``executor`` the groups' LPs run on the workers while Qhull
    tries on the driver.  On
    random_mpc(0, nx=6, N=3), whose feasible set has 1,073 facets and where Qhull fails, the
    whole feasible set took 0.85 s with every row tested and takes 0.30 s so (process time,
    best of 3, in one process; 0.63–0.99 s in a slow spell of session 15, of which 0.10–0.16 s
    Qhull's failure and 0.31 s the LPs of 23 near-twin rows, which decide at about 1e-8:
    ``benchmarks/RESULTS.md``).  Where Qhull decides, it decides every row, to rounding: the
    LPs, with their tolerance, had dropped a row within 2.6e-9 of two others from degenerate
    fuzz seed 1325, whose domain then reached 3.6e-9 beyond the feasible set.
    """
    A, b, counts = stacked_rows(regions, blocks)
    first, mirrored = _distinct_planes(quantize(np.column_stack([A, b / scale]), PLANE_QUANTUM))
    lone = first[~mirrored]  # the planes with no region beyond: the only candidates
    A, b = A[lone], b[lone]
    ends = np.cumsum(counts)
    owners = np.searchsorted(ends, lone, side="right")  # the region of each row, and its row there
    rows = lone - (ends[owners] - counts[owners])
    sources = [regions[k].facet_sources[row] for k, row in zip(owners.tolist(), rows.tolist())]
    given = np.array([any(s.kind in _GIVEN for s in row) for row in sources], dtype=bool)
    nz, dom = mpqp.nz, mpqp.domain
    A_lp, b_lp = np.hstack([mpqp.G, -mpqp.S]), mpqp.w
    if dom is not None:
        A_lp = np.vstack([A_lp, np.hstack([np.zeros((dom.n_constraints, nz)), dom.A])])
        b_lp = np.concatenate([b_lp, dom.b])
    supports = given.copy()  # the rows kept because they support the set
    boundary = given.copy()  # the rows kept
    radius = _daqp.extent_bounds(A_lp, b_lp)
    tols = (SUPPORT_TOL * scale, BOUNDARY_TOL * scale)
    # a primal facet's row from multipliers on its region's active set and the facet's
    # constraint; the LPs for the other rows
    rows_of = [_primal_support(regions[k], row) for k, row in zip(owners.tolist(), sources)]
    certified = certified_supports(A_lp, b_lp, radius, rows_of, A, b, tols[0])
    supports |= certified
    boundary |= certified
    todo = np.flatnonzero(~given & ~certified)
    if executor is None or not len(todo):
        verdicts = support_verdicts(A[todo], b[todo], nz, A_lp, b_lp, radius, tols)
    else:  # the LPs in one chunk a worker
        from ._parallel import workers

        chunks = np.array_split(todo, min(len(todo), workers(executor)) or 1)
        futures = [executor.submit(support_verdicts, A[chunk], b[chunk], nz, A_lp, b_lp, radius, tols)
                   for chunk in chunks]
        verdicts = np.concatenate([future.result() for future in futures])  # one chunk at least
    supports[todo] = verdicts == SUPPORTS
    boundary[todo] = (verdicts == SUPPORTS) | (verdicts == UNDECIDED)
    for f in todo[verdicts == REACHED]:  # kept where no region lies beyond (rounding split its keys)
        boundary[f] = not _region_beyond(regions, A[f], b[f] + tols[0])
    A, b, supports = A[boundary], b[boundary], supports[boundary]
    norms = np.linalg.norm(A, axis=1)
    A, b = A / norms[:, None], b / norms
    groups = twin_groups(np.column_stack([A, b / max(1.0, scale)]), TWIN_TOL)
    twins = np.bincount(groups)[groups] > 1
    keep = minimal_rows(A, b, facets=supports & ~twins, groups=groups, executor=executor)
    return Polytope(A[keep], b[keep])


#: The verdicts of :func:`support_verdicts` on a row.
CUTS, SUPPORTS, UNDECIDED, REACHED = 0, 1, 2, 3


def support_verdicts(A, b, nz, A_lp, b_lp, radius, tols):
    """Whether the feasible set ``{x : ∃z, A_lp (z, x) ≤ b_lp}`` lies within each row of
    ``A x ≤ b`` (k rows), int8, shape (k,): :data:`SUPPORTS`, :data:`CUTS`, :data:`REACHED`
    (a certified LP reached beyond the row) or :data:`UNDECIDED` (that LP had no optimum).

    DAQP's ``max aᵢᵀx`` over the set (:func:`empc._daqp.lp_min_bounds`, inside the bounds
    ``radius``) decides where its multipliers bound it by ``bᵢ + tols[0]`` or its value lies
    more than ``tols[1]`` beyond ``bᵢ``; near the row, or without an answer from DAQP, a
    certified LP (:func:`empc.solvers.solve_lp`) decides, within ``tols[0]``.  A module-level
    function, so that an executor can run it.
    """
    out = np.full(len(b), CUTS, dtype=np.int8)
    C = np.hstack([np.zeros((len(b), nz)), -A])
    for i, (c, beta, answer) in enumerate(zip(C, b, _daqp.lp_min_bounds(C, A_lp, b_lp, radius))):
        if answer is not None and -answer[1] <= beta + tols[0]:
            out[i] = SUPPORTS  # DAQP's multipliers certify it
        elif answer is None or abs(-answer[0] - beta) <= tols[1]:
            res = solve_lp(c, A_lp, b_lp)
            out[i] = UNDECIDED if not res.optimal else SUPPORTS if -res.fun <= beta + tols[0] else REACHED
        elif -answer[0] <= beta:
            out[i] = SUPPORTS
    return out


#: Facet kinds that lie on the feasible set's boundary by definition.
_GIVEN = (FacetKind.DOMAIN, FacetKind.PARAMETER)


def _primal_support(region, sources):
    """The mpQP rows whose multipliers may certify that the facet of ``region`` with the
    :class:`~empc.FacetSource` s ``sources`` supports the feasible set
    (:func:`empc._supports.certified_supports`): its active set and the facet's constraint
    where the facet is a primal one, else none (a domain or parameter row needs none)."""
    if len(sources) != 1 or sources[0].kind is not FacetKind.PRIMAL:
        return ()
    return (*region.active_set, sources[0].index)


def _distinct_planes(keys):
    """The first row of each distinct row of ``keys`` (integer-valued floats, :func:`quantize`),
    in row order, shape (k,), and whether its negation is a row too (a mirror facet), (k,).

    By 64-bit hashes (:func:`empc._hrep.row_hashes`) in a hash table
    (:func:`empc._hrep.plane_table`), every match checked on the keys themselves; where a
    check fails (two keys with one hash), by sorting the keys.  On the 122,086 facet rows of
    coupled_masses(N=10): 4.2 ms, against 30 ms by sorting the hashes (``numpy.unique``) and
    78 ms by sorting the keys.
    """
    hashes = row_hashes(keys)
    if hashes is not None:
        first, mirrored, exact = plane_table(keys, hashes)
        if exact:
            rows = np.flatnonzero(first)
            return rows, mirrored[rows]
    first, _ = quantized_unique(keys, 0.5)  # integer keys: a quantum of 0.5 keeps them apart
    first = np.sort(first)
    return first, _rows_in(0.0 - keys[first], keys[first])


def _rows_in(X, Y):
    """Whether each row of the integer array ``X`` (k, n) is a row of ``Y`` (l, n), shape (k,)."""
    void = np.dtype((np.void, X.dtype.itemsize * X.shape[1]))
    X, Y = np.ascontiguousarray(X), np.ascontiguousarray(Y, dtype=X.dtype)
    return np.isin(X.view(void).ravel(), Y.view(void).ravel())


def _region_beyond(regions, a, beta):
    """Whether some region has points with ``a x > beta`` (``a`` a unit row): a Chebyshev
    ball shows it, or else one LP over a region does, the regions whose balls come closest
    first (on the 6-state random_mpc(0, nx=6, N=3), 999 LPs in two calls, 0.05 s, where
    the regions were taken in order and a ball crossed the row)."""
    reach = np.array([a @ r.interior_point + r.radius for r in regions]) - beta
    if np.any(reach > 0):
        return True
    for k in np.argsort(-reach, kind="stable"):
        r = regions[k]
        if reaches(a[None], np.array([beta]), r.polytope.A, r.polytope.b)[0] > 0:
            return True
    return False


def solve_combinatorial(mpqp, *, region_tol, max_regions, time_limit, executor, progress, exhaustive,
                        clock=time.perf_counter):
    """Explicit solution by the combinatorial search; options as for :func:`empc.solve_explicit`.

    ``clock`` (seconds, monotonic) is read before every candidate; the tests pass a fake one.
    On an executor the candidates are tested there, in chunks (:mod:`empc._parallel`).
    """
    t0 = clock()
    P = to_mpldp(mpqp)
    with _collector_paused():
        # full-dimensional: a Chebyshev radius above region_tol × the bounding box's longest side
        search = search_regions(mpqp, P, 2.0 * region_tol, max_regions, t0 + time_limit, progress, exhaustive,
                                clock, executor)
        return finish(mpqp, P, search.regions, search.status, search.stats, t0, clock, region_tol, executor,
                      search.blocks)


@contextlib.contextmanager
def _collector_paused():
    """Python's cyclic garbage collector paused (if it runs) while the search runs.

    The search makes hundreds of thousands of small objects that live until it ends (active
    sets, outcomes, regions), and each full collection walks all of them again: on
    coupled_masses(N=10) the collections took 15 % of the time (2.26 → 1.93 s with the
    collector off, best of 3 in one process), on the two-input masses 17 %.  The search makes
    no reference cycles of its own; those of other code wait until it ends.  The collector
    is global to the interpreter, so it is paused for other threads too, for that long.

    Resumed plainly, the collector would walk every object made meanwhile at once, since they
    all count as young (57–75 ms on coupled_masses(N=10)).  So they go to the oldest
    generation first (``gc.freeze`` then ``gc.unfreeze``, which move the generations' lists
    without walking them), where they wait for the next full collection; where the caller has
    frozen objects of its own, which ``gc.unfreeze`` would release, the collector resumes
    plainly.
    """
    running = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if running:
            if gc.get_freeze_count() == 0:
                gc.freeze()
                gc.unfreeze()
            gc.enable()


class Search(NamedTuple):
    """What :func:`search_regions` found: the regions, the candidate (mpLDP rows) each came
    from, the status, the counters and the batches the regions were made from (for
    :func:`empc._critical_region.stacked_rows`)."""

    regions: list
    candidates: list
    status: EnumerationStatus
    stats: dict
    blocks: list


def search_regions(mpqp, P, region_radius, max_regions, deadline, progress, exhaustive, clock, executor=None):
    """The connected-graph search of ``mpqp``'s mpLDP ``P``: regions whose Chebyshev radius (in
    ``P``'s units) exceeds ``region_radius``, until ``deadline`` (a ``clock`` reading) or
    ``max_regions``.

    The candidates form one queue in the order the search meets them (breadth first: each
    wave of neighbours after the one it came from), and their outcomes are taken in that
    order, whether they are tested here (:func:`_serial_outcomes`) or on ``executor``
    (:func:`empc._parallel.executor_outcomes`): the same regions in the same order either way.
    """
    x0 = _interior_point(mpqp, P)
    start = _start_set(mpqp, P, x0)

    visited = {start}
    queue = [start]
    regions, candidates, seen_regions = [], [], set()
    stats = dict(candidates=0, by_daqp=0, lps=0, dependent=0, infeasible=0, thin=0, full_dimensional=0, duplicates=0,
                 waves=0)
    status = EnumerationStatus.COMPLETE
    meter = _Progress(progress, clock)
    blocks = []  # the batches the regions come from, for the feasible set's rows
    if executor is None:
        outcomes = _serial_outcomes(P, mpqp, queue, region_radius, exhaustive, blocks)
    else:
        from ._parallel import executor_outcomes

        outcomes = executor_outcomes(executor, P, mpqp, queue, region_radius, exhaustive, stats, blocks)
    wave_end = 0  # the queue's length when the wave being taken began
    for active, out in zip(queue, outcomes):  # the queue grows while it is read
        if clock() > deadline:  # before taking this candidate into the result
            status = EnumerationStatus.TIME_LIMIT
            break
        if stats["candidates"] == wave_end:
            stats["waves"] += 1
            wave_end = len(queue)
        stats["candidates"] += 1
        kind = out.kind  # members compared by identity: hashing an Enum member runs Python code
        stats["by_daqp"] += out.by_daqp
        if kind is Kind.INFEASIBLE:  # most candidates: a dead end, nothing more to do
            stats["lps"] += 1
            stats["infeasible"] += 1
            continue
        if kind is Kind.DEPENDENT:
            stats["dependent"] += 1
        else:
            stats["lps"] += 1
            stats["thin" if kind is Kind.THIN else "full_dimensional"] += 1
        if kind is Kind.REGION:
            if out.key in seen_regions:
                stats["duplicates"] += 1
            elif len(regions) >= max_regions:
                status = EnumerationStatus.REGION_LIMIT
                break
            else:
                seen_regions.add(out.key)
                regions.append(out.region)
                candidates.append(active)
        for j in out.adds:  # sorted tuples: j inserted in order, or removed
            k = bisect.bisect(active, j)
            child = active[:k] + (j,) + active[k:]
            if child not in visited:
                visited.add(child)
                queue.append(child)
        for j in out.drops:
            k = active.index(j)
            child = active[:k] + active[k + 1:]
            if child not in visited:
                visited.add(child)
                queue.append(child)
        for j, q in out.swaps:  # q removed, then j inserted in order
            k = active.index(q)
            rest = active[:k] + active[k + 1:]
            k = bisect.bisect(rest, j)
            child = rest[:k] + (j,) + rest[k:]
            if child not in visited:
                visited.add(child)
                queue.append(child)
        if progress:
            meter.show(len(regions), stats["candidates"], len(queue) - stats["candidates"])
    outcomes.close()
    meter.show(len(regions), stats["candidates"], len(queue) - stats["candidates"], final=True)
    return Search(regions, candidates, status, stats, blocks)


def finish(mpqp, P, regions, status, stats, t0, clock, region_tol, executor=None, blocks=()):
    """The :class:`Partition` of a search's ``regions``, with the feasible set recorded when
    the search is complete (its LPs on ``executor``, if given; its rows from ``blocks``, the
    batches the regions were made from, if given)."""
    if not regions and status is EnumerationStatus.COMPLETE:
        raise InfeasibleError("no full-dimensional critical region was found: the feasible set may be thinner "
                              f"than region_tol = {region_tol:g} of its bounding box")
    scale = 2.0 * P.s
    feasible = (_feasible_set(mpqp, regions, scale, executor, blocks) if status is EnumerationStatus.COMPLETE
                else None)
    stats["seconds"] = clock() - t0
    stats["scale"] = scale
    return Partition(tuple(regions), mpqp, status, stats, feasible)


def _start_set(mpqp, P, x0):
    """The active set (mpLDP rows with a positive multiplier) of the problem at ``x0``.

    DAQP's working set is linearly independent; where DAQP gives no answer the online QP's
    strongly active rows serve (a dependent set only means the search starts with a swap).
    """
    theta0 = (x0 - P.centre) / P.s
    try:
        sol = _daqp.least_distance(P.M, P.D[:, :-1] @ theta0 + P.D[:, -1])
        lam = None if sol is None else sol[1]
    except SolverError:
        lam = mpqp.solve_at(x0).multipliers[P.origin]
    if lam is None:
        raise InfeasibleError("the least-distance problem at an interior parameter is infeasible")
    return tuple(int(i) for i in np.flatnonzero(lam > START_MULTIPLIER_TOL * max(1.0, np.max(lam))))


def _serial_outcomes(P, mpqp, queue, region_radius, exhaustive, blocks):
    """Yield the outcome of each candidate of ``queue`` (a list that grows while it is read),
    in order, evaluating chunk by chunk: a chunk is evaluated only when its first outcome is
    asked for, so a search that stops at a deadline has wasted at most one chunk.  The chunks
    grow from :data:`SERIAL_CHUNK` while they take less than :data:`CHUNK_SECONDS` (wall time,
    not the search's clock: the size changes no outcome).  Each chunk's
    :class:`~empc._critical_region.RegionBatch` and its regions go to ``blocks``."""
    start, size = 0, SERIAL_CHUNK
    while start < len(queue):
        t = time.perf_counter()
        chunk = queue[start:start + size]
        packed, batch = evaluate_packed(P, mpqp, chunk, region_radius, exhaustive)
        regions = batch.regions(P.row_sources, mpqp.nu)
        blocks.append((batch, regions))
        if time.perf_counter() - t < CHUNK_SECONDS and size < MAX_CHUNK:
            size *= 2
        start += len(chunk)
        yield from with_regions(packed, regions, chunk)
