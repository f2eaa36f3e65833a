"""Why γ = 1 nets stall, and what a training choice does to the test NMSE (issue 17, item 1).

Run:  python benchmarks/study_stalls.py [--quick] [--epochs 5000] [--inits 4] [--draws 3]
                                        [--test-draws 100] [--paper-epochs 50000] [--sizes 25 50]
                                        [--trainings paper improved] [--weight-decay 0 1e-3]
                                        [--epochs-improved 5000 50000] [--decompose 5]
                                        [--decompose-inits 4] [--threads 1]

Part 1, on the data of ``ExperimentConfig()`` (seed 0: its S25 and S50 training sets, ten per
size, drawn in the order of ``run_experiment``, and its test sets), the paper's protocol at
``--epochs`` epochs:

* anatomy: per (set size, γ ∈ {0, 1}) the nets that stall (end above the stopping loss 0.01)
  and those that do not: their loss split into the value and the gradient term, their dead
  ReLUs (units inactive on every training state, per hidden layer) and their test NMSE;
* the loss along Adam's trajectory (γ = 1): median and largest training loss at a few epochs
  (runs to each epoch cap are prefixes of one run: the step size is constant);
* training choices (γ = 1): each trained from ``--inits`` initializations per training set
  (seeds ``100 r + i``): the cell for the first initialization, the cell when each set keeps
  its initialization of lowest training loss (what ``TrainConfig.restarts`` does), the
  spread of the test NMSE over initializations of the same set, and Spearman's rank
  correlation between training loss and test NMSE over those initializations.

Part 2 (``--draws D``): the targets.  For data seeds F … F+D−1 (``--first-draw F``, 0) the data of
``ExperimentConfig(set_sizes=(S,), seed=d)`` (ten training sets, then the test set), the
paper's protocol (``--paper-epochs``) and ``TrainConfig.improved()`` (at each cap of
``--epochs-improved``, default the preset's) with γ = 1; each cell is also scored on
``--test-draws`` further test sets drawn the same way (0: its own only).  Printed per draw: the
cell on its own test set, the share of (training draw, test draw) pairs that beat the paper's
Table 1, the spread (max − min of the per-net dB) and the CPU seconds per cell; then per size
and training the summary over draws (draws whose cell beats Table 1, cell dB and spread
quantiles, CPU s).  ``--weight-decay`` runs each training of ``--trainings`` once per value of
``TrainConfig.weight_decay`` (default: each training's own).

Part 3 (``--decompose D``): what the ten-net spread is made of.  For data seeds F … F+D−1, each
of the ten training sets is trained with ``TrainConfig.improved()`` (the first cap of
``--epochs-improved``) from ``--decompose-inits`` initializations; the spread between
initializations of one set (the optimizer's) and between the sets' median or best (the
data's), and the ten-net spread when each set keeps its lowest-loss initialization (restarts).

NMSE in dB as in the paper: 10·log10 of the NMSE averaged over a cell's ten nets.  The CPU
times are ``time.process_time`` (the machine may be shared).
"""

import argparse
import time
from dataclasses import replace

import numpy as np
import torch
from scipy.stats import spearmanr

import empc
from learn.data import label_by_lookup
from learn.experiments import PAPER_RESULTS, SAMPLERS
from learn.metrics import nmse, to_db
from learn.train import TrainConfig, train_ensemble

#: name -> TrainConfig keywords (besides max_epochs), γ = 1.
CHOICES = {
    "paper": {},
    "lr 3e-3": dict(lr=3e-3),
    "lr 3e-4": dict(lr=3e-4),
    "8-8": dict(hidden=(8, 8)),
    "32-32": dict(hidden=(32, 32)),
    "L-BFGS polish": dict(polish="lbfgs"),
    "kinks through data": dict(init="data"),
    "kinks through data + polish": dict(init="data", polish="lbfgs"),
    "weight decay 1e-4": dict(weight_decay=1e-4),
    "weight decay 1e-3": dict(weight_decay=1e-3),
    "weight decay 1e-2": dict(weight_decay=1e-2),
}
NETS = 10


class Problem:
    """The paper's double integrator, its partition and C∞, and draws of labelled data."""

    def __init__(self):
        self.mpc = empc.examples.double_integrator(N=3)
        self.partition = empc.solve_explicit(self.mpc.mpqp)
        self.C = empc.max_control_invariant_set(self.mpc.A, self.mpc.B, self.mpc.X, self.mpc.U)

    def draw(self, n, rng):
        """``n`` labelled states of one chain of the paper's walk from a uniform start."""
        x0 = empc.uniform_rejection(self.C, 1, rng=rng)[0]
        return label_by_lookup(self.partition, SAMPLERS["paper"](self.C, n, rng=rng, x0=x0))


def cell_db(nets, rows, test):
    """Per-net test NMSE in dB and the cell (10·log10 of the mean NMSE) of ``rows``."""
    per_net = np.array([nmse(nets.predict(i, test.x), test.u) for i in rows])
    return to_db(per_net), float(to_db(per_net.mean()))


def loss_terms(params, data):
    """The value and the gradient term of the loss (γ = 1) and the dead units per hidden layer."""
    h, J = data.x, np.broadcast_to(np.eye(data.nx), (len(data), data.nx, data.nx))
    dead = []
    for l, (W, b) in enumerate(params):
        h, J = h @ W.T + b, np.einsum("oi,nij->noj", W, J)
        if l < len(params) - 1:
            on = h > 0
            dead.append(int((~on.any(axis=0)).sum()))
            h, J = h * on, J * on[:, :, None]
    return float(((h - data.u) ** 2).sum()), float(((J - data.du) ** 2).sum()), dead


def anatomy(train, test, epochs):
    print(f"\n## Stalled and converged nets, the paper's protocol at {epochs} epochs (data seed 0)\n")
    print("| set | γ | nets stalled | loss: value / gradient term (median, stalled) | dead units per layer "
          "(mean, stalled / converged) | test dB (mean of dB, stalled / converged) | cell dB |")
    print("|---|---|---|---|---|---|---|")
    for s in train:
        nets = train_ensemble(train[s] * 2, [0.0] * NETS + [1.0] * NETS, list(range(NETS)) * 2,
                              TrainConfig(max_epochs=epochs))
        for g, rows in ((0, range(NETS)), (1, range(NETS, 2 * NETS))):
            db, cell = cell_db(nets, rows, test[s])
            terms = [loss_terms(nets.params[i], train[s][i % NETS]) for i in rows]
            stalled = np.array([nets.final_loss[i] > 0.01 for i in rows])
            value = np.array([t[0] for t in terms])
            grad = np.array([t[1] for t in terms])
            dead = np.array([t[2] for t in terms])

            def part(a, m, f):
                return f(a[m]) if m.any() else "–"

            print(f"| S{s} | {g} | {stalled.sum()} / {NETS} | "
                  f"{part(value, stalled, lambda a: f'{np.median(a):.3f}')} / "
                  f"{part(grad, stalled, lambda a: f'{np.median(a):.3f}')} | "
                  f"{part(dead, stalled, lambda a: str(np.round(a.mean(axis=0), 1).tolist()))} / "
                  f"{part(dead, ~stalled, lambda a: str(np.round(a.mean(axis=0), 1).tolist()))} | "
                  f"{part(db, stalled, lambda a: f'{a.mean():.1f}')} / "
                  f"{part(db, ~stalled, lambda a: f'{a.mean():.1f}')} | {cell:.1f} |", flush=True)


def trajectory(train, epochs):
    marks = sorted({e for e in (10, 100, 300, 1000, 3000, 10_000, epochs) if e <= epochs})
    print("\n## Training loss along Adam's trajectory (γ = 1): median / largest over the ten nets\n")
    print("| set | " + " | ".join(f"epoch {e}" for e in marks) + " |")
    print("|---|" + "---|" * len(marks))
    for s in train:
        row = []
        for e in marks:
            loss = train_ensemble(train[s], 1.0, list(range(NETS)), TrainConfig(max_epochs=e)).final_loss
            row.append(f"{np.median(loss):.3f} / {loss.max():.2f}")
        print(f"| S{s} | " + " | ".join(row) + " |", flush=True)


def choices(train, test, epochs, inits, names):
    print(f"\n## Training choices, γ = 1, {epochs} epochs, {inits} initializations per training set\n")
    print("| set | choice | cell dB, first init | cell dB, lowest training loss kept | training loss "
          "(median) | nets stalled | test-dB spread over inits (median over sets) | rank corr. training loss "
          "vs test NMSE (mean over sets) | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s in train:
        for name in names:
            start = time.process_time()
            nets = train_ensemble(train[s] * inits, 1.0, [100 * r + i for r in range(inits) for i in range(NETS)],
                                  TrainConfig(max_epochs=epochs, **CHOICES[name]))
            seconds = time.process_time() - start
            loss = nets.final_loss.reshape(inits, NETS)
            db = cell_db(nets, range(inits * NETS), test[s])[0].reshape(inits, NETS)
            first = float(to_db(np.mean(10 ** (db[0] / 10))))
            pick = np.argmin(loss, axis=0)
            kept = float(to_db(np.mean(10 ** (db[pick, np.arange(NETS)] / 10))))
            spread = np.median(db.max(axis=0) - db.min(axis=0))
            rho = np.nanmean([spearmanr(loss[:, i], db[:, i])[0] for i in range(NETS)]) if inits > 2 else np.nan
            print(f"| S{s} | {name} | {first:.1f} | {kept:.1f} | {np.median(loss):.3f} | {(loss > 0.01).sum()} / "
                  f"{loss.size} | {spread:.1f} | {rho:.2f} | {seconds:.0f} |", flush=True)


def targets(problem, sizes, draws, test_draws, paper_epochs, improved, trainings=("paper", "improved"),
            decays=(None,), first_draw=0):
    """Part 2: per set size and training, each training draw's cell and the summary over draws.

    ``improved`` is one :class:`TrainConfig` or a list of them (e.g. several epoch caps), each
    run as its own training.  Returns the summary rows (dicts), also printed as a table.
    """
    improved = [improved] if isinstance(improved, TrainConfig) else list(improved)
    caps = [c.max_epochs for c in improved]
    print(f"\n## Targets: γ = 1 over {draws} training draws × {test_draws} test draws "
          f"(paper: {paper_epochs} epochs; improved: {caps} epochs; weight decay {list(decays)})\n")
    print("| set | training | draw | cell dB (own test set) | pairs beating the paper | spread max − min per-net dB "
          "| std of per-net dB | worst net (dB) | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    summary = []
    for s in sizes:
        paper = PAPER_RESULTS["table1"][str(s)]["best_db"]
        bases = [("paper", TrainConfig(max_epochs=paper_epochs))] if "paper" in trainings else []
        if "improved" in trainings:
            # the label names the cap only where several are compared
            bases += [("improved" if len(improved) == 1 else f"improved {c.max_epochs} ep", c) for c in improved]
        # wd None keeps the training's own decay (the improved preset's 1e-3); a number replaces it
        runs = [(name if wd is None else f"{name}, wd {wd:g}", base if wd is None else replace(base, weight_decay=wd))
                for name, base in bases for wd in decays]
        for label, config in runs:
            beat, total, own, spreads, times = 0, 0, [], [], []
            for d in range(first_draw, first_draw + draws):
                train, tests = draw_data(problem, s, d, 1 + test_draws)
                start = time.process_time()
                nets = train_ensemble(train, 1.0, net_seeds(d), config)
                seconds = time.process_time() - start
                db, cell = cell_db(nets, range(NETS), tests[0])
                cells = np.array([cell_db(nets, range(NETS), t)[1] for t in tests])
                beat, total = beat + int((cells < paper).sum()), total + len(cells)
                own.append(cell), spreads.append(db.max() - db.min()), times.append(seconds)
                print(f"| S{s} | {label} | {d} | {cell:.1f} | {(cells < paper).sum()} / {len(cells)} | "
                      f"{db.max() - db.min():.1f} | {db.std():.1f} | {np.argmax(db)} ({db.max():.1f}) | "
                      f"{seconds:.0f} |", flush=True)
            print(f"| S{s} | {label} | all | – | **{beat} / {total} ({100 * beat / total:.0f} %)** | – | – | – | – |",
                  flush=True)
            own, spreads = np.array(own), np.array(spreads)
            summary.append(dict(size=s, training=label, draws=draws, paper_db=paper,
                                draws_beating=int((own < paper).sum()), pairs_beating=beat, pairs=total,
                                cell_db=own, spread_db=spreads, cpu_s=np.array(times)))
    print(f"\n## Summary over the {draws} training draws (cell and spread on each draw's own test set)\n")
    print("| set | training | draws beating Table 1 | pairs beating | cell dB min / median / mean / max "
          "| spread dB median / 90th pct. / max | draws with spread ≤ 3 dB | CPU s per cell min / median / max "
          "(total) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in summary:
        c, sp, t = r["cell_db"], r["spread_db"], r["cpu_s"]
        print(f"| S{r['size']} | {r['training']} | {r['draws_beating']} / {r['draws']} | "
              f"{r['pairs_beating']} / {r['pairs']} ({100 * r['pairs_beating'] / r['pairs']:.1f} %) | "
              f"{c.min():.1f} / {np.median(c):.1f} / {c.mean():.1f} / {c.max():.1f} | "
              f"{np.median(sp):.1f} / {np.percentile(sp, 90):.1f} / {sp.max():.1f} | {(sp <= 3).sum()} / {len(sp)} | "
              f"{t.min():.0f} / {np.median(t):.0f} / {t.max():.0f} ({t.sum():.0f}) |", flush=True)
    return summary


def decompose(problem, sizes, draws, first_draw, config, inits):
    """Part 3: the ten-net spread of a cell split into the optimizer's and the data's share.

    Each of a draw's ten training sets is trained from ``inits`` initializations (seeds
    ``net_seeds(d) + 100 r``; r = 0 are part 2's nets).  Per draw, on its own test set:

    * ten-net spread (max − min of per-net dB) with the first initialization (part 2's cell),
      and when each set keeps its lowest-training-loss initialization among the first 3 or
      all ``inits`` (the rule of ``TrainConfig.restarts``, other seeds);
    * optimizer: the spread over the initializations of one set (median and largest over the
      ten sets);
    * data: the spread over the ten sets of each set's median, and of each set's best, test dB
      over its initializations (the best is an oracle: what no choice by training loss beats).

    Returns the per-draw rows (dicts), also printed.
    """
    print(f"\n## The ten-net spread split (γ = 1, {config.max_epochs} epochs, {inits} initializations per set)\n")
    print("| set | draw | spread, init 0 | spread, lowest loss of 3 / of all | spread between inits of a set, median "
          "/ max over sets | spread between sets of the per-set median / best | cell dB init 0 / lowest loss of 3 / "
          "per-set best | CPU s |")
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    for s in sizes:
        for d in range(first_draw, first_draw + draws):
            train, tests = draw_data(problem, s, d, 1)
            start = time.process_time()
            nets = train_ensemble(train * inits, 1.0, [x + 100 * r for r in range(inits) for x in net_seeds(d)],
                                  config)
            seconds = time.process_time() - start
            db = cell_db(nets, range(inits * NETS), tests[0])[0].reshape(inits, NETS)
            loss = nets.final_loss.reshape(inits, NETS)

            def kept(k, db=db, loss=loss):
                return db[np.argmin(loss[:k], axis=0), np.arange(NETS)]

            def cell(a):
                return float(to_db(np.mean(10 ** (a / 10))))

            def spread(a):
                return float(a.max() - a.min())

            within = db.max(axis=0) - db.min(axis=0)
            row = dict(size=s, draw=d, first=spread(db[0]), kept3=spread(kept(min(3, inits))),
                       kept_all=spread(kept(inits)), within_median=float(np.median(within)),
                       within_max=float(within.max()), between_median=spread(np.median(db, axis=0)),
                       between_best=spread(db.min(axis=0)), cell_first=cell(db[0]),
                       cell_kept3=cell(kept(min(3, inits))), cell_best=cell(db.min(axis=0)), cpu_s=seconds)
            rows.append(row)
            print(_decompose_line(s, d, row), flush=True)
        mine = [r for r in rows if r["size"] == s]
        med = {k: np.median([r[k] for r in mine]) for k in mine[0] if k not in ("size", "draw")}
        print(_decompose_line(s, "median", med), flush=True)
    return rows


def _decompose_line(size, draw, row):
    """One row of part 3's table: a draw's figures, or their medians."""
    return (f"| S{size} | {draw} | {row['first']:.1f} | {row['kept3']:.1f} / {row['kept_all']:.1f} | "
            f"{row['within_median']:.1f} / {row['within_max']:.1f} | {row['between_median']:.1f} / "
            f"{row['between_best']:.1f} | {row['cell_first']:.1f} / {row['cell_kept3']:.1f} / "
            f"{row['cell_best']:.1f} | {row['cpu_s']:.0f} |")


def draw_data(problem, size, d, tests):
    """Data seed ``d``'s ten training sets of ``size`` states and ``tests`` test sets of 100, in
    the order ``ExperimentConfig(set_sizes=(size,), seed=d)`` draws them (training sets first)."""
    rng = np.random.default_rng(d)
    train = [problem.draw(size, rng) for _ in range(NETS)]
    return train, [problem.draw(100, rng) for _ in range(tests)]


def net_seeds(d):
    """The initialization seeds of draw ``d``'s ten nets in parts 2 and 3."""
    return [d * 1_000_003 + i for i in range(NETS)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small run (about a minute): settings for a smoke test")
    ap.add_argument("--epochs", type=int, default=5000, help="epoch cap of part 1 (the paper: 50,000)")
    ap.add_argument("--inits", type=int, default=4, help="initializations per training set in part 1")
    ap.add_argument("--only", nargs="*", choices=list(CHOICES), help="training choices of part 1 to run")
    ap.add_argument("--skip-part1", action="store_true")
    ap.add_argument("--draws", type=int, default=0, help="training draws of part 2 (0: skip it)")
    ap.add_argument("--first-draw", type=int, default=0, help="data seed of part 2's first training draw")
    ap.add_argument("--test-draws", type=int, default=100, help="further test sets per training draw in part 2")
    ap.add_argument("--paper-epochs", type=int, default=50_000, help="epoch cap of the paper's protocol in part 2")
    ap.add_argument("--sizes", type=int, nargs="+", default=[25, 50], help="set sizes of part 2")
    ap.add_argument("--trainings", nargs="+", choices=["paper", "improved"], default=["paper", "improved"],
                    help="trainings of part 2")
    ap.add_argument("--weight-decay", type=float, nargs="+", default=[None],
                    help="values of TrainConfig.weight_decay in part 2, each with every training "
                         "(default: each training's own, 0 for the paper's, 1e-3 for the improved)")
    ap.add_argument("--epochs-improved", type=int, nargs="+",
                    help="epoch caps of TrainConfig.improved() in parts 2 and 3, each its own training in part 2 "
                         "(default: the preset's 50,000; part 3 takes the first)")
    ap.add_argument("--decompose", type=int, default=0,
                    help="training draws of part 3, from --first-draw on (0: skip it)")
    ap.add_argument("--decompose-inits", type=int, default=4, help="initializations per training set in part 3")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (1: the CPU times are per core, and the machine may be shared)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.quick:
        args.epochs, args.inits, args.paper_epochs, args.test_draws = 300, 3, 300, 5
        args.draws, args.sizes, args.epochs_improved = max(args.draws, 1), [25], [300]
    improved = [TrainConfig.improved(**({} if e is None else dict(max_epochs=e)))
                for e in (args.epochs_improved or [None])]

    problem = Problem()
    if not args.skip_part1:
        rng = np.random.default_rng(0)  # the draws of run_experiment(ExperimentConfig()), in its order
        sets = {s: [problem.draw(s, rng) for _ in range(NETS)] for s in (25, 50, 100)}
        tests = {s: problem.draw(100, rng) for s in (25, 50, 100)}
        train = {s: sets[s] for s in (25, 50)}
        anatomy(train, tests, args.epochs)
        trajectory(train, args.epochs)
        choices(train, tests, args.epochs, args.inits, args.only or list(CHOICES))
    if args.draws:
        targets(problem, args.sizes, args.draws, args.test_draws, args.paper_epochs, improved, args.trainings,
                args.weight_decay, args.first_draw)
    if args.decompose:
        decompose(problem, args.sizes, args.decompose, args.first_draw, improved[0], args.decompose_inits)


if __name__ == "__main__":
    main()
