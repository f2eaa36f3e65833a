"""Regions, laws and bytes before and after ``Partition.merged()`` and ``Partition.clipped()``.

Run:  python benchmarks/bench_merging.py [--all] [--samples N] [--tree-regions R]

For every problem of ``bench_enumerator.PROBLEMS`` that solves in a few seconds (and MPT3's
double integrator, the known answer of ``tests/test_merging.py``), the partition is solved;
the problems of :data:`SLOW` are listed as skipped unless ``--all`` is given.  For the
original, the merged and the clipped partition the table gives the regions, the distinct
laws, the bytes of the regions' halfspaces (``Σ rows · (nx + 1)`` float64, a table without
padding) and of the lookup structures: ``locator("scan").nbytes`` (the halfspaces padded to
the most rows of a region, and the bounding boxes) and the search tree's ``nbytes`` on
partitions of at most ``--tree-regions`` regions (its build takes minutes on the 3,241-region
one), where the tree stays within ``AUTO_TREE_NODES_PER_REGION`` inner nodes per region
(``–`` where ``method="auto"`` gives it up or it was not built).  Each reduction is checked
against the original on ``--samples`` uniform states around the domain (largest ``|Δu|``).
The seconds are those of one run on whatever machine this is: on a shared one only the
counts and bytes are trustworthy.  Prints a Markdown table.
"""

import argparse
import importlib.metadata
import os
import platform
import sys
import time

import numpy as np

import empc
from empc.lookup import BinarySearchTree
from empc.partition import AUTO_TREE_NODES_PER_REGION

sys.path.insert(0, os.path.dirname(__file__))
from bench_enumerator import PROBLEMS


#: Problems left out (seconds to solve alone, ``benchmarks/RESULTS.md``, session 6).
SLOW = {"coupled_masses N=10": "18 s to solve", "random_mpc seed 0, 6 states, N=3": "12 s to solve"}


def mpt3_double_integrator():
    A, B = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[1.0], [0.5]])
    return empc.LinearMPC(A, B, np.eye(2), np.eye(1), 8, empc.Polytope.from_box([-5, -5], [5, 5]),
                          empc.Polytope.from_box([-1], [1]), QN="lqr", terminal_set="lqr")


def tree_bytes(part, max_regions):
    """Bytes of the search tree, or None when ``method="auto"`` would give it up (or too many regions)."""
    if len(part.regions) > max_regions:
        return None
    tree = BinarySearchTree.build(part.regions, part._vertices, part.law_ids,
                                  max_nodes=AUTO_TREE_NODES_PER_REGION * len(part.regions))
    return None if tree is None else tree.nbytes


def row(name, label, part, seconds, error, max_regions):
    tree = tree_bytes(part, max_regions)
    table = 8 * sum(r.polytope.n_constraints for r in part.regions) * (part.nx + 1)
    return (f"| {name} | {label} | {len(part.regions):,} | {part.n_laws:,} | {table:,} | "
            f"{part.locator('scan').nbytes:,} | {'–' if tree is None else f'{tree:,}'} | {seconds:.2f} | {error} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="include the problems of SLOW")
    ap.add_argument("--samples", type=int, default=20_000, help="states of the check against the original")
    ap.add_argument("--tree-regions", type=int, default=1000, help="largest partition whose tree is built")
    args = ap.parse_args()
    versions = ", ".join(f"{p} {importlib.metadata.version(p)}" for p in ("numpy", "scipy", "daqp", "numba"))
    print(f"# empc {empc.__version__}, {versions}, python {platform.python_version()}, {platform.machine()}, "
          f"{os.cpu_count()} cores\n")
    print("| problem | partition | regions | laws | halfspace bytes | scan bytes | tree bytes | s | max |Δu| |")
    print("|---|---|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for name, make in {"MPT3 double_integrator N=8": mpt3_double_integrator, **PROBLEMS}.items():
        if name in SLOW and not args.all:
            continue
        t = time.perf_counter()
        part = empc.solve_explicit(make().to_mpqp())
        seconds = time.perf_counter() - t
        lb, ub = part.domain.bounding_box()
        X = rng.uniform(lb - 0.1 * (ub - lb), ub + 0.1 * (ub - lb), size=(args.samples, part.nx))
        u = part.evaluate(X, method="scan")  # "auto" would try the tree, minutes on the largest
        print(row(name, "original (solve)", part, seconds, "–", args.tree_regions), flush=True)
        for label, reduce in (("merged", empc.Partition.merged), ("clipped", empc.Partition.clipped)):
            t = time.perf_counter()
            red = reduce(part)
            seconds = time.perf_counter() - t
            diff = red.evaluate(X, method="scan") - u
            same_outside = np.array_equal(np.isnan(diff), np.isnan(u))
            error = f"{np.nanmax(np.abs(diff), initial=0.0):.1e}" if same_outside else "NaN pattern differs"
            print(row(name, label, red, seconds, error, args.tree_regions), flush=True)
    if not args.all:
        print("\nSkipped: " + "; ".join(f"{name} ({why})" for name, why in SLOW.items()))


if __name__ == "__main__":
    main()
