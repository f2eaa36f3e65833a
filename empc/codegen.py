"""C99 code generation for an explicit law: a search tree over unique hyperplanes, constant tables.

:func:`partition_to_c` writes ``<name>.h`` and ``<name>.c`` with

.. code-block:: c

    int <name>_evaluate(const T x[NX], T u[NU]);   /* T is double or float */
    extern const size_t <name>_table_bytes;        /* sizeof of every constant table */

The source includes only its header, which includes only ``<stddef.h>`` (for ``size_t``); it
allocates nothing and has no mutable state, so it is reentrant.  The evaluation

1. returns -1 for a non-finite ``x``;
2. on a complete partition, returns -1 when ``x`` lies more than ``tol`` outside a row of the
   feasible set (``Partition.feasible_set``, the rows ``Partition.evaluate`` tests);
3. descends the search tree of :meth:`Partition.locator` ``("tree")``: node ``i`` sends ``x``
   right when ``hᵢᵀx - βᵢ > 0`` (unit ``hᵢ``, one entry of a table of unique hyperplanes) and
   left otherwise, as the Python tree does; equal subtrees are stored once and a node whose
   children are equal is dropped;
4. at a leaf whose candidate regions share one law, takes that law.  At any other leaf (and
   at every leaf of a partition that is not complete, where the regions need not cover the
   feasible set) it tests the candidates' rows and takes the region ``x`` is most inside
   (smallest worst row, ties to the lowest region index, as :meth:`Partition.locate`);
   -1 if none holds ``x`` within ``tol``;
5. writes ``u = K (x - c) + u_c`` of that law, about a point ``c`` of one of its regions (which
   keeps float rounding small, see ``_centred_laws``), optionally clipped to the input bounds,
   and returns the law's index (``Partition.law_ids`` numbering).  On -1, ``u`` is untouched.

On a boundary between regions the law is continuous, so ``u`` agrees with
``Partition.evaluate`` to rounding there, but the returned index may be either law's.

The tables are written with round-trip precision (17 significant digits for double, 9 for
float).  Do not compile with ``-ffast-math``: the -1 for a non-finite ``x`` relies on IEEE NaN.
"""

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exceptions import ArgumentError, CodegenError, InvalidValueError
from . import merging
from ._hrep import quantize
from .partition import EnumerationStatus, PartitionKind

__all__ = ["CCodeReport", "partition_to_c", "input_bounds",
           # the building blocks of a C emitter, shared with learn.to_c
           "Tables", "check_dtype", "check_name", "clip_code", "default_tol", "domain_check", "finite_check",
           "header_text", "side_function", "unit_rows", "write_files"]

#: The scalar types the generated code can use, with their numpy dtype.
DTYPES = {"double": np.float64, "float": np.float32}

#: Bytes of the C index types (``int`` is checked at compile time to have at least 32 bits).
INDEX_BYTES = {"short": 2, "int": 4}

_C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum extern
float for goto if inline int long register restrict return short signed sizeof static struct
switch typedef union unsigned void volatile while _Bool _Complex _Imaginary""".split())


@dataclass(frozen=True)
class CCodeReport:
    """What :func:`partition_to_c` or :func:`learn.to_c` wrote.

    Attributes
    ----------
    header, source : pathlib.Path
        ``<name>.h`` and ``<name>.c``.
    name : str
        The prefix of every exported symbol (``<name>_evaluate``, ``<name>_table_bytes``).
    dtype : {"double", "float"}
    nx, nu : int
    table_bytes : int
        Bytes of all constant tables (``short`` 2, ``int`` 4, ``float`` 4, ``double`` 8 bytes);
        the compiled ``<name>_table_bytes`` holds the same number.
    depth : int
        Inner nodes on the longest root-to-leaf path of the search tree; for a net, the number
        of affine layers.
    multiply_adds : int
        Worst-case multiply-adds of one evaluation (feasible-set rows, tree nodes, region rows
        of the worst leaf, the law; or the net's layers).
    n_nodes, n_hyperplanes, n_laws : int
        Inner nodes and unique hyperplanes of the stored tree, laws in the table (0, 0, 0 for
        a net).
    """

    header: Path
    source: Path
    name: str
    dtype: str
    nx: int
    nu: int
    table_bytes: int
    depth: int
    multiply_adds: int
    n_nodes: int = 0
    n_hyperplanes: int = 0
    n_laws: int = 0


# --- helpers shared with learn.codegen -------------------------------------------------------

def check_name(name):
    """``name`` if it is a C identifier that can prefix the generated symbols, else raise."""
    if not isinstance(name, str):
        raise ArgumentError(f"name must be a str, got {type(name).__name__}")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name) or name in _C_KEYWORDS:
        raise InvalidValueError(f"name must be a C identifier starting with a letter (not a C keyword), got {name!r}")
    return name


def check_dtype(dtype):
    """``dtype`` if it is ``"double"`` or ``"float"``, else raise."""
    if not isinstance(dtype, str) or dtype not in DTYPES:
        raise InvalidValueError(f"dtype must be one of {sorted(DTYPES)}, got {dtype!r}")
    return dtype


def default_tol(tol, dtype, nx, scale):
    """The row tolerance: ``tol`` if given, else 1e-9 (double) or the rounding of a float row.

    A float row ``hᵀx - β`` with unit ``h`` and ``|x|, |β| ≲ scale`` carries a rounding error up
    to about ``(nx + 1) ε scale`` (ε = 2⁻²³): that is the float default, so that states inside
    in exact arithmetic are not rejected.
    """
    if tol is None:
        return 1e-9 if dtype == "double" else (nx + 1) * float(np.finfo(np.float32).eps) * max(1.0, scale)
    try:
        val = float(tol)
    except (TypeError, ValueError) as exc:
        raise ArgumentError(f"tol must be a real number, got {tol!r}") from exc
    if not np.isfinite(val) or val < 0:
        raise InvalidValueError(f"tol must be a finite non-negative number, got {tol!r}")
    return val


def literal(value, dtype):
    """A C literal that reads back as ``value`` rounded to ``dtype``."""
    if dtype == "double":
        return f"{float(value):.17e}"
    return f"{float(np.float32(value)):.9e}f"


def index_type(*arrays):
    """``"short"`` if every entry fits 16 bits, else ``"int"``."""
    top = max((int(np.abs(a).max()) for a in arrays if np.size(a)), default=0)
    return "short" if top <= 32767 else "int"


class Tables:
    """Constant tables of one generated source, with their declarations and byte count."""

    def __init__(self, name, dtype):
        self.name, self.dtype = name, dtype
        self.decls, self.symbols, self.bytes = [], [], 0
        self.uses_int = False

    def add(self, suffix, values, ctype=None):
        """Declare ``static const <ctype> <name>_<suffix>[...] = {...}``; returns the symbol.

        ``values`` is a non-empty array (1-, 2- or 3-D: C has no empty arrays); ``ctype`` defaults to the real type,
        an index table gets ``short`` or ``int`` by :func:`index_type`.
        """
        values = np.asarray(values)
        if ctype is None:
            ctype, fmt, size = self.dtype, (lambda v: literal(v, self.dtype)), np.dtype(DTYPES[self.dtype]).itemsize
        else:
            fmt, size = (lambda v: str(int(v))), INDEX_BYTES[ctype]
            self.uses_int |= ctype == "int"
        symbol = f"{self.name}_{suffix}"
        dims = "".join(f"[{d}]" for d in values.shape)
        self.decls.append(f"static const {ctype} {symbol}{dims} = {_initializer(values, fmt)};\n")
        self.symbols.append(symbol)
        self.bytes += values.size * size
        return symbol

    def render(self):
        """The declarations, the ``int`` width check if needed, and ``<name>_table_bytes``."""
        out = list(self.decls)
        if self.uses_int:
            out.append(f"/* the index tables need int to hold 32 bits */\n"
                       f"typedef char {self.name}_int_has_32_bits[sizeof(int) >= 4 ? 1 : -1];\n")
        total = " + ".join(f"sizeof({s})" for s in self.symbols)
        out.append(f"\nconst size_t {self.name}_table_bytes = {total};\n")
        return "".join(out)


def _initializer(values, fmt):
    """``{...}`` of an array: one line per entry of the first axis."""
    def flat(v):
        return "{" + ", ".join(fmt(e) if np.ndim(e) == 0 else flat(e) for e in v) + "}"

    if values.ndim == 1:
        return flat(values)
    return "{\n    " + ",\n    ".join(flat(v) for v in values) + "}"


def header_text(name, dtype, nx, nu, doc, returns, macros=()):
    """The header: include guard, ``<stddef.h>``, size macros, the two exported symbols."""
    up = name.upper()
    lines = [f"/* {name}.h: {doc}\n   Generated by empc; do not edit. */\n",
             f"#ifndef {up}_H\n#define {up}_H\n\n#include <stddef.h>\n\n",
             f"#define {up}_NX {nx}\n#define {up}_NU {nu}\n"]
    lines += [f"#define {up}_{key} {val}\n" for key, val in macros]
    lines.append("\n#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n"
                 f"/* Returns {returns} and writes u, or -1 (u untouched) "
                 "where x is outside the domain or not finite. */\n"
                 f"int {name}_evaluate(const {dtype} x[{up}_NX], {dtype} u[{up}_NU]);\n\n"
                 "/* Bytes of the constant tables. */\n"
                 f"extern const size_t {name}_table_bytes;\n\n"
                 f"#ifdef __cplusplus\n}}\n#endif\n\n#endif /* {up}_H */\n")
    return "".join(lines)


def finite_check(name):
    """C statements returning -1 where some ``x[j]`` is NaN or infinite (``x - x`` is NaN then)."""
    up = name.upper()
    return (f"    for (j = 0; j < {up}_NX; ++j)\n"
            f"        if (!(x[j] - x[j] == 0)) return -1;\n")


def domain_check(tables, rows, tol):
    """C statements returning -1 where a row ``aᵀx - b`` (unit ``a``) of ``rows`` exceeds ``tol``.

    ``rows`` is ``(A, b)``; the table is omitted (and nothing tested) when it has no row.
    """
    A, b = rows
    if not len(b):
        return ""
    sym = tables.add("domain", np.hstack([A, b[:, None]]))
    return (f"    for (i = 0; i < {len(b)}; ++i)\n"
            f"        if (!({tables.name}_side({sym}[i], x) <= {literal(tol, tables.dtype)})) return -1;\n")


def side_function(name, dtype):
    """``static T <name>_side(const T row[NX + 1], const T x[NX])``: ``hᵀx - β`` of a stored row."""
    up = name.upper()
    return (f"static {dtype} {name}_side(const {dtype} row[{up}_NX + 1], const {dtype} x[{up}_NX])\n{{\n"
            f"    {dtype} s = 0;\n    int j;\n"
            f"    for (j = 0; j < {up}_NX; ++j) s += row[j] * x[j];\n"
            f"    return s - row[{up}_NX];\n}}\n\n")


def clip_code(bounds, dtype):
    """Straight-line clamps of ``u[i]`` to each finite bound of ``bounds = (lower, upper)``."""
    if bounds is None:
        return ""
    out = []
    for i, (lo, hi) in enumerate(zip(*bounds)):
        if np.isfinite(lo):
            out.append(f"    if (u[{i}] < {literal(lo, dtype)}) u[{i}] = {literal(lo, dtype)};\n")
        if np.isfinite(hi):
            out.append(f"    if (u[{i}] > {literal(hi, dtype)}) u[{i}] = {literal(hi, dtype)};\n")
    return "".join(out)


def write_files(directory, name, header, source):
    """Write ``<name>.h`` and ``<name>.c`` into ``directory`` (created if missing); their paths."""
    if not isinstance(directory, (str, os.PathLike)):
        raise ArgumentError(f"directory must be a path, got {type(directory).__name__}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    h, c = directory / f"{name}.h", directory / f"{name}.c"
    h.write_text(header)
    c.write_text(source)
    return h, c


def input_bounds(partition):
    """Box bounds ``(lower, upper)`` (each ``(nu,)``, ±inf where absent) to clip the inputs to.

    A clipped partition's own bounds; otherwise the MPC's ``U``
    (:func:`empc.merging.input_bounds`: clamping every input to its interval is the projection
    onto ``U`` only when ``U`` is a box, so a row that couples inputs is refused).

    Raises
    ------
    CodegenError
        If the mpQP has no rows labelled ``(LabelKind.INPUT, step 0)`` (an MPQP built directly
        labels its rows ``ROW``), or one of them is not a bound on one input.
    """
    if partition.input_bounds is not None:
        return partition.input_bounds
    try:
        return merging.input_bounds(partition.mpqp)
    except InvalidValueError as exc:
        raise CodegenError(f"clip=True: {exc}; pass clip=False (the law satisfies U already)") from exc


# --- the partition ---------------------------------------------------------------------------

class _Tree:
    """The partition's search tree rebuilt for C: unique hyperplanes, shared subtrees, leaf codes.

    Leaf codes: ``-1 - law`` for a leaf that decides a law, ``n_nodes + m`` for mixed leaf
    ``m`` (its candidate regions are tested).  ``root`` is a node index or a leaf code.
    """

    def __init__(self, partition, exact_laws):
        tree = partition.locator("tree")
        law_ids = np.asarray(partition.law_ids)
        self.hyper_keys, self.hyper = {}, []
        self.node_key, self.nodes = {}, []
        self.mixed_key, self.mixed = {}, []
        leaf_code = [self._leaf(c[c >= 0], law_ids, exact_laws) for c in tree.leaf_candidates]
        codes = {}
        # post-order over the Python tree (children first), so each node's children have codes
        stack = [(0, False)]
        while stack:
            node, ready = stack.pop()
            kids = [int(k) for k in tree.children[node]]
            if not ready:
                stack.append((node, True))
                stack.extend((k, False) for k in kids if k >= 0)
                continue
            left, right = (codes[k] if k >= 0 else leaf_code[-1 - k] for k in kids)
            codes[node] = self._node(tree.h[node], tree.beta[node], left, right)
        self.root = codes[0]

    def _leaf(self, cand, law_ids, exact_laws):
        laws = np.unique(law_ids[cand])
        if exact_laws and len(laws) == 1:
            return -1 - int(laws[0])
        key = tuple(int(c) for c in cand)
        if key not in self.mixed_key:
            self.mixed_key[key] = len(self.mixed)
            self.mixed.append(key)
        return ("mixed", self.mixed_key[key])  # resolved to n_nodes + m once n_nodes is known

    def _node(self, h, beta, left, right):
        norm = np.linalg.norm(h)
        if norm == 0 or left == right:  # the dummy root of a one-leaf tree, or a useless test
            return left
        h, beta = h / norm, beta / norm
        lead = h[np.argmax(np.abs(h) > 1e-12)]
        if lead < 0:  # one orientation per hyperplane: hᵀx - β > 0 goes right, so swap
            h, beta, left, right = -h, -beta, right, left
        hkey = quantize(np.append(h, beta), 1e-12).tobytes()  # a split bin stores a hyperplane twice
        if hkey not in self.hyper_keys:
            self.hyper_keys[hkey] = len(self.hyper)
            self.hyper.append(np.append(h, beta))
        key = (self.hyper_keys[hkey], left, right)
        if key not in self.node_key:
            self.node_key[key] = len(self.nodes)
            self.nodes.append(key)
        return self.node_key[key]

    def resolve(self, code):
        """The integer code of a node index, law leaf or ``("mixed", m)``."""
        return len(self.nodes) + code[1] if isinstance(code, tuple) else code


def _worst_path(tree, leaf_cost, nx):
    """Depth (inner nodes) and worst multiply-adds of the descent and leaf, over the stored DAG."""
    n_nodes, memo = len(tree.nodes), {}

    def visit(code):  # recursion as deep as the tree (a few dozen levels)
        if code < 0 or code >= n_nodes:
            return 0, leaf_cost(code)
        if code not in memo:
            _, left, right = tree.nodes[code]
            (dl, cl), (dr, cr) = visit(tree.resolve(left)), visit(tree.resolve(right))
            memo[code] = (1 + max(dl, dr), nx + max(cl, cr))
        return memo[code]

    return visit(tree.resolve(tree.root))


def _centred_laws(regions, dtype):
    """Each law as ``u = K (x - c) + u_c`` about its region's centre ``c``: centres ``(L, nx)``
    and ``[K | u_c]`` ``(L, nu, nx + 1)``.

    ``K x + k`` adds terms far larger than ``u`` where a law holds on a small region far from
    the origin (``|k| = 192`` for ``|u| ≤ 1`` on the triple integrator), which cost 2e-5 in
    float there; about a point of the region they are closer to the size of ``u``'s variation
    (7e-6).  The
    centre is rounded to ``dtype`` first and ``u_c = K c + k`` computed in double from it, so
    the stored centre carries no rounding of its own.
    """
    centres = np.array([r.interior_point for r in regions]).astype(DTYPES[dtype]).astype(float)
    laws = np.stack([np.hstack([r.K, (r.K @ c + r.k)[:, None]]) for r, c in zip(regions, centres)])
    return centres, laws


def unit_rows(P):
    """The rows of a polytope scaled to unit normal, ``(A (m, nx), b (m,))``; zero rows dropped
    (a non-empty polytope's zero rows hold everywhere)."""
    norms = np.linalg.norm(P.A, axis=1)
    keep = norms > 0
    return P.A[keep] / norms[keep, None], P.b[keep] / norms[keep]


def partition_to_c(partition, directory, *, name="empc_law", dtype="double", clip=True, tol=None):
    """Write a partition's law as a self-contained C99 header and source (see the module notes).

    Parameters
    ----------
    partition : Partition
        Not empty.  Its search tree (:meth:`Partition.locator` ``("tree")``) is built if needed.
    directory : str or os.PathLike
        Where ``<name>.h`` and ``<name>.c`` are written (created if missing; existing files of
        those names are replaced).
    name : str
        C identifier prefixing every symbol: ``<name>_evaluate``, ``<name>_table_bytes``.
    dtype : {"double", "float"}
        The C type of ``x``, ``u`` and every real table.
    clip : bool
        Clamp each input to its bounds in ``U`` (:func:`input_bounds`).  The law satisfies them
        already; clipping removes the rounding, most of all in float.
    tol : float, optional
        Distance a state may lie outside the feasible set (or a tested region) and still be
        inside; by default 1e-9 in double, as :meth:`Partition.locate`, and the rounding of a
        float row in float (:func:`default_tol`).

    Returns
    -------
    CCodeReport

    Raises
    ------
    CodegenError
        If the partition has no region, or ``clip=True`` and the problem has no box bounds on
        the input.
    ArgumentError
        If ``clip`` is not a bool, ``directory`` not a path or ``tol`` not a number.
    InvalidValueError
        If ``name`` is not a C identifier, ``dtype`` is not ``"double"`` or ``"float"`` or
        ``tol`` is negative.
    OSError
        If the files cannot be written.
    """
    name, dtype = check_name(name), check_dtype(dtype)
    if not isinstance(clip, (bool, np.bool_)):
        raise ArgumentError(f"clip must be a bool, got {clip!r}")
    if not partition.regions:
        raise CodegenError("the partition has no region: there is no law to export")
    nx, nu, up = partition.nx, partition.nu, name.upper()
    if partition.kind is PartitionKind.CLIPPED and not clip:
        raise CodegenError("a clipped partition's laws are exact only clipped: pass clip=True")
    bounds = input_bounds(partition) if clip else None
    # a leaf may decide the law without a region test only where the regions cover the
    # recorded feasible set (the condition of Partition.evaluate's law-level lookup)
    exact = partition.status is EnumerationStatus.COMPLETE and partition.feasible_set is not None
    domain = unit_rows(partition.feasible_set) if exact else (np.zeros((0, nx)), np.zeros(0))
    scale = max([np.abs(domain[1]).max(initial=0.0)] + [np.abs(r.polytope.b).max() for r in partition.regions])
    tol = default_tol(tol, dtype, nx, scale)

    tree = _Tree(partition, exact)
    first = np.unique(partition.law_ids, return_index=True)[1]  # the laws Partition.evaluate uses
    centres, laws = _centred_laws([partition.regions[i] for i in first], dtype)
    tables = Tables(name, dtype)
    body = [finite_check(name), domain_check(tables, domain, tol), f"    n = {tree.resolve(tree.root)};\n"]
    n_nodes = len(tree.nodes)
    if n_nodes:
        hyp = tables.add("hyperplane", np.array(tree.hyper))
        nodes = np.array([[k, tree.resolve(a), tree.resolve(b)] for k, a, b in tree.nodes])
        node = tables.add("node", nodes, index_type(nodes))
        body.append(f"    while (n >= 0 && n < {n_nodes})\n"
                    f"        n = {node}[n][1 + ({name}_side({hyp}[{node}[n][0]], x) > 0)];\n")
    region_fn, rows_of = "", {}
    if tree.mixed:
        region_fn, rows_of = _mixed_leaves(tables, partition, tree.mixed, tol)
        body.append(f"    if (n >= {n_nodes}) {{\n        n = {name}_region(n - {n_nodes}, x);\n"
                    "        if (n < 0) return -1;\n    }\n    else\n        n = -1 - n;\n")
    else:
        body.append("    n = -1 - n;\n")
    centre, law = tables.add("centre", centres), tables.add("law", laws)
    body.append(f"    for (j = 0; j < {up}_NX; ++j) d[j] = x[j] - {centre}[n][j];\n"
                f"    for (i = 0; i < {up}_NU; ++i) {{\n        {dtype} s = 0;\n"
                f"        for (j = 0; j < {up}_NX; ++j) s += {law}[n][i][j] * d[j];\n"
                f"        u[i] = s + {law}[n][i][{up}_NX];\n    }}\n")
    body.append(clip_code(bounds, dtype))

    def leaf_cost(code):
        return 0 if code < 0 else nx * sum(rows_of[r] for r in tree.mixed[code - n_nodes])

    depth, path_cost = _worst_path(tree, leaf_cost, nx)
    evaluate = "".join(body)
    # an unused static function is a warning, and the code must compile under -Werror
    side = side_function(name, dtype) if f"{name}_side(" in evaluate + region_fn else ""
    source = (f"/* {name}.c: explicit MPC law, {len(partition.regions)} regions, {len(laws)} laws; "
              f"generated by empc, do not edit. */\n#include \"{name}.h\"\n\n"
              + tables.render() + "\n" + side + region_fn
              + f"int {name}_evaluate(const {dtype} x[{up}_NX], {dtype} u[{up}_NU])\n{{\n"
              + f"    int i, j, n;\n    {dtype} d[{up}_NX];\n" + evaluate + "    return n;\n}\n")
    header = header_text(name, dtype, nx, nu, f"explicit MPC law u = K x + k of a {len(partition.regions)}-region "
                         "partition", "the law index (>= 0)", macros=[("N_LAWS", len(laws))])
    h, c = write_files(directory, name, header, source)
    madds = len(domain[1]) * nx + path_cost + nu * nx
    return CCodeReport(h, c, name, dtype, nx, nu, tables.bytes, depth, madds, n_nodes, len(tree.hyper), len(laws))


def _mixed_leaves(tables, partition, mixed, tol):
    """Tables of the mixed leaves and their regions, and ``static int <name>_region(m, x)``:
    the law of the candidate of mixed leaf ``m`` that ``x`` is most inside (ties to the
    lowest region index), or -1 if none holds ``x`` within the tolerance.

    Returns the C function and ``{region: its number of rows}`` for the cost count.
    """
    name, dtype = tables.name, tables.dtype
    regions = sorted({r for key in mixed for r in key})
    if not regions:  # only empty leaves: nothing there is inside
        return (f"static int {name}_region(int m, const {dtype} x[{name.upper()}_NX])\n{{\n"
                "    (void)m;\n    (void)x;\n    return -1;\n}\n\n"), {}
    local = {r: i for i, r in enumerate(regions)}
    starts, cands = [0], []
    for key in mixed:
        cands += [local[r] for r in key]
        starts.append(len(cands))
    # the regions' own rows (unit normal already), as the Python region test uses them
    rows = [(partition.regions[r].polytope.A, partition.regions[r].polytope.b) for r in regions]
    row_start = np.cumsum([0] + [len(b) for _, b in rows])
    law_of = np.asarray(partition.law_ids)[regions]
    leaf_start = tables.add("leaf_start", np.array(starts), index_type(starts))
    leaf_region = tables.add("leaf_region", np.array(cands), index_type(cands))
    region_start = tables.add("region_start", row_start, index_type(row_start))
    region_row = tables.add("region_row", np.vstack([np.hstack([A, b[:, None]]) for A, b in rows]))
    region_law = tables.add("region_law", law_of, index_type(law_of))
    tol = literal(tol, dtype)
    fn = (f"static int {name}_region(int m, const {dtype} x[{name.upper()}_NX])\n{{\n"
          f"    int best = -1, c, k, r;\n    {dtype} best_w = {tol}, v, w;\n"
          f"    for (c = {leaf_start}[m]; c < {leaf_start}[m + 1]; ++c) {{\n"
          f"        r = {leaf_region}[c];\n        k = {region_start}[r];\n"
          f"        w = {name}_side({region_row}[k], x);\n"
          "        /* stop once this region cannot beat the best: its worst row only grows */\n"
          f"        for (++k; k < {region_start}[r + 1] && w <= best_w; ++k) {{\n"
          f"            v = {name}_side({region_row}[k], x);\n            if (v > w) w = v;\n        }}\n"
          "        if (w < best_w || (best < 0 && w <= best_w)) {\n"
          "            best_w = w;\n            best = r;\n        }\n"
          f"    }}\n    return best < 0 ? -1 : {region_law}[best];\n}}\n\n")
    return fn, {r: len(b) for r, (_, b) in zip(regions, rows)}
