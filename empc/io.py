"""Versioned, portable files for partitions (``.npz``, no pickle, with a checksum).

The file holds the mpQP (so a loaded partition can still be checked against the online QP)
and every region's data, flattened into plain float64 / int64 / bool arrays with counts.  The
columns of the regions follow ``dataclasses.fields(Region)`` through :data:`REGION_LAYOUT`, one
entry per field.  A round trip is bit-exact.

Loading trusts nothing: every ``.npy`` header is checked against the bytes stored before
anything is allocated (:mod:`empc._npz`), then the marker, the version, the SHA-256 checksum
of the arrays, every key, dtype and shape, every count and index range, and finally that each
region's Chebyshev ball lies in its polytope and its laws are the KKT point of the mpQP at the
ball's centre (what :class:`Region` promises).  A partition of merged or clipped regions
(:class:`~empc.PartitionKind` ``INPUT_LAW``, ``CLIPPED``) holds the input law only: there the
other laws must be NaN or empty, and the input law (clipped, for ``CLIPPED``) must equal the
online QP's input at each centre.  Whatever fails is a
:class:`~empc.FileFormatError`: a damaged or edited file is refused, never loaded as a
different controller.
"""

import json
from dataclasses import fields
from typing import Callable, NamedTuple

import numpy as np

from ._npz import CHECKSUM_KEY, checksum, read_npz, write_npz
from ._validation import as_positive, read_only_view
from .exceptions import DimensionError, FileFormatError, InfeasibleError
from .mpqp import MPQP, ConstraintLabel, LabelKind
from .partition import EnumerationStatus, FacetKind, FacetSource, Partition, PartitionKind, Region
from .polytope import Polytope

__all__ = ["save_partition", "load_partition", "FORMAT", "VERSION", "REGION_LAYOUT"]

FORMAT = "empc.Partition"
#: 2 added the checksum and named the region columns after the fields of :class:`Region`; 3 the
#: partition's kind and a clipped partition's input bounds (a version 2 file is read as an
#: ``OPTIMIZER`` partition).
VERSION = 3
# The codes written for the kinds: positions in these tuples, part of the format (append only).
_LABEL_KINDS = (LabelKind.ROW, LabelKind.INPUT, LabelKind.STATE, LabelKind.TERMINAL)
_FACET_KINDS = (FacetKind.PRIMAL, FacetKind.DUAL, FacetKind.DOMAIN, FacetKind.PARAMETER, FacetKind.DEGENERATE)
_FLOAT, _INT, _BOOL, _TEXT = np.dtype(np.float64), np.dtype(np.int64), np.dtype(bool), np.dtype(str)


class Column(NamedTuple):
    """One array of the file.

    Attributes
    ----------
    dtype : numpy.dtype
        A unicode dtype stands for a string of any length.
    shape : tuple of str
        Names of its dimensions (see :func:`_dimensions`).  For a region column the first
        says how many rows each region owns: ``"R"`` one, ``"rows"`` its facets, ``"active"``
        its active constraints, ``"sources"`` the sources of its facets.
    block : callable, optional
        ``Region -> array_like``: the region's rows (region columns only).
    """

    dtype: object
    shape: tuple
    block: Callable = None


def _array(name, shape):
    """A float array field of :class:`Region`, stored as the column ``name``."""
    return ({name: Column(_FLOAT, shape, lambda r: getattr(r, name))},
            lambda blocks, q: read_only_view(blocks[name]))


def _scalar(name, dtype, cast):
    """A number field of :class:`Region`, one per region, rebuilt by ``cast``."""
    return ({name: Column(dtype, ("R",), lambda r: getattr(r, name))},
            lambda blocks, q: cast(blocks[name]))


def _source_codes(region):
    return [_FACET_KINDS.index(s.kind) for srcs in region.facet_sources for s in srcs]


# Each field of Region: its columns, and how to rebuild the field from one region's blocks
# (a dict key -> rows; a one-row block arrives as that row) and the mpQP.
REGION_LAYOUT = {
    "polytope": ({"n_rows": Column(_INT, ("R",), lambda r: r.polytope.n_constraints),
                  "polytope_A": Column(_FLOAT, ("rows", "nx"), lambda r: r.polytope.A),
                  "polytope_b": Column(_FLOAT, ("rows",), lambda r: r.polytope.b)},
                 lambda blocks, q: Polytope(blocks["polytope_A"], blocks["polytope_b"])),
    "active_set": ({"n_active": Column(_INT, ("R",), lambda r: len(r.active_set)),
                    "active_set": Column(_INT, ("active",), lambda r: r.active_set)},
                   lambda blocks, q: tuple(int(i) for i in blocks["active_set"])),
    "Z": _array("Z", ("R", "nz", "nx")),
    "z0": _array("z0", ("R", "nz")),
    "L": _array("L", ("active", "nx")),
    "l": _array("l", ("active",)),
    "P": _array("P", ("R", "nx", "nx")),
    "q": _array("q", ("R", "nx")),
    "r": _scalar("r", _FLOAT, float),
    "interior_point": _array("interior_point", ("R", "nx")),
    "radius": _scalar("radius", _FLOAT, float),
    "facet_sources": ({"n_sources": Column(_INT, ("rows",), lambda r: [len(s) for s in r.facet_sources]),
                       "facet_kind": Column(_INT, ("sources",), _source_codes),
                       "facet_index": Column(_INT, ("sources",),
                                             lambda r: [s.index for srcs in r.facet_sources for s in srcs])},
                      lambda blocks, q: _facet_sources(blocks["n_sources"], blocks["facet_kind"],
                                                       blocks["facet_index"])),
    "degenerate": _scalar("degenerate", _BOOL, bool),
    "nu": ({}, lambda blocks, q: q.nu),  # the mpQP's
}

_HEADER = {"format": Column(_TEXT, ()), "version": Column(_INT, ()), CHECKSUM_KEY: Column(_TEXT, ())}
_PROBLEM = {
    "H": Column(_FLOAT, ("nz", "nz")), "F": Column(_FLOAT, ("nz", "nx")), "G": Column(_FLOAT, ("m", "nz")),
    "w": Column(_FLOAT, ("m",)), "S": Column(_FLOAT, ("m", "nx")), "c": Column(_FLOAT, ("nz",)),
    "Y": Column(_FLOAT, ("nx", "nx")), "nu": Column(_INT, ()),
    "has_domain": Column(_BOOL, ()), "domain_A": Column(_FLOAT, ("dom", "nx")), "domain_b": Column(_FLOAT, ("dom",)),
    "label_kind": Column(_INT, ("m",)), "label_step": Column(_INT, ("m",)), "label_row": Column(_INT, ("m",)),
    "status": Column(_TEXT, ()), "stats": Column(_TEXT, ()),
    "has_feasible_set": Column(_BOOL, ()), "feasible_A": Column(_FLOAT, ("feas", "nx")),
    "feasible_b": Column(_FLOAT, ("feas",)),
}
#: New in version 3: the kind, and the input bounds ``(nu,)`` of a CLIPPED partition (else empty).
_REDUCTION = {"kind": Column(_TEXT, ()), "input_lb": Column(_FLOAT, ("clip",)), "input_ub": Column(_FLOAT, ("clip",))}
_VERSION_2_DEFAULTS = {"kind": np.array(PartitionKind.OPTIMIZER.value), "input_lb": np.zeros(0),
                       "input_ub": np.zeros(0)}
#: Float columns that are not stored (NaN) in a partition that holds the input law only, and
#: ``(column, first entry)`` of those stored from ``nu`` on.
_NOT_STORED = ("P", "q", "r")
_STORED_TO_NU = ("Z", "z0")


def _region_columns():
    """Every region column, in the order of ``fields(Region)``."""
    return {key: col for f in fields(Region) for key, col in REGION_LAYOUT[f.name][0].items()}


def _facet_sources(n_sources, kinds, indices):
    """One region's facet sources: a tuple per facet of ``n_sources[f]`` FacetSource."""
    ends = np.cumsum(n_sources)
    return tuple(tuple(FacetSource(_FACET_KINDS[k], int(i)) for k, i in zip(kinds[a:b], indices[a:b]))
                 for a, b in zip(ends - n_sources, ends))


def _stack(blocks, col, tail):
    """The column ``col`` of the file: the regions' blocks of rows, concatenated."""
    rows = [np.asarray(b, dtype=col.dtype).reshape((-1, *tail)) for b in blocks]
    return np.concatenate(rows) if rows else np.zeros((0, *tail), dtype=col.dtype)


def save_partition(part, path):
    """Write ``part`` to ``path`` (``.npz``; numpy appends the suffix if missing).

    Parameters
    ----------
    part : Partition
    path : str or os.PathLike
    """
    q = part.mpqp
    dims = dict(nx=q.nx, nz=q.nz)
    data = dict(
        format=np.array(FORMAT), version=np.array(VERSION, dtype=np.int64),
        status=np.array(part.status.value), stats=np.array(json.dumps(part.stats)),
        H=q.H, F=q.F, G=q.G, w=q.w, S=q.S, c=q.c, Y=q.Y, nu=np.array(q.nu, dtype=np.int64),
        has_domain=np.array(q.domain is not None),
        domain_A=q.domain.A if q.domain is not None else np.zeros((0, q.nx)),
        domain_b=q.domain.b if q.domain is not None else np.zeros(0),
        has_feasible_set=np.array(part.feasible_set is not None),
        feasible_A=part.feasible_set.A if part.feasible_set is not None else np.zeros((0, q.nx)),
        feasible_b=part.feasible_set.b if part.feasible_set is not None else np.zeros(0),
        label_kind=np.array([_LABEL_KINDS.index(lab.kind) for lab in q.labels], dtype=np.int64),
        label_step=np.array([lab.step for lab in q.labels], dtype=np.int64),
        label_row=np.array([lab.row for lab in q.labels], dtype=np.int64),
        kind=np.array(part.kind.value),
        input_lb=part.input_bounds[0] if part.input_bounds is not None else np.zeros(0),
        input_ub=part.input_bounds[1] if part.input_bounds is not None else np.zeros(0),
    )
    for key, col in _region_columns().items():
        data[key] = _stack([col.block(r) for r in part.regions], col, tuple(dims[d] for d in col.shape[1:]))
    write_npz(path, data)


def load_partition(path, *, tol=1e-6):
    """Read a partition written by :func:`save_partition`.

    Parameters
    ----------
    path : str or os.PathLike
    tol : float
        Relative tolerance of the consistency checks: each region's Chebyshev ball must lie in
        its polytope, and its laws (``z``, ``λ``, ``V``) satisfy the KKT conditions of the
        mpQP at the ball's centre, to ``tol`` times the scale of the terms involved.  In a
        merged or clipped partition the input law at each centre must be the online QP's
        input (one QP per region, about 1 ms each), to ``tol`` times ``1 + |u| + |K||x| + |k|``.

    Returns
    -------
    Partition

    Raises
    ------
    FileFormatError
        If the file is not an npz archive, is truncated, damaged (its checksum does not match)
        or edited, of a foreign format or another version, or inconsistent in any count,
        index, shape, dtype or region.
    OSError
        If ``path`` cannot be opened (:class:`FileNotFoundError` if it does not exist): the
        error is about the path, not the content of a file.
    """
    tol = as_positive(tol, "tol")
    d = read_npz(path)
    fmt = d.get("format")
    if fmt is None or fmt.shape != () or fmt.dtype.kind != "U" or str(fmt) != FORMAT:
        raise FileFormatError(f"{path} is not an {FORMAT} file")
    version = d.get("version")
    if version is None or version.shape != () or version.dtype.kind not in "iu":
        raise FileFormatError(f"{path} has no integer format version (got {version!r})")
    if int(version) not in (2, VERSION):
        raise FileFormatError(f"{path} has format version {int(version)}; this empc reads version {VERSION} only"
                              + (" (version 1 had no checksum: solve and save again)" if int(version) == 1 else ""))
    try:
        _check_columns(d, int(version))
        if str(d[CHECKSUM_KEY]) != checksum(d):
            raise ValueError("its checksum does not match its arrays: the file is damaged or was edited")
        if int(version) == 2:
            d = {**d, **_VERSION_2_DEFAULTS}
        dims = _dimensions(d)
        _check_ranges(d, dims)
        q = _problem(d)
        _check_regions(d, q, tol)
        part = _build(d, q)
    except (DimensionError, ValueError, RecursionError) as exc:  # RecursionError: JSON nested too deep
        raise FileFormatError(f"{path} is inconsistent: {exc}") from exc
    return part


def _check_columns(d, version):
    """Every key present and no other, each of its dtype and number of dimensions."""
    layout = {**_HEADER, **_PROBLEM, **(_REDUCTION if version >= 3 else {}), **_region_columns()}
    if set(d) != set(layout):
        missing, extra = sorted(set(layout) - set(d)), sorted(set(d) - set(layout))
        raise ValueError(f"it lacks the entries {missing} and has the unknown entries {extra}")
    for key, col in layout.items():
        arr = d[key]
        ok = arr.dtype.kind == "U" if col.dtype.kind == "U" else arr.dtype.newbyteorder("=") == col.dtype
        if not ok or arr.ndim != len(col.shape):
            raise ValueError(f"{key} is a {arr.ndim}-d array of {arr.dtype}, "
                             f"expected {len(col.shape)}-d of {'str' if col.dtype.kind == 'U' else col.dtype}")


def _dimensions(d):
    """The sizes the shapes are named by, after checking the counts and every shape."""
    dims = dict(nz=d["H"].shape[0], nx=d["F"].shape[1], m=d["G"].shape[0], dom=d["domain_A"].shape[0],
                feas=d["feasible_A"].shape[0], R=len(d["n_rows"]), clip=len(d["input_lb"]))
    # At least one facet per region and one source per facet; each count at most its column's
    # length, so that their sums cannot overflow.
    for count, dim, column, least in (("n_rows", "rows", "polytope_b", 1), ("n_active", "active", "active_set", 0),
                                      ("n_sources", "sources", "facet_kind", 1)):
        c = d[count]
        if np.any(c < least) or np.any(c > len(d[column])):
            raise ValueError(f"{count} must hold counts in [{least}, {len(d[column])}]")
        dims[dim] = int(c.sum())
    for key, col in {**_HEADER, **_PROBLEM, **_REDUCTION, **_region_columns()}.items():
        expected = tuple(dims[n] for n in col.shape)
        if d[key].shape != expected:
            raise ValueError(f"{key} has shape {d[key].shape}, expected {expected} from the counts")
    return dims


def _check_ranges(d, dims):
    """Every index in its range, every flag matching its data, every number finite."""
    m = dims["m"]
    if not 1 <= int(d["nu"]) <= dims["nz"]:
        raise ValueError(f"nu={int(d['nu'])} is outside [1, nz={dims['nz']}]")
    _check_kind(d, dims)
    reduced = str(d["kind"]) != PartitionKind.OPTIMIZER.value
    for key, col in {**_PROBLEM, **_region_columns()}.items():
        if col.dtype != _FLOAT or (reduced and key in _NOT_STORED + _STORED_TO_NU):
            continue
        if not np.all(np.isfinite(d[key])):
            raise ValueError(f"{key} contains NaN or inf")
    for flag, dim in (("has_domain", "dom"), ("has_feasible_set", "feas")):
        if not bool(d[flag]) and dims[dim]:
            raise ValueError(f"{flag} is False but the file holds {dims[dim]} rows of that set")
    _check_index(d["label_kind"], 0, len(_LABEL_KINDS), "label_kind")
    _check_index(d["label_step"], -1, None, "label_step")
    _check_index(d["label_row"], 0, None, "label_row")
    _check_index(d["facet_kind"], 0, len(_FACET_KINDS), "facet_kind")
    kind, index = d["facet_kind"], d["facet_index"]
    code = {k: _FACET_KINDS.index(k) for k in FacetKind}
    for k, lo, hi in ((FacetKind.PRIMAL, 0, m), (FacetKind.DUAL, 0, m), (FacetKind.PARAMETER, 0, m),
                      (FacetKind.DOMAIN, 0, dims["dom"]), (FacetKind.DEGENERATE, -1, 0)):
        _check_index(index[kind == code[k]], lo, hi, f"facet_index of {k.value} facets")
    _check_index(d["active_set"], 0, m, "active_set")
    region_of = np.repeat(np.arange(dims["R"]), d["n_active"])
    if np.any(np.diff(d["active_set"])[region_of[1:] == region_of[:-1]] <= 0):
        raise ValueError("active_set must be sorted and without repeats within each region")
    if not np.all(d["radius"] > 0):
        raise ValueError("radius must be positive (regions are full-dimensional)")
    if str(d["status"]) not in {s.value for s in EnumerationStatus}:
        raise ValueError(f"status {str(d['status'])!r} is not an EnumerationStatus")
    if not isinstance(json.loads(str(d["stats"])), dict):
        raise ValueError("stats must be a JSON object")


def _check_kind(d, dims):
    """A known kind; for one holding the input law only, NaN where nothing is stored, no active
    set, and input bounds exactly for CLIPPED."""
    kinds = {k.value: k for k in PartitionKind}
    if str(d["kind"]) not in kinds:
        raise ValueError(f"kind {str(d['kind'])!r} is not a PartitionKind")
    kind, nu = kinds[str(d["kind"])], int(d["nu"])
    if dims["clip"] != (nu if kind is PartitionKind.CLIPPED else 0):
        raise ValueError(f"a {kind.value} partition holds input bounds for "
                         f"{nu if kind is PartitionKind.CLIPPED else 0} inputs, this file for {dims['clip']}")
    lb, ub = d["input_lb"], d["input_ub"]
    if np.isnan(lb).any() or np.isnan(ub).any() or np.any(lb > ub) or np.any(lb == np.inf) or np.any(ub == -np.inf):
        raise ValueError("input_lb, input_ub must be bounds lb <= ub, not NaN, lb < inf, ub > -inf")
    if kind is PartitionKind.OPTIMIZER:
        return
    for key in _NOT_STORED:
        if not np.isnan(d[key]).all():
            raise ValueError(f"{key} must be NaN in a {kind.value} partition (it holds the input law only)")
    for key in _STORED_TO_NU:
        if not (np.isfinite(d[key][:, :nu]).all() and np.isnan(d[key][:, nu:]).all()):
            raise ValueError(f"{key} must be finite in its first nu rows and NaN after them in a {kind.value} "
                             "partition")
    if len(d["active_set"]) or d["degenerate"].any():
        raise ValueError(f"the regions of a {kind.value} partition have no active set and are not degenerate")


def _check_index(values, lo, hi, name):
    """``lo <= values < hi`` (no upper bound if ``hi`` is None)."""
    if np.any(values < lo) or (hi is not None and np.any(values >= hi)):
        raise ValueError(f"{name} must lie in [{lo}, {'∞' if hi is None else hi})")


def _split(arr, counts):
    """``arr`` cut into consecutive blocks of ``counts[i]`` rows."""
    return np.split(arr, np.cumsum(counts)[:-1]) if len(counts) else []


def _blocks(arr, col, d):
    """A region column cut into one block per region (a one-row block as that row)."""
    first = col.shape[0]
    if first == "R":
        return list(arr)
    if first == "sources":
        return _split(arr, [int(c.sum()) for c in _split(d["n_sources"], d["n_rows"])])
    return _split(arr, d[{"rows": "n_rows", "active": "n_active"}[first]])


def _problem(d):
    domain = Polytope(d["domain_A"], d["domain_b"]) if bool(d["has_domain"]) else None
    labels = [ConstraintLabel(_LABEL_KINDS[k], int(s), int(r))
              for k, s, r in zip(d["label_kind"], d["label_step"], d["label_row"])]
    return MPQP(d["H"], d["F"], d["G"], d["w"], d["S"], c=d["c"], domain=domain, nu=int(d["nu"]), Y=d["Y"],
                labels=labels)


def _build(d, q):
    blocks = {key: _blocks(d[key], col, d) for key, col in _region_columns().items()}
    regions = []
    for i in range(len(d["n_rows"])):
        values = {}
        for f in fields(Region):
            columns, rebuild = REGION_LAYOUT[f.name]
            values[f.name] = rebuild({key: blocks[key][i] for key in columns}, q)
        regions.append(Region(**values))
    feasible = Polytope(d["feasible_A"], d["feasible_b"]) if bool(d["has_feasible_set"]) else None
    kind = PartitionKind(str(d["kind"]))
    bounds = (read_only_view(d["input_lb"]), read_only_view(d["input_ub"])) if kind is PartitionKind.CLIPPED else None
    return Partition(tuple(regions), q, EnumerationStatus(str(d["status"])), json.loads(str(d["stats"])), feasible,
                     kind=kind, input_bounds=bounds)


def _check_regions(d, q, tol):
    """Each region's ball inside its polytope, and its laws the KKT point at the ball's centre
    (for a partition of the input law only: that law the online QP's input there).

    At the centre ``x`` the law's ``z`` must be feasible with its active rows tight, the
    multipliers ``λ`` make the Lagrangian stationary (and are non-negative unless the active
    set is degenerate), and ``V(x)`` is the QP's value: a file whose regions were swapped or
    re-cut, even with a recomputed checksum, fails here.  Each test is ``|residual| ≤ tol``
    times the sum of the absolute values of its terms (plus one).
    """
    H, F, G, w, S, c, Y = (d[k] for k in ("H", "F", "G", "w", "S", "c", "Y"))
    X, radius, n_rows, n_active = d["interior_point"], d["radius"], d["n_rows"], d["n_active"]
    absX = np.abs(X)
    # The ball: each facet row against its own region's centre and radius.
    row_region = np.repeat(np.arange(len(n_rows)), n_rows)
    A, b, rad = d["polytope_A"], d["polytope_b"], radius[row_region]
    gap = b - np.einsum("ij,ij->i", A, X[row_region])
    inside = gap >= rad - tol * (1.0 + np.abs(b) + np.einsum("ij,ij->i", np.abs(A), absX[row_region]) + rad)
    # The laws at the centres: z (R, nz), λ (n_active.sum(),), one row of G per active entry.
    z = np.einsum("rij,rj->ri", d["Z"], X) + d["z0"]
    act_region, act = np.repeat(np.arange(len(n_active)), n_active), d["active_set"]
    lam = np.einsum("ij,ij->i", d["L"], X[act_region]) + d["l"]
    slack = z @ G.T - w - X @ S.T
    slack_scale = 1.0 + np.abs(z) @ np.abs(G).T + np.abs(w) + absX @ np.abs(S).T
    tight = np.abs(slack[act_region, act]) <= tol * slack_scale[act_region, act]
    grad = z @ H.T + X @ F.T + c
    grad_scale = 1.0 + np.abs(z) @ np.abs(H).T + absX @ np.abs(F).T + np.abs(c)
    np.add.at(grad, act_region, G[act] * lam[:, None])
    np.add.at(grad_scale, act_region, np.abs(G[act] * lam[:, None]))
    lam_scale = np.ones(len(n_active))
    np.maximum.at(lam_scale, act_region, 1.0 + np.abs(lam))
    signed = (lam >= -tol * lam_scale[act_region]) | d["degenerate"][act_region]
    lin = X @ F.T + c
    quad_z, quad_x = 0.5 * np.einsum("ri,ij,rj->r", z, H, z), 0.5 * np.einsum("ri,ij,rj->r", X, Y, X)
    value = quad_z + np.einsum("ri,ri->r", lin, z) + quad_x
    value_scale = 1.0 + np.abs(quad_z) + np.einsum("ri,ri->r", np.abs(lin), np.abs(z)) + np.abs(quad_x)
    stored_terms = (0.5 * np.einsum("ri,rij,rj->r", X, d["P"], X), np.einsum("ri,ri->r", d["q"], X), d["r"])
    stored = sum(stored_terms)
    # the stored form's own rounding: on a sliver of random_mpc(8, nx=6, N=2) whose law has
    # |Z| = 9e4, its three terms are 7e12 for a value of 1.5e3
    value_scale = value_scale + sum(np.abs(t) for t in stored_terms)
    if not inside.all():
        raise ValueError(f"region {row_region[~inside][0]}: its Chebyshev ball does not lie in its polytope")
    if str(d["kind"]) != PartitionKind.OPTIMIZER.value:
        _check_input_laws(d, q, tol)
        return
    ok = ((slack <= tol * slack_scale).all(axis=1) & (np.abs(grad) <= tol * grad_scale).all(axis=1)
          & (np.abs(stored - value) <= tol * value_scale))
    ok &= np.bincount(act_region, weights=~(tight & signed), minlength=len(ok)) == 0
    if not ok.all():
        raise ValueError(f"region {np.flatnonzero(~ok)[0]}: its laws are not the solution of the problem "
                         "at its Chebyshev centre")


def _check_input_laws(d, q, tol):
    """The input law of each region (clipped to the stored bounds, if any) at its centre equals
    the online QP's ``u`` there, to ``tol`` times ``1 + |u| + |K||x| + |k|``."""
    X, nu = d["interior_point"], q.nu
    K, k = d["Z"][:, :nu], d["z0"][:, :nu]
    u = np.einsum("rij,rj->ri", K, X) + k
    scale = 1.0 + np.einsum("rij,rj->ri", np.abs(K), np.abs(X)) + np.abs(k)
    if len(d["input_lb"]):
        u = np.clip(u, d["input_lb"], d["input_ub"])
    for i, x in enumerate(X):
        try:
            u_qp = q.solve_at(x).u
        except InfeasibleError:
            raise ValueError(f"region {i}: the problem is infeasible at its Chebyshev centre") from None
        if np.any(np.abs(u[i] - u_qp) > tol * (scale[i] + np.abs(u_qp))):
            raise ValueError(f"region {i}: its input law is not the problem's solution at its Chebyshev centre")
