"""Batch lookup throughput (states/s) of each method versus solving the QP per state, in one run.

Run:  python benchmarks/bench_lookup.py [--n 1000000]

Measures ``Partition.evaluate_and_jacobian`` on the same states with the stacked-halfspace
scan and the binary search tree, and the online QP per state with Clarabel (empc's reference,
with polishing) and with daqp (dual active set, from the ``bench`` extra).  Prints ratios.
"""

import argparse
import platform
import time

import numpy as np

import empc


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


def lookup_rate(part, X, method, repeats=3):
    part.evaluate_and_jacobian(X[:10], method=method)  # build outside the timing
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        part.evaluate_and_jacobian(X, method=method)
        best = min(best, time.perf_counter() - t)
    return len(X) / best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="states per lookup run")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"# empc {empc.__version__}, numpy {np.__version__}, python {platform.python_version()}, "
          f"{platform.machine()}\n")
    problems = {"double_integrator N=3 (paper)": empc.examples.double_integrator(),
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
            rate = lookup_rate(part, X, method)
            depth = getattr(loc, "depth", "–")
            print(f"| {name} | {len(part)} | {part.n_laws} | {method} | {build:.3f} | {depth} | "
                  f"{loc.nbytes / 1024:.0f} | {rate:.3g} | {rate / r_daqp:.2g}× | {rate / r_clar:.3g}× |", flush=True)
        print(f"| {name} | | | daqp per state | | | | {r_daqp:.3g} | 1× | |")
        print(f"| {name} | | | clarabel per state | | | | {r_clar:.3g} | | 1× |", flush=True)


if __name__ == "__main__":
    main()
