"""Exact linear-region counting: regions/s of the planar and traversal engines.

Run:  python benchmarks/bench_regions.py [--skip-traversal-2d]

2-D: random 2-64-64-1 and 2-64-64-64-1 nets (torch's default initialization, fixed seeds) on
the paper's C∞; 4-D: a random 4-12-12-1 net on the box [-1, 1]⁴ (about a thousand regions),
traversal engine only.  Targets: ≤ 2 s, ≤ 5 s and ≤ 60 s.
"""

import argparse
import platform
import time

import numpy as np
import torch

import empc
import learn
from learn.models import init_parameters, set_parameters


def net(nx, hidden, seed):
    return set_parameters(learn.mlp(nx, 1, hidden), init_parameters(nx, 1, hidden, np.random.default_rng(seed)))


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--skip-traversal-2d", action="store_true", help="skip the slow 2-D traversal runs")
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, numpy {np.__version__}, "
          f"torch {torch.__version__}")
    mpc = empc.examples.double_integrator()
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    print("| net | domain | engine | regions | pieces | seconds | regions/s | area check |")
    print("|---|---|---|---|---|---|---|---|")
    cases = [((2, (64, 64)), C, "C∞", "planar"), ((2, (64, 64, 64)), C, "C∞", "planar")]
    if not args.skip_traversal_2d:
        cases += [((2, (64, 64)), C, "C∞", "traversal")]
    cases += [((4, (12, 12)), empc.Polytope.from_box(-np.ones(4), np.ones(4)), "[-1, 1]⁴", "traversal")]
    for (nx, hidden), domain, dname, engine in cases:
        regs, sec = timed(lambda nx=nx, hidden=hidden, domain=domain, engine=engine:
                          learn.linear_regions(net(nx, hidden, 0), domain, engine=engine))
        check = f"{regs.volumes().sum() / domain.volume() - 1:+.1e}"
        print(f"| {nx}-{'-'.join(map(str, hidden))}-1 | {dname} | {engine} | {len(regs)} | {regs.n_pieces()} | "
              f"{sec:.2f} | {len(regs) / sec:,.0f} | {check} |")


if __name__ == "__main__":
    main()
