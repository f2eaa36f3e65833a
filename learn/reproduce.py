"""``empc-reproduce``: run the paper's experiment and write its tables, figures and numbers.

Usage::

    empc-reproduce                 # the paper's full protocol (120 nets, ≤ 50,000 epochs)
    empc-reproduce --quick         # a small version (seconds)
    empc-reproduce --system coupled_masses --quick   # the same protocol on the 4-state masses
    empc-reproduce --training improved   # data-placed kinks, an L-BFGS polish, weight decay (TrainConfig.improved)
    empc-reproduce --system coupled_masses --gradient-weights capped   # no steep state decides the fit
    empc-reproduce --weight-decay 1e-3   # an L2 penalty on the weights (beyond the paper)
    python -m learn.reproduce --out results/ --seed 0
"""

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from .experiments import SYSTEMS, ExperimentConfig, gamma_key, run_experiment
from .models import DEFAULT_HIDDEN
from .train import IMPROVED

__all__ = ["main", "markdown_tables", "write_outputs"]


def _fmt(x, digits=2):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def markdown_tables(results):
    """The paper's two tables with ours beside them (on the paper's problem), as Markdown."""
    paper = results.get("paper") or {"table1": {}, "table2": {}}
    paper1, paper2 = paper["table1"], paper["table2"]
    out = ["## Table 1: test NMSE [dB] (mean over the nets of each set)", "",
           "| Set | γ = 0 (ours) | γ = 0 (paper) | best γ > 0 (ours) | best γ (ours) | best γ > 0 (paper) |",
           "|---|---|---|---|---|---|"]
    for size, row in results["table1"].items():
        p = paper1.get(size, {})
        out.append(f"| S{size} | {_fmt(row['gamma0_db'])} | {_fmt(p.get('gamma0_db'))} | {_fmt(row['best_db'])} | "
                   f"{'–' if row['best_gamma'] is None else gamma_key(row['best_gamma'])} | "
                   f"{_fmt(p.get('best_db'))} (γ = {gamma_key(p['best_gamma']) if p else '–'}) |")
    out += ["", "Full grid (mean / std over nets, dB):", "",
            "| Set | " + " | ".join(f"γ = {g}" for g in next(iter(results["nmse_db"].values()))) + " |",
            "|---|" + "---|" * len(next(iter(results["nmse_db"].values())))]
    for size, row in results["nmse_db"].items():
        out.append(f"| S{size} | " + " | ".join(f"{_fmt(c['mean'])} ± {_fmt(c['std'])}" for c in row.values()) + " |")
    out += ["", "## Table 2: normalized closed-loop cost J (mean over the test trajectories)", "",
            "| Setting | J (ours) | J with safety projection (ours) | J (paper) | state / input violations "
            "(ours, plain → projected) |",
            "|---|---|---|---|---|"]
    for label, entry in results["cost"].items():
        proj = entry.get("with_projection")
        viol = f"{entry['state_violations']} / {entry['input_violations']}"
        if proj is not None:
            viol += f" → {proj['state_violations']} / {proj['input_violations']}"
        out.append(f"| {label} | {_fmt(entry['mean'], 4)} | {_fmt(proj['mean'], 4) if proj else '–'} | "
                   f"{_fmt(paper2.get(label), 4) if label in paper2 else '–'} | {viol} |")
    if not results.get("linear_regions"):
        return "\n".join(out) + "\n"
    part = results["partition"]
    out += ["", f"## Linear regions of the trained nets on C∞ (the exact law: {part['regions']} critical regions, "
                f"{part['laws']} distinct laws)", "",
            "| Set | γ | regions (mean) | affine pieces (mean) | worst-case error max‖μ − u*‖ (mean / max) | "
            f"area share with matching gradient (mean, tol {results['config']['grad_tol']:g}) |",
            "|---|---|---|---|---|---|"]
    for size, row in results.get("linear_regions", {}).items():
        for g, nets in row.items():
            worst = [n["worst_case_error"] for n in nets]
            out.append(f"| S{size} | {g} | {_mean(nets, 'regions'):.1f} | {_mean(nets, 'pieces'):.1f} | "
                       f"{sum(worst) / len(worst):.3f} / {max(worst):.3f} | "
                       f"{_mean(nets, 'gradient_match_share'):.3f} |")
    return "\n".join(out) + "\n"


def _mean(nets, key):
    return sum(n[key] for n in nets) / len(nets)


def write_outputs(results, out):
    """Write ``results.json``, ``tables.md`` and the figures ``nmse_vs_gamma.png``,
    ``nmse_vs_samples.png`` and ``cost_per_trajectory.png``.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot_cost_per_trajectory, plot_nmse_vs_gamma, plot_nmse_vs_samples

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures = {"nmse_vs_gamma.png": plot_nmse_vs_gamma, "nmse_vs_samples.png": plot_nmse_vs_samples,
               "cost_per_trajectory.png": plot_cost_per_trajectory}
    files = [out / "results.json", out / "tables.md", *(out / name for name in figures)]
    files[0].write_text(json.dumps(results, indent=1))
    files[1].write_text(markdown_tables(results))
    for path, plot in zip(files[2:], figures.values()):
        fig, ax = plt.subplots(figsize=(6, 4))
        plot(results, ax=ax)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return files


class _ProgressBar:
    """A one-line text progress bar on stderr, fed by the trainer's callback."""

    def __init__(self, total_steps, width=30, stream=sys.stderr):
        self.total, self.width, self.stream, self.start = total_steps, width, stream, time.perf_counter()

    def __call__(self, step, active, n_nets):
        frac = min(step / self.total, 1.0)
        bar = "#" * int(frac * self.width)
        self.stream.write(f"\rtraining [{bar:<{self.width}}] step {step}/{self.total}, "
                          f"{active}/{n_nets} nets running, {time.perf_counter() - self.start:.0f} s")
        self.stream.flush()
        if active == 0:
            self.stream.write("\n")


def main(argv=None):
    """Entry point of ``empc-reproduce``; returns the process exit code."""
    parser = argparse.ArgumentParser(prog="empc-reproduce", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="results", help="output folder (default: results/)")
    parser.add_argument("--quick", action="store_true", help="a small, fast version of the experiment")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    parser.add_argument("--system", choices=sorted(SYSTEMS), default="double_integrator",
                        help="the MPC problem (default: the paper's double integrator)")
    parser.add_argument("--sampler", choices=["paper", "uniform"], default="paper",
                        help="state sampler: the paper's Algorithm 1 (default) or uniform hit-and-run")
    parser.add_argument("--hidden", type=int, nargs="+", default=None, metavar="WIDTH",
                        help=f"hidden widths (default {' '.join(map(str, DEFAULT_HIDDEN))})")
    parser.add_argument("--lr-final", type=float, default=None,
                        help="decay Adam's step size geometrically to this by the epoch cap (default: constant)")
    parser.add_argument("--keep-best", action="store_true",
                        help="keep each net's iterate with the lowest training loss (default: the last)")
    parser.add_argument("--training", choices=["paper", "improved"], default="paper",
                        help="the paper's protocol (default) or TrainConfig.improved()'s settings on top of it")
    parser.add_argument("--gradient-weights", choices=["uniform", "capped"], default=None,
                        help="each sample's weight in the gradient term: uniform (the paper's) or capped at a "
                             "typical sample's (TrainConfig.gradient_weights)")
    parser.add_argument("--weight-decay", type=float, default=None, metavar="LAMBDA",
                        help="L2 penalty on the weight matrices (TrainConfig.weight_decay; the paper's: 0); "
                             "1e-3 and 1e-2 beat Table 1 in all 606 pairs of draws measured at S25 and S50 "
                             "(benchmarks/RESULTS.md)")
    parser.add_argument("--no-progress", action="store_true", help="do not draw the progress bar")
    args = parser.parse_args(argv)
    make = ExperimentConfig.quick if args.quick else ExperimentConfig
    train = make().train
    if args.training == "improved":
        train = replace(train, **IMPROVED)  # on top of --quick's epoch cap
    given = dict(hidden=tuple(args.hidden) if args.hidden else None, lr_final=args.lr_final,
                 keep_best=args.keep_best or None, gradient_weights=args.gradient_weights,
                 weight_decay=args.weight_decay)
    train = replace(train, **{k: v for k, v in given.items() if v is not None})
    config = make(seed=args.seed, sampler=args.sampler, train=train)
    steps = max(-(-s // config.train.batch_size) for s in config.set_sizes) * config.train.max_epochs
    # the paper's problem is run as run_experiment's default, so its paper columns are kept
    mpc = None if args.system == "double_integrator" else SYSTEMS[args.system]()
    results = run_experiment(config, mpc=mpc, callback=None if args.no_progress else _ProgressBar(steps))
    files = write_outputs(results, args.out)
    print(markdown_tables(results))
    print(f"wall time {results['wall_time_s']:.1f} s; wrote " + ", ".join(str(f) for f in files))
    return 0


if __name__ == "__main__":
    sys.exit(main())
