"""The combinatorial search spread over an executor by cutting the parameter set into boxes.

A pilot search on the driver finds the first :data:`PILOT_REGIONS` regions about the start
point (a problem with no more is solved by it alone); the side across which they are narrowest
relative to the parameter box (:func:`_cut_axis`) is then cut into as many slabs ("boxes") as
the executor has workers, and each box (the whole problem's mpLDP with the box's rows added to
its parameter rows, so that its rows, units and active sets are the whole problem's) is
searched apart, with no shared state, by :func:`empc._combinatorial.search_regions`.  A
critical region of a box with active set ``A`` is the region of ``A`` cut by the box, so every
region of the whole problem is found in a box it meets, as one piece or as several:

* a region found whole (no cut among its facets) is the whole problem's region, kept as found;
* a region cut by a box's row is solved again on the whole problem, in the task of one of the
  two boxes beside the cut (half the regions each), from the candidate that found it
  (:func:`empc._candidates.evaluate`), so that it is exact, once; the driver solves the few
  that box did not find (their piece there too thin).

A piece of a region holds a ball at least half as wide as the region's (a cut leaves one side
of the ball at least half of it), so the boxes are searched with half the thinness bound, and
every region whose radius is near the bound is decided again on the whole problem too: the
result has exactly the regions of the serial search, ordered by active set.

On coupled_masses N=10 the two halves held 8,788 and 8,178 pieces of the 14,623 regions
(``benchmarks/RESULTS.md``, session 10): the cut duplicates 16 % of the regions, and the
halves cost about the same.  On random_mpc(0, nx=6, N=3) a cut along the longest side crossed
3,402 of the 4,514 regions, and along the pilot's axis 1,624.
"""

import concurrent.futures
import pickle
import sys
import time
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ._candidates import Kind, evaluate
from ._combinatorial import _COUNTER, finish, search_regions
from ._mpldp import to_mpldp
from .exceptions import InfeasibleError
from .lookup import region_vertices
from .partition import EnumerationStatus, FacetKind, FacetSource, Region
from .polytope import Polytope

#: Each cut is moved by this fraction of a box's width off the box's even split, so that it
#: lies on no facet of a problem symmetric about the middle of its feasible set.
CUT_OFFSET = 0.0137
#: Boxes where the executor does not tell its number of workers.
DEFAULT_BOXES = 2
#: A region whose radius is below this many times the thinness bound is decided again on the
#: whole problem (its pieces were searched with half the bound).
NEAR_THIN = 4.0
#: Regions of the pilot search, run on the driver before the boxes, that choose the cut's
#: axis (:func:`_cut_axis`); a problem with no more regions is solved by the pilot alone.
PILOT_REGIONS = 300


def solve_in_boxes(mpqp, *, region_tol, max_regions, time_limit, executor, progress, exhaustive, clock):
    """:func:`empc._combinatorial.solve_combinatorial` on ``executor``, one box per worker."""
    t0 = clock()
    deadline = t0 + time_limit
    P = to_mpldp(mpqp)
    region_radius = 2.0 * region_tol  # in P's units, as the serial search
    pilot = search_regions(mpqp, P, region_radius, min(PILOT_REGIONS, max_regions), deadline, progress, exhaustive,
                           clock)
    if pilot.status is not EnumerationStatus.REGION_LIMIT or max_regions <= PILOT_REGIONS:
        # the whole search, out of time, or as many regions as asked for
        stats = dict(pilot.stats, boxes=0)
        return finish(mpqp, P, pilot.regions, pilot.status, stats, t0, clock, region_tol)
    axis = _cut_axis(P, pilot.regions)
    whole = pickle.dumps((P, mpqp), protocol=pickle.HIGHEST_PROTOCOL)
    cuts = _cuts(P, _workers(executor), axis, *_cut_sources(mpqp))
    futures = [executor.submit(search_box, whole, rows, region_radius, max_regions, max(0.0, deadline - clock()),
                               exhaustive) for rows in cuts]
    found, settled, pending, statuses = {}, set(), {}, []
    stats = dict(boxes=len(cuts), resolved=0, cut_axis=axis, pilot_regions=len(pilot.regions))
    # in the order the boxes finish: the first one's regions are unpacked while the others run
    for done, future in enumerate(concurrent.futures.as_completed(futures)):
        result = future.result()
        statuses.append(result.status)
        for name, value in result.stats.items():
            stats[name] = stats.get(name, 0) + value
        regions = _unpack(result.regions, mpqp.nu)
        for region in regions:
            found.setdefault(region.active_set, region)
        settled.update(result.settled)
        pending.update(result.pending)
        if progress:
            sys.stderr.write(f"box {futures.index(future) + 1} of {len(cuts)} ({done + 1} done): "
                             f"{len(regions):,} regions\n")
    pending = {key: active for key, active in pending.items() if key not in settled}
    status = _combined(statuses)
    if pending and clock() > deadline:  # pieces, not regions of the whole problem: left out
        status = EnumerationStatus.TIME_LIMIT
    elif pending:  # the box that was to solve them did not find them
        for region in _whole_regions(P, mpqp, list(pending.values()), region_radius, exhaustive, stats):
            found.setdefault(region.active_set, region)
    regions = sorted(found.values(), key=lambda r: r.active_set)
    if len(regions) > max_regions:
        regions, status = regions[:max_regions], EnumerationStatus.REGION_LIMIT
    return finish(mpqp, P, regions, status, stats, t0, clock, region_tol)


class BoxResult(NamedTuple):
    """What a box's search gives the driver.

    Attributes
    ----------
    regions : PackedRegions
        Regions of the whole problem: those found whole in the box, and those cut by its
        rows that it solves again on the whole problem (:func:`_below_solves`).
    settled : set of tuple
        The active sets the box solved again on the whole problem, regions or not.
    pending : dict
        Active set → candidate (mpLDP rows) of the regions cut by a row of the box that the
        box on the other side of the row solves, unless it did not find them (too thin on
        its side): then the driver does.
    status : EnumerationStatus
    stats : dict
    """

    regions: "PackedRegions"
    settled: set
    pending: dict
    status: EnumerationStatus
    stats: dict


def search_box(whole, rows, region_radius, max_regions, time_limit, exhaustive):
    """The search of one box, a task for an executor.

    ``whole`` is the pickled ``(P, mpqp)`` of the whole problem, ``rows`` the box's
    ``(A, b, sources)``, parameter rows added to ``P``'s (its cuts), and ``region_radius``
    the thinness bound.  The box is searched with half the bound (a cut may halve a region's
    ball); a region found whole and clear of the bound is kept as found, and one near the
    bound, or cut by a row of the box on the side this box solves (:func:`_below_solves`),
    is solved again on the whole problem from the candidate that found it.  A box that holds
    no interior point of the feasible set has no region.
    """
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    P, mpqp = pickle.loads(whole)
    A, b, sources = rows
    B = replace(P, theta_A=np.vstack([P.theta_A, A]), theta_b=np.concatenate([P.theta_b, b]),
                theta_source=tuple(P.theta_source) + tuple(sources))
    try:
        search = search_regions(mpqp, B, 0.5 * region_radius, max_regions, deadline, False, exhaustive,
                                time.perf_counter)
    except InfeasibleError:
        return BoxResult(_pack([], mpqp.nx, mpqp.nz), set(), {}, EnumerationStatus.COMPLETE, {})
    kept, again, pending = [], {}, {}
    lower, upper = _cut_sources(mpqp)
    for region, active in zip(search.regions, search.candidates):
        cuts = {s for facet in region.facet_sources for s in facet if s in (lower, upper)}
        if not cuts:
            if region.radius <= NEAR_THIN * region_radius * P.s:
                again[region.active_set] = active
            else:
                kept.append(region)
        elif len(cuts) == 2 or (upper in cuts) == _below_solves(region.active_set):
            again[region.active_set] = active
        else:  # the box on the other side of its cut solves it
            pending[region.active_set] = active
    status, stats = search.status, dict(search.stats)
    if again and time.perf_counter() > deadline:  # pieces: left out
        return BoxResult(_pack(kept, mpqp.nx, mpqp.nz), set(), pending, EnumerationStatus.TIME_LIMIT, stats)
    kept += _whole_regions(P, mpqp, list(again.values()), region_radius, exhaustive, stats)
    return BoxResult(_pack(kept, mpqp.nx, mpqp.nz), set(again), pending, status, stats)


def _cut_sources(mpqp):
    """The facet sources of a box's lower cut (``x_axis ≥ c``) and upper cut (``≤``): domain
    rows past the mpQP's own."""
    first = mpqp.domain.n_constraints if mpqp.domain is not None else 0
    return FacetSource(FacetKind.DOMAIN, first), FacetSource(FacetKind.DOMAIN, first + 1)


def _whole_regions(P, mpqp, candidates, region_radius, exhaustive, stats):
    """The regions of the whole problem (mpLDP ``P``) from ``candidates`` that gave regions of
    a box: each is a region or, near the thinness bound, a thin set of the whole."""
    stats["resolved"] = stats.get("resolved", 0) + len(candidates)
    out = []
    for outcome in evaluate(P, mpqp, candidates, region_radius, exhaustive) if candidates else []:
        stats[_COUNTER[outcome.kind]] = stats.get(_COUNTER[outcome.kind], 0) + 1
        if outcome.kind is Kind.REGION:
            out.append(outcome.region)
        elif outcome.kind is not Kind.THIN:
            raise AssertionError(f"a region of a box is a {outcome.kind.name} set of the whole problem")
    return out


class PackedRegions(NamedTuple):
    """Regions as a few stacked arrays, which a worker sends back in a fraction of the time
    that pickling the :class:`Region` objects takes: for the 5,505 regions of
    coupled_masses N=8, 0.08–0.15 s to pack and pickle against 0.43–0.64 s to pickle the
    objects, and 0.08–0.16 s to load and unpack against 0.35–0.51 s to unpickle (three runs,
    best of 7 each).

    ``counts`` holds, per region, its rows, its active constraints and its facet sources;
    the other arrays stack the regions' fields in order (see :func:`_pack`).
    """

    counts: np.ndarray
    A: np.ndarray
    b: np.ndarray
    active: np.ndarray
    L: np.ndarray
    l: np.ndarray
    Z: np.ndarray
    z0: np.ndarray
    P: np.ndarray
    q: np.ndarray
    r: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    degenerate: np.ndarray
    n_sources: np.ndarray
    source_kind: np.ndarray
    source_index: np.ndarray


_KINDS = tuple(FacetKind)


def _pack(regions, nx, nz):
    """The :class:`PackedRegions` of ``regions`` (a list of :class:`Region`)."""
    def stack(field, tail, dtype=float):
        blocks = [np.asarray(field(r), dtype=dtype).reshape((-1, *tail)) for r in regions]
        return np.concatenate(blocks) if blocks else np.zeros((0, *tail), dtype=dtype)

    sources = [srcs for r in regions for srcs in r.facet_sources]
    counts = np.array([(r.polytope.n_constraints, len(r.active_set)) for r in regions], dtype=np.int64)
    return PackedRegions(
        counts=counts.reshape(-1, 2),
        A=stack(lambda r: r.polytope.A, (nx,)), b=stack(lambda r: r.polytope.b, ()),
        active=stack(lambda r: r.active_set, (), np.int64),
        L=stack(lambda r: r.L, (nx,)), l=stack(lambda r: r.l, ()),
        Z=stack(lambda r: r.Z, (nz, nx)), z0=stack(lambda r: r.z0, (nz,)),
        P=stack(lambda r: r.P, (nx, nx)), q=stack(lambda r: r.q, (nx,)), r=stack(lambda r: r.r, ()),
        centre=stack(lambda r: r.interior_point, (nx,)), radius=stack(lambda r: r.radius, ()),
        degenerate=stack(lambda r: r.degenerate, (), bool),
        n_sources=np.array([len(srcs) for srcs in sources], dtype=np.int64),
        source_kind=np.array([_KINDS.index(s.kind) for srcs in sources for s in srcs], dtype=np.int8),
        source_index=np.array([s.index for srcs in sources for s in srcs], dtype=np.int64))


def _unpack(packed, nu):
    """The :class:`Region` objects of ``packed``: read-only views of its arrays."""
    for arr in packed:
        arr.setflags(write=False)
    rows, actives = packed.counts[:, 0], packed.counts[:, 1]
    row_end, active_end = np.cumsum(rows).tolist(), np.cumsum(actives).tolist()
    source_end = np.cumsum(packed.n_sources).tolist()
    # one FacetSource per distinct (kind, row): neighbours share their facets' sources
    known = {}
    sources = [known.setdefault(key, FacetSource(_KINDS[key[0]], key[1]))
               for key in zip(packed.source_kind.tolist(), packed.source_index.tolist())]
    active = packed.active.tolist()
    out, row, act, src = [], 0, 0, 0
    for i in range(len(rows)):
        facets = []
        for f in range(row, row_end[i]):
            facets.append(tuple(sources[src:source_end[f]]))
            src = source_end[f]
        out.append(Region.trusted(polytope=Polytope.trusted(packed.A[row:row_end[i]], packed.b[row:row_end[i]]),
                          active_set=tuple(active[act:active_end[i]]), Z=packed.Z[i], z0=packed.z0[i],
                          L=packed.L[act:active_end[i]], l=packed.l[act:active_end[i]], P=packed.P[i],
                          q=packed.q[i], r=float(packed.r[i]), interior_point=packed.centre[i],
                          radius=float(packed.radius[i]), facet_sources=tuple(facets),
                          degenerate=bool(packed.degenerate[i]), nu=nu))
        row, act = row_end[i], active_end[i]
    return out


def _below_solves(active_set):
    """Whether the box below a cut solves again a region the cut crosses (else the box above):
    half the regions each, by the parity of the active set's rows, so that both boxes of a
    cut share its work."""
    return sum(active_set) % 2 == 0


def _cut_axis(P, regions):
    """The axis to cut along: the one across which ``regions`` (the pilot search's, about the
    start point) are narrowest relative to ``P``'s box, so that a cut crosses few regions.

    A region a cut crosses is searched in both boxes and solved again (:func:`search_box`).
    Measured on the serial partitions, a cut through the middle crossed 8 % of the regions of
    coupled_masses(N=10) along the best axis and 16 % along the longest side, and 36 % against
    75 % of those of random_mpc(0, nx=6, N=3); the first 300 regions found picked the best axis
    of the 6-state problem and the second best of the masses (0.16).  Without regions, the
    box's longest side.
    """
    if not regions:
        return int(np.argmax(P.hi - P.lo))
    V = region_vertices(regions)
    widths = np.array([v.max(axis=0) - v.min(axis=0) for v in V]) / P.s
    return int(np.argmin(widths.mean(axis=0) / (P.hi - P.lo)))


def _cuts(P, n, axis, lower, upper):
    """The rows ``(A, b, sources)`` (``P``'s parameter units) that cut ``P``'s box into ``n``
    slabs along ``axis``; ``lower``, ``upper`` name a slab's two cuts."""
    width = (P.hi[axis] - P.lo[axis]) / n
    at = P.lo[axis] + width * (np.arange(1, n) + CUT_OFFSET)
    e = np.zeros(P.ntheta)
    e[axis] = 1.0
    out = []
    for i in range(n):
        A, b, sources = [], [], []
        if i > 0:  # θ_axis ≥ cut
            A.append(-e)
            b.append(-at[i - 1])
            sources.append(lower)
        if i < n - 1:  # θ_axis ≤ cut
            A.append(e)
            b.append(at[i])
            sources.append(upper)
        out.append((np.array(A).reshape(-1, P.ntheta), np.array(b, dtype=float), tuple(sources)))
    return out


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
