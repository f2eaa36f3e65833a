"""Does gradient data help in more states?  The paper's protocol on a 4- or 6-state MPC problem.

Run:  python benchmarks/study_learning.py [--quick] [--system coupled_masses|six_state]
                                          [--training paper|<TrainConfig preset>] [--epochs E]
                                          [--hidden W ...] [--batch-size B] [--nets K]
                                          [--gradient-weights uniform|capped]
                                          [--set-sizes S ...] [--gammas G ...] [--test-size T]
                                          [--seed S] [--out DIR]

For each training-set size and each γ, ``--nets`` nets are trained on their own training sets
(drawn by uniform hit-and-run on the problem's feasible set, ``ExperimentConfig.sample_set =
"auto"``), labelled by the explicit law (or by the online QP where the partition cannot be
computed within the limits), and scored on one test set per size (``--test-size`` uniform
states).  The closed-loop cost J, with and without the safety projection, is measured for
γ = 0 and γ = 1 at every size.  ``--training`` names the training protocol: ``paper``
(``TrainConfig()``) or a preset classmethod of :class:`learn.TrainConfig` (e.g. ``improved``),
called with no arguments; ``--epochs``, ``--hidden`` and ``--batch-size`` then override it.

Prints the NMSE table (mean ± std over the nets, dB) and the wall times; writes
``results.json``, ``tables.md`` and the figures ``nmse_vs_samples.png``, ``nmse_vs_gamma.png``
and ``cost_per_trajectory.png`` to ``--out`` (default ``results/study_<system>``).
"""

import argparse
import sys
import time
from dataclasses import replace

import learn
from learn.experiments import SYSTEMS, ExperimentConfig, gamma_key, run_experiment
from learn.reproduce import write_outputs

FULL = dict(set_sizes=(25, 50, 100, 200, 500, 1000), gammas=(0.0, 0.1, 1.0, 10.0), nets=3, test_size=2000,
            n_trajectories=100)
QUICK = dict(set_sizes=(25, 100), gammas=(0.0, 1.0), nets=2, test_size=500, n_trajectories=20, epochs=200)


def training_preset(name):
    """``TrainConfig()`` for ``"paper"``, else the preset ``TrainConfig.<name>()``.

    Raises
    ------
    ValueError
        If ``TrainConfig`` has no such preset (or it does not return a TrainConfig).
    """
    if name == "paper":
        return learn.TrainConfig()
    preset = getattr(learn.TrainConfig, name, None)
    config = preset() if callable(preset) and not name.startswith("_") else None
    if not isinstance(config, learn.TrainConfig):
        raise ValueError(f"learn.TrainConfig has no preset {name!r} (a classmethod returning a TrainConfig)")
    return config


def nmse_table(results):
    """The NMSE grid (rows: set sizes, columns: γ) as Markdown, mean ± std over the nets in dB."""
    rows = results["nmse_db"]
    gammas = list(next(iter(rows.values())))
    out = ["| samples | " + " | ".join(f"γ = {g}" for g in gammas) + " |", "|---|" + "---|" * len(gammas)]
    for size, row in rows.items():
        out.append(f"| {size} | " + " | ".join(f"{row[g]['mean']:.2f} ± {row[g]['std']:.2f}" for g in gammas) + " |")
    return "\n".join(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="two set sizes, two γ, two nets, 200 epochs")
    parser.add_argument("--system", choices=sorted(set(SYSTEMS) - {"double_integrator"}), default="coupled_masses")
    parser.add_argument("--training", default="paper", help="'paper' or the name of a TrainConfig preset")
    parser.add_argument("--epochs", type=int, default=None, help="epoch cap (default: the preset's)")
    parser.add_argument("--hidden", type=int, nargs="+", default=None, metavar="WIDTH")
    parser.add_argument("--batch-size", type=int, default=None)
    parser.add_argument("--gradient-weights", choices=["uniform", "capped"], default=None,
                        help="each sample's weight in the gradient term (TrainConfig.gradient_weights)")
    parser.add_argument("--nets", type=int, default=None, help="nets per cell")
    parser.add_argument("--set-sizes", type=int, nargs="+", default=None)
    parser.add_argument("--gammas", type=float, nargs="+", default=None)
    parser.add_argument("--test-size", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    try:
        train = training_preset(args.training)
    except ValueError as exc:
        parser.error(str(exc))
    plan = {**FULL, **(QUICK if args.quick else {})}
    overrides = {"max_epochs": args.epochs or plan.get("epochs"), "hidden": args.hidden and tuple(args.hidden),
                 "batch_size": args.batch_size, "gradient_weights": args.gradient_weights}
    train = replace(train, **{k: v for k, v in overrides.items() if v is not None})
    sizes = tuple(args.set_sizes or plan["set_sizes"])
    gammas = tuple(args.gammas or plan["gammas"])
    cost = tuple((f"S{s}_gamma{gamma_key(g)}", s, g) for s in sizes for g in (0.0, 1.0) if g in gammas)
    config = ExperimentConfig(set_sizes=sizes, gammas=gammas, nets_per_set=args.nets or plan["nets"],
                              test_size=args.test_size or plan["test_size"], n_trajectories=plan["n_trajectories"],
                              sampler="uniform", train=train, seed=args.seed, cost_settings=cost)
    start = time.perf_counter()
    results = run_experiment(config, mpc=SYSTEMS[args.system]())
    results["study"] = {"system": args.system, "training": args.training, "quick": args.quick}
    files = write_outputs(results, args.out or f"results/study_{args.system}")
    p = results["problem"]
    print(f"{args.system}: nx = {p['nx']}, nu = {p['nu']}, N = {p['N']}, states from the {p['sample_set']} set, "
          f"labels by {p['labels']}; training {args.training}: {train}")
    print(nmse_table(results))
    print("\n| setting | J | J projected | violations (state/input) plain → projected | no safe input |")
    print("|---|---|---|---|---|")
    for name, c in results["cost"].items():
        proj = c.get("with_projection", {})
        print(f"| {name} | {c['mean']:.4f} | {proj.get('mean', float('nan')):.4f} | "
              f"{c['state_violations']}/{c['input_violations']} → {proj.get('state_violations', '–')}/"
              f"{proj.get('input_violations', '–')} | {proj.get('projection_infeasible', '–')} |")
    print(f"\nwall times: setup {results['setup_wall_time_s']:.1f} s, labels {results['label_wall_time_s']:.2f} s "
          f"({results['labels_per_second']:.0f} labels/s), training {results['train_wall_time_s']:.1f} s, "
          f"total {time.perf_counter() - start:.1f} s")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


if __name__ == "__main__":
    sys.exit(main())
