"""What limits a γ = 1 cell (S100 by default): training configurations on the same data.

Run:  python benchmarks/study_s100.py [--epochs 50000] [--only NAME ...] [--test-draws K] [--seed S]
                                      [--set-size 100]

The data are those of ``ExperimentConfig(set_sizes=(100,))`` (with ``--seed S`` and
``--set-size M``, those of ``ExperimentConfig(set_sizes=(M,), seed=S)``): ten training sets of
100 (M) states from C∞ by the paper's sampler, one test set of 100 states, labels and gains by
lookup.  Net ``i``
starts from seed ``1_000_003·S + i`` in every configuration.  Each configuration trains the
ten nets with γ = 1 and prints one JSON line: the NMSE in dB (10·log10 of the mean over nets,
the paper's quantity), per net, and each net's training loss at the end.  About 3–7 minutes
per configuration at the full 50,000 epochs on one core (64-64 about 20).  Results:
``benchmarks/RESULTS.md`` ("what limits S100 at γ = 1").

With ``--test-draws K`` the same trained nets are also scored on ``K`` further test sets drawn
the same way (one chain of 100 states each) and on 10,000 iid uniform states of C∞: how much
of a cell's NMSE is the draw of its test set.
"""

import argparse
import contextlib
import json
import time

import numpy as np

import empc
import learn.train
from learn.data import Dataset, label_by_lookup
from learn.experiments import PAPER_RESULTS, _sample
from learn.metrics import nmse, to_db
from learn.models import init_parameters
from learn.train import TrainConfig, train_ensemble

#: name -> (input scale s, kink-through-samples init, TrainConfig keywords).  Inputs are
#: divided by s and the gains multiplied by s, with γ/s² so that the loss is unchanged.
CONFIGURATIONS = {
    "default": (1.0, False, {}),
    "best iterate": (1.0, False, dict(keep_best=True)),
    "32-32": (1.0, False, dict(hidden=(32, 32))),
    "64-64": (1.0, False, dict(hidden=(64, 64))),
    "16-16-16": (1.0, False, dict(hidden=(16, 16, 16))),
    "step 3e-3 to 1e-5": (1.0, False, dict(lr=3e-3, lr_final=1e-5)),
    "inputs / 5": (5.0, False, {}),
    "inputs / 5, step 3e-3 to 1e-5": (5.0, False, dict(lr=3e-3, lr_final=1e-5)),
    "kinks through samples": (1.0, True, {}),
    "kinks through samples, step 3e-3 to 1e-5": (1.0, True, dict(lr=3e-3, lr_final=1e-5)),
}


@contextlib.contextmanager
def kinks_through_samples(datasets):
    """Make ``train_ensemble`` start each net with its first-layer kinks through its samples.

    The weights are drawn as usual; then the bias of each first-layer unit is set so that its
    hyperplane passes through a training state drawn at random (with the net's own rng).
    """
    queue = list(datasets)

    def init(nx, nu, hidden, rng):
        params = init_parameters(nx, nu, hidden, rng)
        X = queue.pop(0).x
        W, _ = params[0]
        params[0] = (W, -np.sum(W * X[rng.integers(0, len(X), len(W))], axis=1))
        return params

    original = learn.train.init_parameters
    learn.train.init_parameters = init
    try:
        yield
    finally:
        learn.train.init_parameters = original


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=50_000)
    ap.add_argument("--only", nargs="*", choices=list(CONFIGURATIONS), help="run only these configurations")
    ap.add_argument("--test-draws", type=int, default=0, help="further test sets to score the nets on")
    ap.add_argument("--seed", type=int, default=0, help="data seed (0: the data of empc-reproduce)")
    ap.add_argument("--set-size", type=int, default=100, help="training states per net (the paper: 25, 50, 100)")
    args = ap.parse_args()

    mpc = empc.examples.double_integrator(N=3)
    partition = empc.solve_explicit(mpc.mpqp)
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    rng = np.random.default_rng(args.seed)  # the draws of run_experiment(ExperimentConfig(set_sizes=(M,), seed=S))
    train = [label_by_lookup(partition, _sample(C, args.set_size, rng, "paper")) for _ in range(10)]
    test = label_by_lookup(partition, _sample(C, 100, rng, "paper"))
    draws = [label_by_lookup(partition, _sample(C, 100, rng, "paper")) for _ in range(args.test_draws)]
    uniform = label_by_lookup(partition, empc.uniform_rejection(C, 10_000, rng=rng)) if draws else None

    paper = PAPER_RESULTS["table1"].get(str(args.set_size), {}).get("best_db")
    for name in args.only or CONFIGURATIONS:
        scale, kinks, settings = CONFIGURATIONS[name]
        data = [Dataset(d.x / scale, d.u, d.du * scale) for d in train]
        start = time.perf_counter()
        with kinks_through_samples(data) if kinks else contextlib.nullcontext():
            nets = train_ensemble(data, 1.0 / scale**2, [args.seed * 1_000_003 + i for i in range(10)],
                                  TrainConfig(max_epochs=args.epochs, **settings))
        seconds = time.perf_counter() - start

        def cell_db(data):  # the paper's cell: 10·log10 of the NMSE averaged over the nets
            per_net = np.array([nmse(nets.predict(i, data.x / scale), data.u) for i in range(10)])  # noqa: B023
            return float(to_db(per_net.mean())), per_net

        cell, per_net = cell_db(test)
        result = {"configuration": name, "seed": args.seed, "set_size": args.set_size, "nmse_db": round(cell, 2),
                  "per_net_db": np.round(to_db(per_net), 1).tolist(),
                  "final_loss": np.round(nets.final_loss, 2).tolist(),
                  "converged": int(nets.converged.sum()), "seconds": round(seconds, 1)}
        if draws:
            cells = np.array([cell_db(d)[0] for d in draws])
            result["test_draws_db"] = {"mean": round(float(cells.mean()), 2), "std": round(float(cells.std()), 2),
                                       "min": round(float(cells.min()), 2), "max": round(float(cells.max()), 2)}
            if paper is not None:  # the paper's Table 1 (its best γ is 1 at every set size)
                result["test_draws_db"]["share_at_or_below_paper"] = round(float(np.mean(cells <= paper)), 3)
            result["uniform_10000_db"] = round(cell_db(uniform)[0], 2)
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
