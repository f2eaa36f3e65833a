"""Explicit solution time: empc.solve_explicit versus PPOPT on the same mpQPs, in one run.

Run:  python benchmarks/bench_enumerator.py [--timeout SECONDS] [--ppopt-budget SECONDS]
      [--problems SUBSTRING ...] [--repeats K] [--quick]

empc is timed four ways on each problem:

* ``cold``: the first ``solve_explicit(q)`` call in a fresh interpreter (import excluded), where
  numba loads the compiled candidate kernel from its cache (that interpreter imports empc from
  disk when it starts: do not edit the code while the benchmark runs);
* ``combinatorial``: ``solve_explicit(q)`` (the default method), best of ``--repeats`` runs in
  this process after a warm-up call;
* ``2 processes``: ``solve_explicit(q, executor=pool)`` (the candidates tested on the pool's
  workers in chunks, :mod:`empc._parallel`) with a ``concurrent.futures.ProcessPoolExecutor(2)``
  created once, outside the timing, and warmed up by one untimed call on the paper's problem;
  its runs alternate with the combinatorial ones, so that their ratio sees one state of the
  machine; best of the runs;
* ``1 in a worker`` and ``2 at once``: one serial ``solve_explicit(q)`` on one of the pool's
  workers, and two at the same time, one on each, in the same rounds: ``2 × 1 in a worker / 2
  at once`` is the throughput two processes reach on this machine with no work shared, the
  ceiling of the 2-process speed-up (the two cores share caches, memory and the host's other
  tenants);
* ``geometric``: ``solve_explicit(q, method="geometric")``, the facet walk, best of the runs,
  after the others (on coupled_masses N=10, in one process, the combinatorial runs after one
  geometric run took 2.13–2.22 s, against 1.85–1.93 s before it).

A variant stops repeating once its runs have taken ``--empc-budget`` seconds in all (the
alternating four: four times that for all; at least one run is always made).  From the
combinatorial run's ``Partition.stats`` the table gives the candidates tested and the cost per
candidate (best seconds / ``stats["candidates"]``) and per region (best seconds / regions).

For each problem PPOPT's algorithms (geometric, graph, combinatorial; serial and parallel) are
each run with each pair of its LP and QP backends installed here (LP: GLPK through cvxopt,
Gurobi; QP: daqp, Gurobi), every run in a subprocess with a timeout; the peer is the fastest
run among those that found the most regions (an incomplete partition is no peer).  A run is
given at most three times the best time so far among the runs with the most regions, plus
five seconds, so that slow pairs do not hold the benchmark up; with ``--ppopt-budget`` the runs
left once a problem's PPOPT runs have taken that long in all are skipped.  Runs stopped at
their bound and runs skipped are listed.  The speed-ups are PPOPT's fastest time over empc's, both measured in this run.
Prints a Markdown table.  Needs the ``bench`` extra (``ppopt`` with the size-limited
``gurobipy`` that PPOPT installs, ``cvxopt`` and ``daqp``).
"""

import argparse
import concurrent.futures
import importlib.metadata
import importlib.util
import json
import multiprocessing as mp
import os
import platform
import shlex
import signal
import subprocess
import sys
import time

import numpy as np

import empc

PROBLEMS = {
    "double_integrator N=3 (paper)": lambda: empc.examples.double_integrator(N=3),
    "double_integrator N=10": lambda: empc.examples.double_integrator(N=10),
    "triple_integrator N=5": lambda: empc.examples.triple_integrator(N=5),
    "triple_integrator N=10": lambda: empc.examples.triple_integrator(N=10),
    "coupled_masses N=5": lambda: empc.examples.coupled_masses(N=5),
    # the scale problems: 4 states and 10 variables (N=10, or N=5 with two inputs); 6 states
    # and 6 variables (random_mpc, as in the tests)
    "coupled_masses N=10": lambda: empc.examples.coupled_masses(N=10),
    "coupled_masses N=5, 2 inputs": lambda: empc.examples.coupled_masses(N=5, n_inputs=2),
    "random_mpc seed 0, 6 states, N=3": lambda: empc.examples.random_mpc(0, nx=6, N=3),
}
ALGORITHMS = ["geometric", "graph", "combinatorial", "geometric_parallel", "graph_parallel",
              "combinatorial_parallel"]
#: (LP, QP) backends of PPOPT, fastest first on the problems measured (benchmarks/RESULTS.md)
BACKENDS = [("glpk", "daqp"), ("glpk", "gurobi"), ("gurobi", "daqp"), ("gurobi", "gurobi")]
PEERS = ("ppopt", "cvxopt", "daqp", "gurobipy")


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


def ppopt_peer(name, algorithms, timeout, budget):
    """All PPOPT runs on one problem: {"alg, lp/qp": (seconds, regions)}, the runs stopped at
    their time bound {"alg, lp/qp": bound}, and the runs skipped for the budget."""
    results, timed_out, skipped, spent = {}, {}, [], 0.0
    for backend in BACKENDS:
        for alg in algorithms:
            key = f"{alg}, {'/'.join(backend)}"
            if spent >= budget:
                skipped.append(key)
                continue
            # the bound comes from the runs with the most regions so far: a fast, incomplete
            # parallel run must not cut off a slower complete one
            most = max((n for _, n in results.values()), default=0)
            best = min((t for t, n in results.values() if n == most), default=np.inf)
            t0 = time.perf_counter()
            bound = min(timeout, 3 * best + 5)
            r = run_ppopt(name, alg, backend, bound)
            spent += time.perf_counter() - t0
            if r is not None:
                results[key] = r
            else:
                timed_out[key] = bound
    return results, timed_out, skipped


def _cold(name):
    """Time the first solve_explicit call of a fresh interpreter (run with ``--_cold NAME``)."""
    q = PROBLEMS[name]().to_mpqp()
    t = time.perf_counter()
    part = empc.solve_explicit(q)
    print(json.dumps({"seconds": time.perf_counter() - t, "regions": len(part)}))


def time_cold(name):
    """Seconds and regions of the first call in a fresh interpreter, or the error's name."""
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--_cold", name],
                         capture_output=True, text=True)
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["exit status %d" % out.returncode])[-1]
        return last.split(":")[0]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return r["seconds"], r["regions"]


def time_empc(q, repeats, budget, **kwargs):
    """Best seconds over the runs and the last partition, or the name of the error raised."""
    best, part, spent = np.inf, None, 0.0
    for _ in range(repeats):
        t = time.perf_counter()
        try:
            part = empc.solve_explicit(q, **kwargs)
        except Exception as exc:  # a benchmark reports a failure of the code it measures
            return type(exc).__name__
        t = time.perf_counter() - t
        best, spent = min(best, t), spent + t
        if spent >= budget:
            break
    return best, part


def _regions_of_a_solve(q):
    """The regions of ``solve_explicit(q)``: a task for a pool's worker."""
    return len(empc.solve_explicit(q))


def time_on_workers(q, pool, n):
    """Seconds for ``n`` serial solves of ``q`` at the same time on ``pool``'s workers, and the
    regions of one, or the name of the error raised."""
    t = time.perf_counter()
    try:
        regions = [f.result() for f in [pool.submit(_regions_of_a_solve, q) for _ in range(n)]]
    except Exception as exc:  # a benchmark reports a failure of the code it measures
        return type(exc).__name__
    return time.perf_counter() - t, regions[0]


def time_alternating(q, repeats, budget, variants):
    """:func:`time_empc` for each keyword set of ``variants`` (or, for a callable, its
    ``(seconds, result)`` of ``q``), their runs taken in turn (one of each per round, until
    ``repeats`` rounds or ``budget`` seconds): one result a variant."""
    best = [np.inf] * len(variants)
    parts = [None] * len(variants)
    spent = 0.0
    for _ in range(repeats):
        for i, variant in enumerate(variants):
            if isinstance(parts[i], str):
                continue
            result = variant(q) if callable(variant) else time_empc(q, 1, np.inf, **variant)
            if isinstance(result, str):
                parts[i] = result
                continue
            best[i], parts[i] = min(best[i], result[0]), result[1]
            spent += result[0]
        if spent >= budget:
            break
    return [p if isinstance(p, str) else (t, p) for t, p in zip(best, parts)]


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _s(r):
    return f"{r[0]:.3f}" if isinstance(r, tuple) else f"failed ({r})"


def _n(r):
    return str(len(r[1]) if hasattr(r[1], "__len__") else r[1]) if isinstance(r, tuple) else "–"


def _ratio(num, r, digits=1):
    return f"{num / r[0]:.{digits}f}×" if isinstance(r, tuple) and np.isfinite(num) else "–"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per PPOPT algorithm run")
    ap.add_argument("--ppopt-budget", type=float, default=np.inf,
                    help="seconds of PPOPT runs per problem, after which its remaining runs are skipped")
    ap.add_argument("--problems", nargs="+", metavar="SUBSTRING",
                    help="only the problems whose name contains one of these (case-insensitive)")
    ap.add_argument("--repeats", type=int, default=5, help="empc runs per variant (best is reported)")
    ap.add_argument("--empc-budget", type=float, default=60.0,
                    help="seconds per empc variant and problem after which it stops repeating")
    ap.add_argument("--quick", action="store_true", help="only the paper's problem, serial algorithms")
    ap.add_argument("--_cold", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._cold is not None:
        return _cold(args._cold)
    names = list(PROBLEMS)[:1] if args.quick else list(PROBLEMS)
    if args.problems:
        names = [n for n in names if any(s.lower() in n.lower() for s in args.problems)]
        if not names:
            raise SystemExit(f"no problem matches {args.problems}; the problems: {', '.join(PROBLEMS)}")
    algorithms = ALGORITHMS[:3] if args.quick else ALGORITHMS
    missing = [p for p in PEERS if importlib.util.find_spec(p) is None]
    if missing:  # a missing backend would only make PPOPT's runs fail quietly, and the peer slower
        raise SystemExit(f"missing benchmark peers: {', '.join(missing)} (python -m pip install -e '.[bench]')")
    versions = ", ".join(f"{p} {importlib.metadata.version(p)}" for p in ("numpy", "numba") + PEERS)
    print(f"# empc {empc.__version__} vs PPOPT; python {platform.python_version()}, {versions}")
    print(f"# {platform.machine()}, {os.cpu_count()} cores (nproc {len(os.sched_getaffinity(0))}), {_cpu_model()}")
    print(f"# command: python {shlex.join(sys.argv)}\n")

    paper = PROBLEMS["double_integrator N=3 (paper)"]().to_mpqp()
    empc.solve_explicit(paper)  # warm-up: numba loads its cache in this process
    pool = concurrent.futures.ProcessPoolExecutor(2)
    empc.solve_explicit(paper, executor=pool)  # warm-up: the workers start (and load numba)
    print("empc: cold = first call in a fresh interpreter; combinatorial, geometric, 2-process, 1 in a worker and "
          f"2 at once = best of up to {args.repeats} runs ({args.empc_budget:.0f} s per variant) after untimed "
          "warm-up calls (2-process: ProcessPoolExecutor(2), created and warmed up once before all timings; 1 in a "
          "worker and 2 at once: serial solves on its workers).  "
          "Speed-up = PPOPT's fastest run with the most regions / empc's time, same run.\n")
    print("| problem | regions: comb / geom / 2-proc | comb cold s (regions) | comb s | candidates | µs / candidate "
          "| ms / region | geom s | 2-proc s | parallel speed-up | 1 in a worker s / 2 at once s (throughput) "
          "| PPOPT fastest (algorithm, LP/QP) | PPOPT regions | PPOPT s | speed-up comb | speed-up geom "
          "| speed-up 2-proc |")
    print("|" + "---|" * 17, flush=True)
    try:
        for name in names:
            q = PROBLEMS[name]().to_mpqp()
            cold = time_cold(name)
            # serial and 2-process runs alternate, so that their ratio sees one state of the
            # machine; the geometric walk after both (its large partition slowed later runs)
            time_on_workers(q, pool, 2)  # warm-up: the workers load the serial path's kernels
            comb, par, one, pair = time_alternating(
                q, args.repeats, 4 * args.empc_budget,
                [{}, dict(executor=pool), lambda q: time_on_workers(q, pool, 1), lambda q: time_on_workers(q, pool, 2)])
            geom = time_empc(q, args.repeats, args.empc_budget, method="geometric")
            if isinstance(comb, tuple):
                cand = comb[1].stats.get("candidates", 0)
                per = (f"{cand} | {1e6 * comb[0] / cand:.1f} | {1e3 * comb[0] / max(len(comb[1]), 1):.3f}"
                       if cand else f"{cand} | – | –")
            else:
                per = "– | – | –"
            # two decimals: the target (1.6x) lies within a tenth of what 2 cores give
            speedup = _ratio(comb[0], par, 2) if isinstance(comb, tuple) else "–"
            ceiling = _ratio(2 * one[0], pair, 2) if isinstance(one, tuple) else "–"
            results, timed_out, skipped = ppopt_peer(name, algorithms, args.timeout, args.ppopt_budget)
            cold_n = f" ({cold[1]})" if isinstance(cold, tuple) else ""
            head = (f"| {name} | {_n(comb)} / {_n(geom)} / {_n(par)} | {_s(cold)}{cold_n} | {_s(comb)} | {per} "
                    f"| {_s(geom)} | {_s(par)} | {speedup} | {_s(one)} / {_s(pair)} ({ceiling})")
            if results:
                # the peer is the fastest run among those that found the most regions: some of
                # PPOPT's parallel variants return incomplete partitions quickly
                most = max(n for _, n in results.values())
                alg = min((a for a in results if results[a][1] == most), key=lambda a: results[a][0])
                t_pp, n_pp = results[alg]
                print(f"{head} | {alg} | {n_pp} | {t_pp:.3f} | {_ratio(t_pp, comb)} | {_ratio(t_pp, geom)} "
                      f"| {_ratio(t_pp, par)} |", flush=True)
            else:
                lower = f"> {args.timeout:.0f}"
                print(f"{head} | none finished in {args.timeout:.0f} s | – | {lower} "
                      + "".join(f"| > {args.timeout / r[0]:.1f}× " if isinstance(r, tuple) else "| – "
                                for r in (comb, geom, par)) + "|", flush=True)
            parts = [", ".join(f"{a}: {t:.2f} s / {n} regions" for a, (t, n) in sorted(results.items()))
                     or "none finished"]
            if timed_out:
                parts.append("stopped at the bound (or failed): " + ", ".join(
                    f"{a} ({b:.0f} s)" for a, b in sorted(timed_out.items())))
            if skipped:
                parts.append(f"skipped (budget {args.ppopt_budget:.0f} s spent): {', '.join(skipped)}")
            print(f"|  ↳ all PPOPT runs | {'; '.join(parts)} |" + " |" * 15, flush=True)
    finally:
        pool.shutdown()


if __name__ == "__main__":
    main()
