"""Cost of the exact verification of a net against a partition, by state dimension and width.

Run:  python benchmarks/bench_exact_verification.py [--quick] [--widths 4 8 16 32] [--budget 600]

For each problem (2 states: the paper's double integrator N = 3; 3: the triple integrator
N = 3; 4: coupled masses N = 5) and each width w, a ``w-w`` ReLU net with torch's default
initialization (seed 0; trained nets of these sizes have region counts of the same order)
is cut into its activation regions on the partition's feasible set
(:func:`learn.linear_regions`) and compared with the partition
(:func:`learn.compare_with_partition`, the exact worst-case error).  Prints one row per case:
regions, cells of the common refinement, and CPU seconds of each step.  Once a dimension's
case takes longer than ``--budget`` seconds, its wider nets are skipped.
"""

import argparse
import time

import numpy as np

import empc
from learn import compare_with_partition, linear_regions, mlp
from learn.models import init_parameters, set_parameters

PROBLEMS = {2: lambda: empc.examples.double_integrator(N=3), 3: lambda: empc.examples.triple_integrator(N=3),
            4: lambda: empc.examples.coupled_masses(N=5)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="widths 4 and 8 only")
    ap.add_argument("--widths", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--budget", type=float, default=600.0)
    ap.add_argument("--nx", type=int, nargs="+", default=sorted(PROBLEMS), choices=sorted(PROBLEMS))
    args = ap.parse_args(argv)
    widths = [4, 8] if args.quick else args.widths
    print(f"{'nx':>3} {'net':>6} {'CRs':>5} {'regions':>8} {'walk s':>8} {'cells':>8} {'compare s':>10}")
    for nx in args.nx:
        mpc = PROBLEMS[nx]()
        part = empc.solve_explicit(mpc.mpqp)
        for w in widths:
            hidden = (w, w)
            net = set_parameters(mlp(nx, 1, hidden), init_parameters(nx, 1, hidden, np.random.default_rng(0)))
            t = time.process_time()
            regs = linear_regions(net, part.feasible_set, engine="traversal")
            walk = time.process_time() - t
            t = time.process_time()
            cmp = compare_with_partition(regs, part)
            comp = time.process_time() - t
            print(f"{nx:>3} {w:>3}-{w:<2} {len(part.regions):>5} {len(regs):>8} {walk:>8.2f} {cmp.n_cells:>8} "
                  f"{comp:>10.2f}", flush=True)
            if walk + comp > args.budget:
                break


if __name__ == "__main__":
    main()
