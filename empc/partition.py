"""Critical regions and the piecewise-affine partition of an explicit solution."""

import time
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import NamedTuple

import numpy as np

from . import _locate
from ._validation import KeepsArraysReadOnly, as_points, as_positive, read_only_view
from .exceptions import ArgumentError, InfeasibleError, InvalidValueError
from . import lookup
from .lookup import (
    LOCATORS,
    BinarySearchTree,
    CellIndex,
    LawGrid,
    StackedHalfspaces,
    distinct_hyperplanes,
    region_vertices,
)
from ._hrep import quantized_unique
from .polytope import Polytope

__all__ = ["Region", "Partition", "PartitionKind", "EnumerationStatus", "FacetKind", "FacetSource"]

#: ``method="auto"`` gives up on the search tree when its build passes this many inner nodes
#: per region (the largest benchmark tree, coupled_masses N=5, has 68) and uses the scan.
AUTO_TREE_NODES_PER_REGION = 100
#: ... or when it takes longer than this many seconds, plus ``AUTO_TREE_SECONDS_PER_REGION``
#: per region (the first call's budget, issue 15: about 1 s plus a few µs per region).
AUTO_TREE_SECONDS = 1.0
AUTO_TREE_SECONDS_PER_REGION = 5e-6
#: Entries of the table of region sides that the compiled greedy split reads per second on one
#: core, about (cm5: 0.2 s): the time budget becomes a bound on its work, so that the choice
#: does not depend on the machine's load.
AUTO_TREE_WORK_PER_SECOND = 5e8
#: ... and does not start it when its table of region sides (distinct hyperplanes × regions,
#: one byte each) would be larger: 14,623 regions in 4-D have about 10⁹ entries.
AUTO_TREE_SIDE_ENTRIES = 2**25
#: ... or when filling that table would take more multiply-adds than this (distinct hyperplanes
#: × the regions' vertices × nx; about 0.3 s): a 905-region 6-D partition needs 1.6·10⁹ and
#: spent 0.9 s of its first call filling the table of a tree it then gave up, coupled_masses
#: N=5 needs 5.8·10⁷.
AUTO_TREE_SIDE_FLOPS = 5e8


class FacetKind(str, Enum):
    """The condition a facet of a critical region comes from (the ``kind`` of a :class:`FacetSource`).

    The members are ``str`` valued, so ``source.kind == "primal"`` keeps working for code
    written against the plain strings of earlier versions.
    """

    PRIMAL = "primal"  #: mpQP constraint ``index`` becomes active across the facet
    DUAL = "dual"  #: the multiplier of active constraint ``index`` reaches zero
    DOMAIN = "domain"  #: row ``index`` of the parameter domain
    PARAMETER = "parameter"  #: mpQP row ``index`` that involves only ``x``
    DEGENERATE = "degenerate"  #: a facet of a projected dual cone of an LICQ-violating active set


class FacetSource(NamedTuple):
    """Which condition a facet of a critical region comes from.

    Attributes
    ----------
    kind : FacetKind
    index : int
        Row of the mpQP (``PRIMAL``, ``DUAL``, ``PARAMETER``) or of the domain (``DOMAIN``);
        -1 for ``DEGENERATE``.
    """

    kind: FacetKind
    index: int


class PartitionKind(str, Enum):
    """What the regions of a :class:`Partition` hold (see :mod:`empc.merging`)."""

    OPTIMIZER = "optimizer"  #: the explicit solution: ``z*``, ``λ`` and ``V`` on every region
    #: the input law ``u = K x + k`` only (:meth:`Partition.merged`): on a merged region the rest
    #: of ``z*``, ``λ`` and ``V`` are not unique, so ``Z``, ``z0`` past ``nu`` and ``P``, ``q``,
    #: ``r`` are NaN, the active set is empty and ``L``, ``l`` have no rows
    INPUT_LAW = "input_law"
    #: as ``INPUT_LAW``, and the law is clipped to ``Partition.input_bounds`` (:meth:`Partition.clipped`)
    CLIPPED = "clipped"


class EnumerationStatus(Enum):
    """How an explicit solve ended."""

    COMPLETE = "complete"
    REGION_LIMIT = "region_limit"
    TIME_LIMIT = "time_limit"


@dataclass(frozen=True, eq=False)
class Region(KeepsArraysReadOnly):
    r"""A full-dimensional critical region with its affine laws.

    On the region, :math:`z^*(x) = Z x + z_0`, the applied input is
    :math:`u^*(x) = K x + k` (the first ``nu`` rows), the multipliers of the active
    constraints are :math:`\lambda(x) = L x + l`, and the value function is
    :math:`V(x) = \tfrac12 x^\top P x + q^\top x + r`.

    Attributes
    ----------
    polytope : Polytope
        Minimal H-representation, unit-normal rows.
    active_set : tuple of int
        Indices of the mpQP constraint rows active on the region (sorted).
    Z : ndarray, shape (nz, nx)
    z0 : ndarray, shape (nz,)
    L : ndarray, shape (n_active, nx)
    l : ndarray, shape (n_active,)
        Multiplier law; for a degenerate (LICQ-violating) active set the multipliers are not
        unique and this is the least-norm choice, which need not be non-negative.
    P : ndarray, shape (nx, nx)
    q : ndarray, shape (nx,)
    r : float
    interior_point : ndarray, shape (nx,)
        The Chebyshev center.
    radius : float
        The Chebyshev radius.
    facet_sources : tuple of FacetSource
        One per row of ``polytope``.
    degenerate : bool
        True when the active set violates LICQ.
    nu : int
    """

    polytope: Polytope
    active_set: tuple
    Z: np.ndarray
    z0: np.ndarray
    L: np.ndarray
    l: np.ndarray
    P: np.ndarray
    q: np.ndarray
    r: float
    interior_point: np.ndarray
    radius: float
    facet_sources: tuple
    degenerate: bool
    nu: int

    _FIELDS_WITHOUT_ARRAYS = ("active_set", "facet_sources")  # ints and FacetSources

    @classmethod
    def trusted(cls, **fields):
        """The region of fields that need no checks (every array read-only, every field
        given): for the enumerator, which builds thousands of regions from arrays it computed
        itself."""
        if fields.keys() != cls.__dataclass_fields__.keys():
            raise TypeError(f"Region.trusted needs exactly the fields {tuple(cls.__dataclass_fields__)}")
        region = object.__new__(cls)
        region.__dict__.update(fields)
        return region

    @property
    def K(self):
        """Gain of the input law, shape ``(nu, nx)``."""
        return self.Z[: self.nu]

    @property
    def k(self):
        """Offset of the input law, shape ``(nu,)``."""
        return self.z0[: self.nu]

    def value(self, X):
        """Value function at the rows of ``X`` (N, nx); returns shape ``(N,)``."""
        X = np.atleast_2d(X)
        return 0.5 * np.einsum("ni,ij,nj->n", X, self.P, X) + X @ self.q + self.r


def _raise_if_outside(idx):
    """:class:`InfeasibleError` if any located index is -1 (outside the feasible set)."""
    bad = np.flatnonzero(idx < 0)
    if len(bad):
        raise InfeasibleError(f"{len(bad)} point(s) lie outside the feasible set, first at row {bad[0]}")


@dataclass(frozen=True, eq=False)
class Partition(KeepsArraysReadOnly):
    """The explicit solution of an mpQP: critical regions covering the feasible set.

    Attributes
    ----------
    regions : tuple of Region
    mpqp : MPQP
        The problem solved.
    status : EnumerationStatus
        ``COMPLETE`` unless a region or time limit stopped the enumeration.
    stats : dict
        Counters and timings of the enumeration (read-only by convention).
    feasible_set : Polytope, optional
        The feasible parameter set, when the enumerator recorded it (see :attr:`domain`).
    kind : PartitionKind
        ``OPTIMIZER`` for the explicit solution; ``INPUT_LAW`` or ``CLIPPED`` for the fewer
        regions of :meth:`merged` and :meth:`clipped`, which hold the input law only.
    input_bounds : tuple of ndarray, optional
        ``(lb, ub)``, each ``(nu,)``, for ``CLIPPED`` only: :meth:`evaluate` returns
        ``clip(K x + k, lb, ub)`` (see :func:`empc.merging.input_bounds`).
    """

    regions: tuple
    mpqp: object
    status: EnumerationStatus = EnumerationStatus.COMPLETE
    stats: dict = field(default_factory=dict)
    feasible_set: Polytope | None = None
    kind: PartitionKind = PartitionKind.OPTIMIZER
    input_bounds: tuple | None = None

    def __post_init__(self):
        super().__post_init__()
        if (self.kind is PartitionKind.CLIPPED) != (self.input_bounds is not None):
            raise ArgumentError("input_bounds must be given for a CLIPPED partition, and only for one")

    @property
    def nx(self):
        return self.mpqp.nx

    @property
    def nu(self):
        return self.mpqp.nu

    def __len__(self):
        return len(self.regions)

    @cached_property
    def law_ids(self):
        """Index of each region's input law among the distinct laws, shape ``(n_regions,)``.

        Two regions share a law when ``[K | k]`` agree to ``1e-9`` relative to their scale.
        """
        if not self.regions:
            return read_only_view(np.zeros(0, dtype=int))
        laws = np.array([np.concatenate([r.K.ravel(), r.k]) for r in self.regions])
        scale = max(1.0, np.abs(laws).max())
        # a split bin counts one law twice: the lookup's leaves then hold two ids of one law
        _, ids = quantized_unique(laws, 1e-9 * scale)
        return read_only_view(np.asarray(ids, dtype=np.int64).ravel())

    @property
    def n_laws(self):
        """Number of distinct affine laws ``u = K x + k`` among the regions."""
        return int(self.law_ids.max()) + 1 if self.regions else 0

    @cached_property
    def domain(self):
        """The feasible parameter set (a :class:`Polytope` in minimal representation).

        The enumerator records it exactly as the intersection of the halfspaces of every
        region facet that lies on the feasible set's boundary (a domain or parameter row, or
        a facet with infeasibility beyond): the union of the regions is convex, so each such
        halfspace contains all of it.  Without that record (a partition stopped by a limit)
        it is the projection computed by :meth:`MPQP.feasible_set`.
        """
        if self.feasible_set is not None:
            return self.feasible_set
        return self.mpqp.feasible_set()

    @cached_property
    def _distinct_laws(self):
        """Gains ``(n_laws, nu, nx)`` and offsets ``(n_laws, nu)``: one representative (the
        first region) per distinct law, so that every lookup path returns bit-identical values
        (regions sharing a law agree to rounding, ~1e-16, not bit for bit)."""
        first = np.unique(self.law_ids, return_index=True)[1]
        return (np.stack([self.regions[i].K for i in first]), np.stack([self.regions[i].k for i in first]))

    @cached_property
    def _values(self):
        """Stacked value functions: ``P (R, nx, nx)``, ``q (R, nx)``, ``r (R,)``."""
        return (np.stack([r.P for r in self.regions]), np.stack([r.q for r in self.regions]),
                np.array([r.r for r in self.regions]))

    @cached_property
    def _vertices(self):
        return region_vertices(self.regions)

    @cached_property
    def _tree_domain(self):
        """The rows each leaf of the tree tests for the feasible set (``domain_rows``)."""
        D, d = self.feasible_set._unit[:2]
        return self.locator("tree").domain_rows(D, d, self.regions, self._vertices)

    def _law_grid(self, n_points):
        """The tree's law grid (:class:`empc.lookup.LawGrid`), built by the first law lookup of
        at least ``lookup.GRID_MIN_STATES`` points, then cached; None before that, in more than
        ``lookup.GRID_MAX_DIM`` dimensions, and on a feasible set with no interior."""
        if self._builds_grid(n_points, "_grid"):
            lb, ub = self.feasible_set.bounding_box()
            if np.all(ub > lb):
                D, d = self.feasible_set._unit[:2]
                self.__dict__["_grid"] = LawGrid.build(self.locator("tree"), D, d, self.law_ids, lb, ub)
        return self.__dict__.get("_grid")

    def _cell_index(self, n_points):
        """The scan's :class:`empc.lookup.CellIndex`, built and cached as :meth:`_law_grid`
        is (on the 14,623 regions of coupled_masses N=10 it located 2.85e6 states/s against
        2.31e4 for the scan alone, and took 0.6-1.0 s to build: ``benchmarks/RESULTS.md``)."""
        if self._builds_grid(n_points, "_index"):
            scan = self.locator("scan")  # over the regions' boxes: no feasible set to compute
            finite = np.all(np.isfinite(scan.lb) & np.isfinite(scan.ub), axis=1)
            if finite.any():
                lb, ub = scan.lb[finite].min(axis=0), scan.ub[finite].max(axis=0)
                if np.all(ub > lb):
                    self.__dict__["_index"] = CellIndex.build(scan, lb, ub)
        return self.__dict__.get("_index")

    def _builds_grid(self, n_points, name):
        """Whether a lookup of ``n_points`` points builds the grid ``name`` (not built yet)."""
        return name not in self.__dict__ and n_points >= lookup.GRID_MIN_STATES and self.nx <= lookup.GRID_MAX_DIM

    @cached_property
    def _locators(self):
        return {}

    def locator(self, method="auto"):
        """The point-location structure for ``method`` (built on first use, then cached).

        Parameters
        ----------
        method : {"auto", "scan", "tree"}
            ``"scan"``: stacked halfspaces with a bounding-box prefilter; ``"tree"``: binary
            search tree over the distinct hyperplanes (Tøndel, Johansen & Bemporad 2003);
            ``"auto"``: the tree where its build is cheap, else the scan.  The tree answers
            faster on every benchmark partition (it tests a state against the depth's
            hyperplanes and about one region, the scan against every region's box), but where
            many hyperplanes cut many regions, as in higher dimensions, its build explodes
            (842,524 nodes and about 60 s for 905 regions in 6-D; 627 s for 6,400 regions in
            4-D).  So ``auto`` predicts the size of the build's table of region sides and the
            work of filling it, and does not start it beyond ``AUTO_TREE_SIDE_ENTRIES`` entries
            or ``AUTO_TREE_SIDE_FLOPS`` multiply-adds; it stops it past
            ``AUTO_TREE_NODES_PER_REGION`` inner nodes per region or a budget of
            ``AUTO_TREE_SECONDS + AUTO_TREE_SECONDS_PER_REGION · R`` seconds (a deadline while
            it fills that table, then as much work for the compiled greedy split at
            ``AUTO_TREE_WORK_PER_SECOND``, so that load on the machine does not change the
            choice): then the scan.
            Its first call costs the regions' vertices (a compiled pivoting walk, Qhull where
            it fails; shared by both), at most that budget, and the scan's build.  The choice
            is made once per partition; the structure built is cached, and ``"tree"`` asks for
            the full build at any cost.
        """
        method = self._resolve(method)
        if method not in self._locators:
            if method == "tree":
                self._locators[method] = BinarySearchTree.build(self.regions, self._vertices, self.law_ids)
            else:
                self._locators[method] = StackedHalfspaces.build(self.regions, self._vertices)
        return self._locators[method]

    def _resolve(self, method):
        if method == "auto":
            return "tree" if "tree" in self._locators else self._auto_method
        if method not in LOCATORS:
            raise InvalidValueError(f"method must be 'auto' or one of {sorted(LOCATORS)}, got {method!r}")
        return method

    @cached_property
    def _auto_method(self):
        """"tree" when the tree's build stays within its budgets (it is then cached), else "scan"."""
        R = len(self.regions)
        n_hyperplanes = len(distinct_hyperplanes(self.regions)[1])
        if n_hyperplanes * R > AUTO_TREE_SIDE_ENTRIES:
            return "scan"
        vertices = self._vertices  # shared with the scan: not part of the tree's budget
        n_vertices = sum(len(V) for V in vertices if V is not None)
        if n_hyperplanes * n_vertices * self.nx > AUTO_TREE_SIDE_FLOPS:
            return "scan"
        seconds = AUTO_TREE_SECONDS + AUTO_TREE_SECONDS_PER_REGION * R
        tree = BinarySearchTree.build(self.regions, vertices, self.law_ids,
                                      max_nodes=AUTO_TREE_NODES_PER_REGION * R,
                                      max_work=int(seconds * AUTO_TREE_WORK_PER_SECOND),
                                      deadline=time.perf_counter() + seconds)
        if tree is None:
            return "scan"
        self._locators["tree"] = tree
        return "tree"

    def locate(self, points, *, method="auto", tol=1e-9, strict=False):
        """Index of the region containing each point; -1 outside the feasible set.

        A point on a boundary shared by several regions gets the region it is most inside
        (smallest worst row violation, ties to the lowest index): the law ``u`` is continuous
        there, and :meth:`jacobian` returns that region's ``K``.

        Parameters
        ----------
        points : array_like, shape (N, nx)
        method : {"auto", "scan", "tree"}
            See :meth:`locator`.  The first scan of at least ``lookup.GRID_MIN_STATES`` points
            in up to ``lookup.GRID_MAX_DIM`` dimensions builds a :class:`empc.lookup.CellIndex`
            over the regions' boxes, once, and later scans test each point against its cell's
            regions only (the same answers).
        tol : float
            Distance a point may lie outside a region and still count as inside.
        strict : bool
            Raise :class:`InfeasibleError` instead of returning -1.

        Returns
        -------
        idx : ndarray of int, shape (N,)
        """
        X = as_points(points, self.nx, copy=False)
        tol = as_positive(tol, "tol", strict=False)
        if self.regions:
            index = self._cell_index(len(X)) if self._resolve(method) == "scan" else None
            if index is not None and tol <= index.margin:
                out = index.locate(self.locator("scan"), X, tol)
            else:
                out = self.locator(method).locate(X, tol)
        else:  # a search stopped before its first region: nothing is inside
            if method != "auto" and method not in LOCATORS:
                self._resolve(method)  # raises the usual error
            out = np.full(len(X), -1)
        if strict:
            _raise_if_outside(out)
        return out

    def _law_lookup_is_exact(self, method):
        # The tree's law-level shortcut needs the regions to cover the recorded feasible set.
        return self.status is EnumerationStatus.COMPLETE and self.feasible_set is not None \
            and self._resolve(method) == "tree"

    def evaluate_and_jacobian(self, points, *, method="auto", tol=1e-9, strict=False):
        """``u*(x)`` (N, nu) and ``∂u*/∂x`` (N, nu, nx) from one point location; NaN outside.

        On a ``CLIPPED`` partition ``u`` is the region's law clipped to :attr:`input_bounds`,
        and the rows of ``∂u*/∂x`` of the inputs clipped are zero.

        With the tree on a complete partition the location stops at the *law*: where all
        regions a leaf of the tree may contain share one law, no region test is needed, only
        the test against the feasible set, on the rows that leaf needs (its single region's,
        or those its regions touch: :meth:`BinarySearchTree.domain_rows`); points near
        a hyperplane of their search path still get the region :meth:`locate` gives.  The
        first such call of at least ``lookup.GRID_MIN_STATES`` points in up to
        ``lookup.GRID_MAX_DIM`` dimensions builds a :class:`empc.lookup.LawGrid` in front of
        the tree, once: a point in a cell that proves its law is tested only against the
        feasible set's rows that cross the cell, with no descent.

        Parameters
        ----------
        points : array_like, shape (N, nx)
        method, tol, strict
            As for :meth:`locate`.
        """
        return self._laws_at(points, method, tol, strict, want_u=True, want_J=True)

    def _laws_at(self, points, method, tol, strict, want_u, want_J):
        """``(u, J)`` as :meth:`evaluate_and_jacobian` gives them; an output not wanted is None
        (its compiled loop skips it)."""
        X = np.ascontiguousarray(as_points(points, self.nx, copy=False), dtype=float)
        clip = self.input_bounds is not None
        need_u = want_u or clip  # the clipped inputs' gradient rows need u
        u = np.empty((len(X) if need_u else 0, self.nu))
        J = np.empty((len(X) if want_J else 0, self.nu, self.nx))
        if not self.regions:
            self.locate(X, method=method, tol=tol, strict=strict)
            u[:], J[:] = np.nan, np.nan
        elif self._law_lookup_is_exact(method):
            tol = as_positive(tol, "tol", strict=False)
            law = self.locator("tree").evaluate_laws(X, tol, self._tree_domain, self.law_ids,
                                                     *self._distinct_laws, u, J, grid=self._law_grid(len(X)))
            if strict:
                _raise_if_outside(law)
        else:
            idx = self.locate(X, method=method, tol=tol, strict=strict)
            law = np.where(idx >= 0, self.law_ids[np.maximum(idx, 0)], -1)
            _locate.apply_laws(X, law, *self._distinct_laws, u, J, need_u, want_J)
        if clip:
            lb, ub = self.input_bounds
            if want_J:  # a clipped input is constant there: its row of the gradient is zero
                J[(u < lb) | (u > ub)] = 0.0
            np.clip(u, lb, ub, out=u)
        return (u if want_u else None), (J if want_J else None)

    def evaluate(self, points, *, method="auto", tol=1e-9, strict=False):
        """Explicit input law ``u*(x)``, shape ``(N, nu)``; NaN rows outside.

        Parameters
        ----------
        points : array_like, shape (N, nx)
        method, tol, strict
            As for :meth:`locate`.
        """
        return self._laws_at(points, method, tol, strict, want_u=True, want_J=False)[0]

    def jacobian(self, points, *, method="auto", tol=1e-9, strict=False):
        """Gradient ``∂u*/∂x`` (the region's ``K``), shape ``(N, nu, nx)``; NaN outside.

        Parameters
        ----------
        points : array_like, shape (N, nx)
        method, tol, strict
            As for :meth:`locate`.
        """
        return self._laws_at(points, method, tol, strict, want_u=False, want_J=True)[1]

    def value(self, points, **kwargs):
        """Value function ``V*(x)``, shape ``(N,)``; NaN outside.

        Parameters
        ----------
        points : array_like, shape (N, nx)
        **kwargs
            ``method``, ``tol`` and ``strict``, as for :meth:`locate`.

        Raises
        ------
        InvalidValueError
            On a partition of :meth:`merged` or :meth:`clipped` regions: ``V`` is not unique
            (not even quadratic) on a merged region.
        """
        if self.kind is not PartitionKind.OPTIMIZER:
            raise InvalidValueError(f"value: the regions of a {self.kind.value} partition hold the input law "
                                    "only; evaluate the value function on the partition it was reduced from")
        X = np.ascontiguousarray(as_points(points, self.nx, copy=False), dtype=float)
        idx = self.locate(X, **kwargs)
        if not self.regions:
            return np.full(len(X), np.nan)
        P, q, r = self._values
        V = np.empty(len(X))
        _locate.apply_values(X, idx, P, q, r, V)
        return V

    def verify(self, n=10_000, rng=None, **kwargs):
        """Check the partition against the online QP at ``n`` sampled states (holes, overlaps, errors).

        Parameters
        ----------
        n : int
            Number of uniform draws around the domain (each region's interior point is added).
        rng : numpy.random.Generator, optional
            ``None`` uses ``np.random.default_rng(0)``.
        **kwargs
            ``margin``, ``atol``, ``tol``, ``overlap_margin``, ``boundary_tol``, ``feas_tol``:
            see :func:`empc.verification.verify`, which says exactly what is counted.

        Returns
        -------
        VerificationReport
        """
        from .verification import verify

        return verify(self, n, rng, **kwargs)

    def merged(self, *, tol=1e-9):
        """The same input law on fewer regions: neighbours that share a law, merged where their
        union is convex (greedily, as MPT3's ``simplify``).

        Parameters
        ----------
        tol : float
            Distance tolerance of the convexity test; see :func:`empc.merging.merged`.

        Returns
        -------
        Partition
            Of kind ``INPUT_LAW`` (``CLIPPED`` if this one is).
        """
        from .merging import merged

        return merged(self, tol=tol)

    def clipped(self, *, tol=1e-9):
        """Saturated regions merged into neighbours whose law, clipped to the input box, is
        theirs (as ParametricDAQP's clipping); regions of one law merged as by :meth:`merged`.

        Parameters
        ----------
        tol : float
            Tolerance of the convexity test and the law comparisons; see
            :func:`empc.merging.clipped`.

        Returns
        -------
        Partition
            Of kind ``CLIPPED``: :meth:`evaluate` clips to :attr:`input_bounds`.
        """
        from .merging import clipped

        return clipped(self, tol=tol)

    def slice(self, fixed, *, tol=1e-9):
        """The regions cut by the plane of fixed states, as polytopes in the free states.

        Parameters
        ----------
        fixed : dict of int to float
            0-based state indices and their values, e.g. ``{2: 0.5}`` for ``x[2] = 0.5``; at
            least one state stays free.
        tol : float
            A region's section counts when it holds a ball of radius above ``tol``.

        Returns
        -------
        PartitionSlice
            The free states, the indices of the regions cut, their sections (exact polytopes
            of dimension ``nx - len(fixed)``), the domain's section and ``lift`` from the
            section's coordinates to full states; see :mod:`empc.slicing`.

        Raises
        ------
        InvalidValueError
            If the plane misses the feasible set, or a value or index is out of range.
        ArgumentError, DimensionError
            If ``fixed`` is not a dict of integer indices to real numbers, or fixes every state.
        """
        from .slicing import partition_slice

        return partition_slice(self, fixed, tol=tol)

    def save(self, path):
        """Write the partition and its problem to a versioned ``.npz`` file (see :mod:`empc.io`)."""
        from .io import save_partition

        save_partition(self, path)

    @classmethod
    def load(cls, path, *, tol=1e-6):
        """Read a partition written by :meth:`save` (see :func:`empc.io.load_partition`).

        Parameters
        ----------
        path : str or os.PathLike
        tol : float
            Relative tolerance of the consistency checks of each region's law and ball.

        Raises
        ------
        FileFormatError
            If the file is malformed, damaged, edited or of another format or version.
        OSError
            If ``path`` cannot be opened (:class:`FileNotFoundError` if it does not exist).
        """
        from .io import load_partition

        return load_partition(path, tol=tol)

    def to_c(self, directory, name="empc_law", dtype="double", clip=True, *, tol=None):
        """Write the law as a self-contained C99 header and source, ``<name>.h`` and ``<name>.c``.

        ``int <name>_evaluate(const T x[nx], T u[nu])`` returns the law's index
        (:attr:`law_ids`) or -1 outside the feasible set (``u`` untouched); see
        :mod:`empc.codegen` for the search tree, the tables and the tie-breaking.

        Parameters
        ----------
        directory : str or os.PathLike
        name : str
            C identifier prefixing every symbol.
        dtype : {"double", "float"}
        clip : bool
            Clamp ``u`` to the box bounds of the input set ``U``.
        tol : float, optional
            See :func:`empc.codegen.partition_to_c`.

        Returns
        -------
        CCodeReport
            The paths, table bytes, tree depth and worst-case multiply-adds.
        """
        from .codegen import partition_to_c

        return partition_to_c(self, directory, name=name, dtype=dtype, clip=clip, tol=tol)

    def __repr__(self):
        return f"Partition(n_regions={len(self.regions)}, n_laws={self.n_laws}, status={self.status.value})"
