"""Do horizon-wide nets (trained on u_0 … u_{N-1} and the whole Jacobian) learn u_0 better?

Run:  python benchmarks/study_horizon.py [--quick] [--problem di|cm5] [--set-sizes 25 50]
                                         [--gammas 0 1] [--nets 5] [--epochs 3000] [--seed 0]
                                         [--hidden 16 16] [--batch-size 5]

For each set size, ``--nets`` training sets are drawn and labelled twice by lookup: with the
first input only (``outputs="first"``, the paper's nets) and with the whole optimal sequence
(``outputs="sequence"``).  Both kinds of net train on the same states, from the same seeds,
with the same protocol (a fixed number of epochs, ``stop_loss = 0``, so that the larger summed
loss of the sequence nets does not stop them later or earlier); only the output width and the
targets differ.  Scored on one test set: the NMSE of u_0 in dB (10·log10 of the mean over
nets), and in closed loop from the same initial states, the paper's normalized cost J over
N steps (each trajectory's J averaged over the nets) and the state/input violations; a
horizon-wide net applies its first ``nu`` outputs.  Prints one JSON document.

Problems: ``di`` is the paper's double integrator (N = 3, C∞ by the paper's sampler, as in
``empc-reproduce``); ``cm5`` is :func:`empc.examples.coupled_masses` with N = 5 (4 states),
states drawn uniformly (hit-and-run, every 10th step) from the partition's feasible set.
"""

import argparse
import json
import time

import numpy as np

import empc
from empc.simulate import normalized_cost, simulate
from learn.data import label_by_lookup
from learn.horizon import first_input_policy
from learn.metrics import nmse, to_db
from learn.train import TrainConfig, train_ensemble


def problem(name):
    """``(mpc, partition, set to sample, sampler(n, rng))`` of a problem by name."""
    if name == "di":
        mpc = empc.examples.double_integrator(N=3)
        part = empc.solve_explicit(mpc.mpqp)
        S = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)

        def sample(n, rng):
            return empc.paper_hit_and_run(S, n, rng=rng, x0=empc.uniform_rejection(S, 1, rng=rng)[0])
    elif name == "cm5":
        mpc = empc.examples.coupled_masses(N=5)
        part = empc.solve_explicit(mpc.mpqp)
        S = part.feasible_set

        def sample(n, rng):
            return empc.hit_and_run(S, n, rng=rng, thin=10)
    else:
        raise SystemExit(f"unknown problem {name!r}")
    return mpc, part, sample


def closed_loop(mpc, policies, x0):
    """Mean J over trajectories (each averaged over the policies) and summed violations."""
    Js, sv, iv = [], 0, 0
    for policy in policies:
        traj = simulate(mpc.A, mpc.B, policy, x0, mpc.N)
        Js.append(normalized_cost(mpc, traj))
        s, i = traj.violations(mpc.X, mpc.U)
        sv, iv = sv + int(s.sum()), iv + int(i.sum())
    return {"J": float(np.nanmean(np.mean(Js, axis=0))), "state_violations": sv, "input_violations": iv}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 nets, 300 epochs, S25 only, γ ∈ {0, 1}")
    ap.add_argument("--problem", default="di", choices=("di", "cm5"))
    ap.add_argument("--set-sizes", type=int, nargs="+", default=[25, 50])
    ap.add_argument("--gammas", type=float, nargs="+", default=[0.0, 1.0])
    ap.add_argument("--nets", type=int, default=5)
    ap.add_argument("--epochs", type=int, default=3000)
    ap.add_argument("--hidden", type=int, nargs="+", default=[16, 16])
    ap.add_argument("--batch-size", type=int, default=5)
    ap.add_argument("--test-size", type=int, default=1000)
    ap.add_argument("--trajectories", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.quick:
        args.nets, args.epochs, args.set_sizes, args.test_size, args.trajectories = 2, 300, [25], 200, 20
    start = time.perf_counter()
    mpc, part, sample = problem(args.problem)
    rng = np.random.default_rng(args.seed)
    test = label_by_lookup(part, sample(args.test_size, rng))
    x0 = sample(args.trajectories, rng)
    config = TrainConfig(hidden=tuple(args.hidden), batch_size=args.batch_size, max_epochs=args.epochs, stop_loss=0.0)
    out = {"problem": args.problem, "N": mpc.N, "nu": mpc.nu, "config": vars(args),
           "mpc": closed_loop(mpc, [part.evaluate], x0), "cells": {}}
    for si, s in enumerate(args.set_sizes):
        states = [sample(s, rng) for _ in range(args.nets)]
        for g in args.gammas:
            seeds = [args.seed * 1_000_003 + si * 1000 + j for j in range(args.nets)]
            cell = {}
            for outputs in ("first", "sequence"):
                data = [label_by_lookup(part, x, outputs=outputs) for x in states]
                nets = train_ensemble(data, g, seeds, config)
                policies = [first_input_policy(nets, i, mpc.nu) for i in range(args.nets)]
                per_net = np.array([nmse(p(test.x), test.u) for p in policies])
                cell[outputs] = {"u0_nmse_db": float(to_db(per_net.mean())), "per_net_db": to_db(per_net).tolist(),
                                 **closed_loop(mpc, policies, x0), "train_s": nets.wall_time}
            out["cells"][f"S{s} gamma={g:g}"] = cell
            print(f"S{s} γ={g:g}: u0 NMSE first {cell['first']['u0_nmse_db']:.2f} dB, sequence "
                  f"{cell['sequence']['u0_nmse_db']:.2f} dB; J first {cell['first']['J']:.3f}, sequence "
                  f"{cell['sequence']['J']:.3f} (MPC {out['mpc']['J']:.3f})", flush=True)
    out["wall_time_s"] = time.perf_counter() - start
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
