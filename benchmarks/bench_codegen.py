"""Generated C code: table bytes, tree depth, worst-case multiply-adds, and time per state.

Run:  python benchmarks/bench_codegen.py [--n 100000]

For each example problem, ``Partition.to_c`` in double and float, compiled with the system
compiler (``-O2`` and the strict C99 flags), evaluated on ``n`` states drawn uniformly from the
feasible set through one ctypes call (a C loop over the batch), against ``Partition.evaluate``
on the same states in the same run (its search tree built before the timing).  Finishes in
well under a minute.
"""

import argparse
import platform
import subprocess
import tempfile
import time

import numpy as np

import empc
from empc.cbuild import compile_c, find_compiler

PROBLEMS = {"double_integrator N=3": lambda: empc.examples.double_integrator(N=3),
            "triple_integrator N=5": lambda: empc.examples.triple_integrator(N=5),
            "coupled_masses N=5": lambda: empc.examples.coupled_masses(N=5)}


def best_time(fn, X, repeats=5):
    fn(X[:10])  # loads the library / builds the tree outside the timing
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn(X)
        best = min(best, time.perf_counter() - t)
    return best / len(X)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="states per timing")
    args = ap.parse_args()
    cc = find_compiler()
    if cc is None:
        raise SystemExit("no C compiler found ($CC, cc, gcc, clang)")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"# empc {empc.__version__}, numpy {np.__version__}, python {platform.python_version()}, "
          f"{platform.machine()}, {version}\n")
    print("| problem | regions | laws | dtype | nodes | hyperplanes | depth | table bytes | "
          "worst multiply-adds | C ns/state | evaluate ns/state | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        for label, make in PROBLEMS.items():
            part = empc.solve_explicit(make().to_mpqp())
            K = part.domain
            lb, ub = K.bounding_box()
            X = rng.uniform(lb, ub, size=(4 * args.n, part.nx))
            X = X[K.contains(X)][: args.n]
            t_py = best_time(part.evaluate, X)
            for dtype in ("double", "float"):
                report = part.to_c(f"{tmp}/{label.split()[0]}_{dtype}", dtype=dtype)
                law = compile_c(report)
                Xc = X.astype(np.float32) if dtype == "float" else X
                t_c = best_time(law, Xc)
                print(f"| {label} | {len(part)} | {part.n_laws} | {dtype} | {report.n_nodes} | "
                      f"{report.n_hyperplanes} | {report.depth} | {report.table_bytes:,} | {report.multiply_adds} | "
                      f"{t_c * 1e9:.0f} | {t_py * 1e9:.0f} | {t_py / t_c:.1f}× |", flush=True)


if __name__ == "__main__":
    main()
