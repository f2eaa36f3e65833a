"""Explicit solution time: empc.solve_explicit versus PPOPT on the same mpQPs, in one run.

Run:  python benchmarks/bench_enumerator.py [--timeout SECONDS] [--quick]

For each problem PPOPT's algorithms (geometric, graph, combinatorial; serial and parallel) are
each run with each pair of its LP and QP backends installed here (LP: GLPK through cvxopt,
Gurobi; QP: daqp, Gurobi), every run in a subprocess with a timeout; the peer is the fastest
run among those that found the most regions (an incomplete partition is no peer).  A run is
given at most three times the best time so far among the runs with the most regions, plus
five seconds, so that slow pairs do not hold the benchmark up.  Prints a Markdown table with region counts of both, wall times and the
ratio.  Needs the ``bench`` extra (``ppopt`` with the size-limited ``gurobipy`` that PPOPT
installs, ``cvxopt`` and ``daqp``).
"""

import argparse
import importlib.metadata
import importlib.util
import multiprocessing as mp
import os
import platform
import signal
import time

import numpy as np

import empc

PROBLEMS = {
    "double_integrator N=3 (paper)": lambda: empc.examples.double_integrator(N=3),
    "double_integrator N=10": lambda: empc.examples.double_integrator(N=10),
    "triple_integrator N=5": lambda: empc.examples.triple_integrator(N=5),
    "triple_integrator N=10": lambda: empc.examples.triple_integrator(N=10),
    "coupled_masses N=5": lambda: empc.examples.coupled_masses(N=5),
}
ALGORITHMS = ["geometric", "graph", "combinatorial", "geometric_parallel", "graph_parallel",
              "combinatorial_parallel"]
#: (LP, QP) backends of PPOPT, fastest first on the problems measured (benchmarks/RESULTS.md)
BACKENDS = [("glpk", "daqp"), ("glpk", "gurobi"), ("gurobi", "daqp"), ("gurobi", "gurobi")]


def _ppopt_worker(name, algorithm, backend, queue):
    os.setpgrp()  # its own process group, so a timeout also stops PPOPT's pool workers
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # PPOPT and Gurobi print progress; keep the table readable
    os.dup2(devnull, 2)
    from ppopt.mp_solvers.solve_mpqp import mpqp_algorithm, solve_mpqp
    from ppopt.mpqp_program import MPQP_Program
    from ppopt.solver import Solver

    q = PROBLEMS[name]().to_mpqp()
    lp, qp = backend
    prog = MPQP_Program(q.G.copy(), q.w.reshape(-1, 1).copy(), q.c.reshape(-1, 1).copy(), q.F.copy(), q.H.copy(),
                        q.domain.A.copy(), q.domain.b.reshape(-1, 1).copy(), q.S.copy(),
                        solver=Solver({"lp": lp, "qp": qp}))
    t = time.perf_counter()
    sol = solve_mpqp(prog, getattr(mpqp_algorithm, algorithm))
    queue.put((time.perf_counter() - t, len(sol.critical_regions)))


def run_ppopt(name, algorithm, backend, timeout):
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_ppopt_worker, args=(name, algorithm, backend, queue))
    proc.start()
    proc.join(timeout)
    if proc.is_alive():
        os.killpg(proc.pid, signal.SIGKILL)  # the worker and any pool processes it started
        proc.join()
        return None
    return queue.get() if not queue.empty() else None


def time_empc(q, repeats=5):
    best, part = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        part = empc.solve_explicit(q)
        best = min(best, time.perf_counter() - t)
    return best, part


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per PPOPT algorithm run")
    ap.add_argument("--quick", action="store_true", help="only the paper's problem, serial algorithms")
    args = ap.parse_args()
    names = list(PROBLEMS)[:1] if args.quick else list(PROBLEMS)
    algorithms = ALGORITHMS[:3] if args.quick else ALGORITHMS
    peers = ("ppopt", "cvxopt", "daqp", "gurobipy")
    missing = [p for p in peers if importlib.util.find_spec(p) is None]
    if missing:  # a missing backend would only make PPOPT's runs fail quietly, and the peer slower
        raise SystemExit(f"missing benchmark peers: {', '.join(missing)} (python -m pip install -e '.[bench]')")
    peers = ", ".join(f"{p} {importlib.metadata.version(p)}" for p in peers)
    print(f"# empc {empc.__version__} vs {peers}; "
          f"python {platform.python_version()}, {platform.machine()}, {mp.cpu_count()} cores\n")
    print("| problem | empc regions | empc s | PPOPT fastest (algorithm, LP/QP) | PPOPT regions | PPOPT s | speed-up |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        q = PROBLEMS[name]().to_mpqp()
        t_empc, part = time_empc(q)
        results = {}
        for backend in BACKENDS:
            for alg in algorithms:
                # the bound comes from the runs with the most regions so far: a fast, incomplete
                # parallel run must not cut off a slower complete one
                most = max((n for _, n in results.values()), default=0)
                best = min((t for t, n in results.values() if n == most), default=np.inf)
                r = run_ppopt(name, alg, backend, min(args.timeout, 3 * best + 5))
                if r is not None:
                    results[f"{alg}, {'/'.join(backend)}"] = r
        if results:
            # the peer is the fastest run among those that found the most regions: some of
            # PPOPT's parallel variants return incomplete partitions quickly
            most = max(n for _, n in results.values())
            alg = min((a for a in results if results[a][1] == most), key=lambda a: results[a][0])
            t_pp, n_pp = results[alg]
            print(f"| {name} | {len(part)} | {t_empc:.3f} | {alg} | {n_pp} | {t_pp:.3f} | {t_pp / t_empc:.1f}× |", flush=True)
        else:
            print(f"| {name} | {len(part)} | {t_empc:.3f} | none finished in {args.timeout:.0f} s | – | "
                  f"> {args.timeout:.0f} | > {args.timeout / t_empc:.0f}× |", flush=True)
        others = ", ".join(f"{a}: {t:.2f} s / {n} regions" for a, (t, n) in sorted(results.items()))
        print(f"|  ↳ all PPOPT runs | | | {others or 'none'} | | | |", flush=True)


if __name__ == "__main__":
    main()
