"""Batch lookup throughput (states/s) of each method versus solving the QP per state, in one run.

Run:  python benchmarks/bench_lookup.py [--n 1000000] [--repeats 3] [--first-call]

Measures ``Partition.evaluate_and_jacobian`` on the same states with the stacked-halfspace
scan and the binary search tree (both compiled loops over states, :mod:`empc._locate`), the
tree without and with the law grid in front of it (:class:`empc.lookup.LawGrid`, the first
call of at least ``GRID_MIN_STATES`` states builds it; its build time is in the "build s"
column), then
``evaluate`` followed by ``jacobian`` with the default method, and the online QP per state
with Clarabel (empc's reference, with polishing) and with daqp (dual active set, from the
``bench`` extra), and the generated C code (``Partition.to_c`` in double, compiled with the
system compiler, one ctypes call over the batch) where a compiler exists.  Prints ratios.
``--first-call`` adds the cost of the first ``evaluate`` of 3,000 states (vertices, the choice
of ``auto`` and its build), then of the first call of ``--n`` states (which builds the grid in
front of the tree or the scan), the rate after it and the rate without the grids, on the
largest partitions, each solved first: coupled_masses N=10
(14,623 regions, 4-D), random_mpc(8, nx=6, N=2) and random_mpc(0, nx=6, N=3) (6-D).
"""

import argparse
import contextlib
import platform
import tempfile
import time

import numpy as np

import empc
from empc.cbuild import compile_c, find_compiler


def per_state_rate(solve, X):
    t = time.perf_counter()
    for x in X:
        solve(x)
    return len(X) / (time.perf_counter() - t)


def daqp_solver(q):
    import daqp

    H, G = np.array(q.H), np.array(q.G)  # daqp needs writable buffers
    lower = np.full(q.n_constraints, -1e30)
    sense = np.zeros(q.n_constraints, dtype=np.int32)

    def solve(x):
        return daqp.solve(H, q.F @ x + q.c, G, q.w + q.S @ x, lower, sense)[0][: q.nu]

    return solve


def best_rate(call, n, repeats=3):
    """States per second of ``call()`` over ``n`` states, the best of ``repeats``."""
    call()
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - t)
    return n / best


@contextlib.contextmanager
def no_grid(part=None):
    """Lookups without the grids in front of the tree and the scan: none is built, and those
    ``part`` holds are set aside."""
    saved = empc.lookup.GRID_MIN_STATES
    grids = {k: part.__dict__.pop(k) for k in ("_grid", "_index") if k in part.__dict__} if part else {}
    empc.lookup.GRID_MIN_STATES = 2**62
    try:
        yield
    finally:
        empc.lookup.GRID_MIN_STATES = saved
        if part:
            part.__dict__.update(grids)


def lookup_rate(part, X, method, repeats=3):
    part.evaluate_and_jacobian(X[:10], method=method)  # build outside the timing
    return best_rate(lambda: part.evaluate_and_jacobian(X, method=method), len(X), repeats)


def first_call(n):
    """Seconds of the first and second ``evaluate`` (auto) of 3,000 states on large partitions,
    then of the first of ``n`` states (which builds a grid), the rate after it, and the rate
    without the grids (20,000 states)."""
    problems = {"coupled_masses N=10": lambda: empc.examples.coupled_masses(N=10),
                "random_mpc(8, nx=6, N=2)": lambda: empc.examples.random_mpc(8, nx=6, N=2),
                "random_mpc(0, nx=6, N=3)": lambda: empc.examples.random_mpc(0, nx=6, N=3)}
    print(f"\n| problem | regions | nx | auto | first evaluate s | second s | first of {n:,} states s | "
          "then states/s | without the grids, states/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, make in problems.items():
        part = empc.solve_explicit(make().to_mpqp())
        lb, ub = part.domain.bounding_box()
        rng = np.random.default_rng(1)
        X = rng.uniform(lb, ub, size=(3000, part.nx))
        t = time.perf_counter()
        part.evaluate(X)
        first = time.perf_counter() - t
        t = time.perf_counter()
        part.evaluate(X)
        second = time.perf_counter() - t
        big = rng.uniform(lb, ub, size=(n, part.nx))
        t = time.perf_counter()
        part.evaluate(big)  # builds the grid of auto's method, in up to GRID_MAX_DIM dimensions
        big_first = time.perf_counter() - t
        rate = best_rate(lambda part=part, big=big: part.evaluate(big), n, repeats=1)
        with no_grid(part):
            plain = best_rate(lambda part=part, big=big: part.evaluate(big[:20_000]), 20_000, repeats=1)
        print(f"| {name} | {len(part)} | {part.nx} | {part._auto_method} | {first:.2f} | {second:.3f} | "
              f"{big_first:.2f} | {rate:.3g} | {plain:.3g} |", flush=True)



def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="states per lookup run")
    ap.add_argument("--first-call", action="store_true", help="also the first call on the largest partitions")
    ap.add_argument("--repeats", type=int, default=3, help="timed passes per rate (the best is reported)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"# empc {empc.__version__}, numpy {np.__version__}, python {platform.python_version()}, "
          f"{platform.machine()}\n")
    problems = {"double_integrator N=3 (paper)": empc.examples.double_integrator(),
                "triple_integrator N=5": empc.examples.triple_integrator(N=5),
                "triple_integrator N=10": empc.examples.triple_integrator(N=10),
                "coupled_masses N=5": empc.examples.coupled_masses(N=5)}
    print("| problem | regions | laws | method | build s | depth | memory KiB | states/s | vs daqp | vs clarabel |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, mpc in problems.items():
        q = mpc.to_mpqp()
        part = empc.solve_explicit(q)
        K = part.domain
        lb, ub = K.bounding_box()
        X = rng.uniform(lb, ub, size=(4 * args.n, q.nx))
        X = X[K.contains(X)][: args.n]
        Xs = X[:2000]
        r_daqp = per_state_rate(daqp_solver(q), Xs)
        r_clar = per_state_rate(q.solve_at, Xs[:500])
        for method in ("scan", "tree"):
            t = time.perf_counter()
            loc = part.locator(method)
            build = time.perf_counter() - t
            with no_grid():
                rate = lookup_rate(part, X, method, args.repeats)
            depth = getattr(loc, "depth", "–")
            print(f"| {name} | {len(part)} | {part.n_laws} | {method} | {build:.3f} | {depth} | "
                  f"{loc.nbytes / 1024:.0f} | {rate:.3g} | {rate / r_daqp:.2g}× | {rate / r_clar:.3g}× |", flush=True)
        t = time.perf_counter()
        part.evaluate_and_jacobian(X[: empc.lookup.GRID_MIN_STATES])  # builds the grid
        build = time.perf_counter() - t
        grid = part._law_grid(len(X))
        rate = lookup_rate(part, X, "tree", args.repeats)
        print(f"| {name} | | | tree + law grid ({grid.decided:.0%} of cells decide) | {build:.3f} | | "
              f"{grid.nbytes / 1024:.0f} | {rate:.3g} | {rate / r_daqp:.2g}× | {rate / r_clar:.3g}× |", flush=True)
        fused = lookup_rate(part, X, "auto", args.repeats)
        split = best_rate(lambda part=part, X=X: (part.evaluate(X), part.jacobian(X)), len(X), args.repeats)
        print(f"| {name} | | | auto: evaluate, then jacobian | | | | {split:.3g} | {split / r_daqp:.2g}× | "
              f"{split / r_clar:.3g}× (fused/split {fused / split:.2f}) |")
        if find_compiler() is not None:
            with tempfile.TemporaryDirectory() as tmp:
                law = compile_c(part.to_c(tmp, dtype="double"))
                r_c = best_rate(lambda law=law, X=X: law(X), len(X), args.repeats)
            print(f"| {name} | | | C code (to_c, double) | | | | {r_c:.3g} | {r_c / r_daqp:.2g}× | "
                  f"{r_c / r_clar:.3g}× |")
        print(f"| {name} | | | daqp per state | | | | {r_daqp:.3g} | 1× | |")
        print(f"| {name} | | | clarabel per state | | | | {r_clar:.3g} | | 1× |", flush=True)
    if args.first_call:
        first_call(args.n)


if __name__ == "__main__":
    main()
