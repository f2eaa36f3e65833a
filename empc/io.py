"""Versioned, portable files for partitions (``.npz``, no pickle).

The file holds the mpQP (so a loaded partition can still be checked against the online QP)
and every region's data, flattened into plain float64 / int64 arrays with offsets.  Loading
validates the marker, the version, every key and every shape; anything else is a
:class:`~empc.FileFormatError`.  A round trip is bit-exact.
"""

import json
import zipfile

import numpy as np

from ._validation import readonly
from .exceptions import DimensionError, FileFormatError
from .mpqp import MPQP, ConstraintLabel
from .partition import EnumerationStatus, FacetSource, Partition, Region
from .polytope import Polytope

__all__ = ["save_partition", "load_partition", "FORMAT", "VERSION"]

FORMAT = "empc.Partition"
VERSION = 1
_LABEL_KINDS = ("row", "input", "state", "terminal")
_SOURCE_KINDS = ("primal", "dual", "domain", "parameter", "degenerate")


def save_partition(part, path):
    """Write ``part`` to ``path`` (``.npz``; numpy appends the suffix if missing)."""
    q = part.mpqp
    regs = part.regions
    sources = [s for r in regs for srcs in r.facet_sources for s in srcs]
    data = dict(
        format=np.array(FORMAT), version=np.array(VERSION),
        status=np.array(part.status.value), stats=np.array(json.dumps(part.stats)),
        H=q.H, F=q.F, G=q.G, w=q.w, S=q.S, c=q.c, Y=q.Y, nu=np.array(q.nu),
        has_domain=np.array(q.domain is not None),
        domain_A=q.domain.A if q.domain is not None else np.zeros((0, q.nx)),
        domain_b=q.domain.b if q.domain is not None else np.zeros(0),
        has_feasible_set=np.array(part.feasible_set is not None),
        feasible_A=part.feasible_set.A if part.feasible_set is not None else np.zeros((0, q.nx)),
        feasible_b=part.feasible_set.b if part.feasible_set is not None else np.zeros(0),
        label_kind=np.array([_LABEL_KINDS.index(lab.kind) for lab in q.labels], dtype=np.int64),
        label_step=np.array([lab.step for lab in q.labels], dtype=np.int64),
        label_row=np.array([lab.row for lab in q.labels], dtype=np.int64),
        n_rows=np.array([r.polytope.n_constraints for r in regs], dtype=np.int64),
        poly_A=np.vstack([r.polytope.A for r in regs]),
        poly_b=np.concatenate([r.polytope.b for r in regs]),
        n_active=np.array([len(r.active_set) for r in regs], dtype=np.int64),
        active=np.array([i for r in regs for i in r.active_set], dtype=np.int64),
        Z=np.stack([r.Z for r in regs]), z0=np.stack([r.z0 for r in regs]),
        L=np.vstack([r.L for r in regs]).reshape(-1, q.nx), l=np.concatenate([r.l for r in regs]),
        P=np.stack([r.P for r in regs]), q=np.stack([r.q for r in regs]),
        r=np.array([r.r for r in regs]),
        interior=np.stack([r.interior_point for r in regs]), radius=np.array([r.radius for r in regs]),
        degenerate=np.array([r.degenerate for r in regs]),
        n_sources=np.array([len(s) for r in regs for s in r.facet_sources], dtype=np.int64),
        source_kind=np.array([_SOURCE_KINDS.index(s.kind) for s in sources], dtype=np.int64),
        source_index=np.array([s.index for s in sources], dtype=np.int64),
    )
    np.savez(path, **data)


def _split(flat, counts):
    return np.split(flat, np.cumsum(counts)[:-1]) if len(counts) else []


def load_partition(path):
    """Read a partition written by :func:`save_partition`.

    Raises
    ------
    FileFormatError
        If the file is missing, not an npz archive, truncated, of a foreign format, of an
        unknown version, or inconsistent.
    """
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise FileFormatError(f"{path} is not a readable .npz archive: {exc}") from exc
    if "format" not in data or data["format"].shape != () or str(data["format"]) != FORMAT:
        raise FileFormatError(f"{path} is not an {FORMAT} file")
    version = int(data["version"]) if "version" in data else None
    if version != VERSION:
        raise FileFormatError(f"{path} has format version {version}; this empc reads version {VERSION}")
    try:
        return _build(data)
    except KeyError as exc:
        raise FileFormatError(f"{path} lacks the entry {exc}") from exc
    except (DimensionError, ValueError, IndexError, TypeError) as exc:
        raise FileFormatError(f"{path} is inconsistent: {exc}") from exc


def _build(d):
    nx = d["F"].shape[1]
    domain = Polytope(d["domain_A"], d["domain_b"]) if bool(d["has_domain"]) else None
    labels = [ConstraintLabel(_LABEL_KINDS[k], int(s), int(r))
              for k, s, r in zip(d["label_kind"], d["label_step"], d["label_row"])]
    q = MPQP(d["H"], d["F"], d["G"], d["w"], d["S"], c=d["c"], domain=domain, nu=int(d["nu"]), Y=d["Y"],
             labels=labels)
    n_rows, n_active = d["n_rows"], d["n_active"]
    R = len(n_rows)
    if d["poly_A"].shape != (n_rows.sum(), nx) or d["Z"].shape != (R, q.nz, nx) or len(d["n_sources"]) != n_rows.sum():
        raise ValueError("region arrays do not match their counts")
    for key, shape in dict(z0=(R, q.nz), P=(R, nx, nx), q=(R, nx), r=(R,), interior=(R, nx), radius=(R,),
                           degenerate=(R,), L=(n_active.sum(), nx), l=(n_active.sum(),)).items():
        if d[key].shape != shape:
            raise ValueError(f"{key} has shape {d[key].shape}, expected {shape}")
    for key in ("poly_A", "poly_b", "Z", "z0", "L", "l", "P", "q", "r", "interior", "radius"):
        if not np.all(np.isfinite(d[key])):
            raise ValueError(f"{key} contains NaN or inf")
    sources = [FacetSource(_SOURCE_KINDS[k], int(i)) for k, i in zip(d["source_kind"], d["source_index"])]
    src_per_row = [tuple(sources[a:b]) for a, b in zip(np.r_[0, np.cumsum(d["n_sources"])[:-1]],
                                                       np.cumsum(d["n_sources"]))]
    row_src = _split(np.arange(len(src_per_row)), n_rows)
    regions = []
    for i, (A, b, act, L, l, rows) in enumerate(zip(_split(d["poly_A"], n_rows), _split(d["poly_b"], n_rows),
                                                     _split(d["active"], n_active), _split(d["L"], n_active),
                                                     _split(d["l"], n_active), row_src)):
        regions.append(Region(
            polytope=Polytope(A, b), active_set=tuple(int(a) for a in act),
            Z=readonly(d["Z"][i]), z0=readonly(d["z0"][i]), L=readonly(L), l=readonly(l), P=readonly(d["P"][i]), q=readonly(d["q"][i]),
            r=float(d["r"][i]), interior_point=readonly(d["interior"][i]), radius=float(d["radius"][i]),
            facet_sources=tuple(src_per_row[j] for j in rows), degenerate=bool(d["degenerate"][i]), nu=q.nu))
    feasible = Polytope(d["feasible_A"], d["feasible_b"]) if bool(d["has_feasible_set"]) else None
    return Partition(tuple(regions), q, EnumerationStatus(str(d["status"])), json.loads(str(d["stats"])), feasible)
