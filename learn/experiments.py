"""The paper's experiment: NMSE against γ and set size, and the closed-loop cost J.

Winqvist, Venkitaraman & Wahlberg, Section 6: the double integrator of
:func:`empc.examples.double_integrator` (N = 3, R = 10), states sampled from C∞ by
hit-and-run, three sets of ten nets trained on 25, 50 and 100 samples for each
γ ∈ {0, 0.1, 1, 10}, NMSE on 100 test states per set, and J over 100 closed-loop
trajectories of three steps for {S25, γ=1} and {S100, γ=0}.
"""

import platform
import time
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

import empc
from empc.validation import as_count, as_positive
from empc.exceptions import ArgumentError, DimensionError, InvalidValueError
from empc.simulate import SafetyProjection, normalized_cost, simulate

from .data import label_by_lookup
from .metrics import nmse, to_db
from .regions import compare_with_partition, linear_regions
from .train import TrainConfig, train_ensemble

__all__ = ["ExperimentConfig", "PAPER_RESULTS", "SAMPLERS", "gamma_key", "run_experiment"]

#: The paper's reported numbers (Tables 1 and 2).
PAPER_RESULTS = {
    "table1": {"25": {"gamma0_db": 2.5285, "best_db": -9.8901, "best_gamma": 1.0},
               "50": {"gamma0_db": -0.8165, "best_db": -19.5597, "best_gamma": 1.0},
               "100": {"gamma0_db": 2.1549, "best_db": -34.3113, "best_gamma": 1.0}},
    "table2": {"S25_gamma1": 13.3483, "S100_gamma0": 12.2070},
}

#: State samplers by name: the paper's one-sided walk (every step kept, as in its
#: Algorithm 1), or the uniform full-chord hit-and-run, thinned to every 10th step so that
#: a small training set is not a string of neighbouring states.
SAMPLERS = {"paper": empc.paper_hit_and_run, "uniform": partial(empc.hit_and_run, thin=10)}

#: The two closed-loop settings the paper compares: (label, set size, γ).
COST_SETTINGS = (("S25_gamma1", 25, 1.0), ("S100_gamma0", 100, 0.0))


def gamma_key(gamma):
    """The JSON key of a γ value: ``0``, ``0.1``, ``1``, ``10``."""
    return f"{float(gamma):g}"


@dataclass(frozen=True)
class ExperimentConfig:
    """Settings of the paper's experiment; the defaults are the paper's full protocol.

    Attributes
    ----------
    set_sizes : tuple of int
        Training-set sizes (one set of nets each).
    gammas : tuple of float
        Gradient-term weights.
    nets_per_set : int
        Nets (and independent training sets) per set size; each γ reuses them, so γ's are
        compared on the same data and initial weights.
    test_size : int
        Test states per set size.
    n_trajectories : int
        Initial states for the closed-loop cost.
    sim_steps : int
        Closed-loop steps (the paper's N = 3).
    sampler : str
        ``"paper"`` (Algorithm 1, as the paper did) or ``"uniform"`` (full-chord hit-and-run).
    train : TrainConfig
    seed : int
    grad_tol : float
        A net's gradient "matches" the law's where every entry of ``∂μ/∂x − K`` is within this
        (for the area share reported with the linear regions).
    """

    set_sizes: tuple = (25, 50, 100)
    gammas: tuple = (0.0, 0.1, 1.0, 10.0)
    nets_per_set: int = 10
    test_size: int = 100
    n_trajectories: int = 100
    sim_steps: int = 3
    sampler: str = "paper"
    train: TrainConfig = field(default_factory=TrainConfig)
    seed: int = 0
    grad_tol: float = 0.05

    def __post_init__(self):
        if self.sampler not in SAMPLERS:
            raise InvalidValueError(f"sampler must be one of {sorted(SAMPLERS)}, got {self.sampler!r}")
        if not self.set_sizes or not self.gammas:
            raise DimensionError("set_sizes and gammas must be non-empty")
        for s in self.set_sizes:
            as_count(s, "set_sizes", minimum=1)
        for g in self.gammas:
            as_positive(g, "gammas", strict=False)
        for name in ("nets_per_set", "test_size", "n_trajectories", "sim_steps"):
            as_count(getattr(self, name), name, minimum=1)
        as_count(self.seed, "seed")
        as_positive(self.grad_tol, "grad_tol", strict=False)
        if not isinstance(self.train, TrainConfig):
            raise ArgumentError(f"train must be a TrainConfig, got {type(self.train).__name__}")

    @classmethod
    def quick(cls, **overrides):
        """A small version for tests and notebooks: the same pipeline in seconds."""
        settings = dict(set_sizes=(25, 100), gammas=(0.0, 1.0), nets_per_set=3, n_trajectories=20,
                        train=TrainConfig(max_epochs=300))
        settings.update(overrides)
        return cls(**settings)


def _sample(C, n, rng, sampler):
    """``n`` states from C∞ by one chain that starts at a uniformly random point."""
    x0 = empc.uniform_rejection(C, 1, rng=rng)[0]
    return SAMPLERS[sampler](C, n, rng=rng, x0=x0)


def _closed_loop(mpc, policies, x0, steps):
    """J per trajectory averaged over ``policies``, with their constraint violations summed."""
    Js, state_viol, input_viol = [], 0, 0
    for policy in policies:
        traj = simulate(mpc.A, mpc.B, policy, x0, steps)
        Js.append(normalized_cost(mpc, traj))
        sv, iv = traj.violations(mpc.X, mpc.U)
        state_viol, input_viol = state_viol + int(sv.sum()), input_viol + int(iv.sum())
    J = np.mean(Js, axis=0)
    return {"mean": float(np.nanmean(J)), "per_trajectory": J.tolist(), "state_violations": state_viol,
            "input_violations": input_viol}


def run_experiment(config=ExperimentConfig(), *, callback=None):
    """Run the paper's experiment and return its results as a JSON-ready dict.

    Parameters
    ----------
    config : ExperimentConfig
    callback : callable, optional
        Passed to :func:`learn.train.train_ensemble` (progress reporting).

    Returns
    -------
    dict
        ``nmse_db[set_size][gamma]`` with ``mean`` (10 log10 of the NMSE averaged over the
        nets, the paper's Figure 2 quantity), ``std`` and ``min`` of the per-net NMSE in dB and
        ``per_net`` (and ``mean_of_db``, the average of the per-net dB values); ``table1`` (per
        set: NMSE at γ = 0 and at the best γ); ``cost[label]``
        with ``mean`` J over the trajectories (each trajectory's J averaged over the nets),
        ``per_trajectory`` and constraint-violation counts, also ``with_projection``;
        ``cost["mpc"]`` for the exact law; ``linear_regions[set_size][gamma]``, per net, its
        activation regions and affine pieces on C∞, the exact worst-case error against the
        explicit law and the area share where its gradient matches; the configuration,
        versions and wall times.
    """
    start = time.perf_counter()
    rng = np.random.default_rng(config.seed)
    mpc = empc.examples.double_integrator(N=3)
    partition = empc.solve_explicit(mpc.mpqp)
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)

    train_sets = {s: [label_by_lookup(partition, _sample(C, s, rng, config.sampler))
                      for _ in range(config.nets_per_set)] for s in config.set_sizes}
    test_sets = {s: label_by_lookup(partition, _sample(C, config.test_size, rng, config.sampler))
                 for s in config.set_sizes}
    x0_cost = _sample(C, config.n_trajectories, rng, config.sampler)

    cells, datasets, gammas, seeds = [], [], [], []
    for si, s in enumerate(config.set_sizes):
        for g in config.gammas:
            for j in range(config.nets_per_set):
                cells.append((s, g, j))
                datasets.append(train_sets[s][j])
                gammas.append(g)
                seeds.append(config.seed * 1_000_003 + si * 1000 + j)  # same init for every γ
    trained = train_ensemble(datasets, gammas, seeds, config.train, callback=callback)

    nmse_db, table1, training = {}, {}, {}
    for s in config.set_sizes:
        sk = str(s)
        nmse_db[sk], training[sk] = {}, {}
        for g in config.gammas:
            idx = [i for i, (cs, cg, _) in enumerate(cells) if cs == s and cg == g]
            vals = np.array([nmse(trained.predict(i, test_sets[s].x), test_sets[s].u) for i in idx])
            db = to_db(vals)
            nmse_db[sk][gamma_key(g)] = {"mean": float(to_db(vals.mean())), "mean_of_db": float(db.mean()),
                                         "std": float(db.std()), "min": float(db.min()), "per_net": db.tolist()}
            training[sk][gamma_key(g)] = {"epochs": trained.epochs[idx].tolist(),
                                          "converged": int(trained.converged[idx].sum()),
                                          "final_loss": trained.final_loss[idx].tolist()}
        row = nmse_db[sk]
        best = min((g for g in config.gammas if g > 0), key=lambda g: row[gamma_key(g)]["mean"], default=None)
        table1[sk] = {"gamma0_db": row.get("0", {}).get("mean"),
                      "best_db": None if best is None else row[gamma_key(best)]["mean"], "best_gamma": best}

    regions = {}
    for i, (s, g, _) in enumerate(cells):
        cmp = compare_with_partition(linear_regions(trained.net(i), C), partition, grad_tol=config.grad_tol)
        regions.setdefault(str(s), {}).setdefault(gamma_key(g), []).append(
            {"regions": cmp.n_regions, "pieces": cmp.n_pieces, "worst_case_error": cmp.worst_case_error,
             "gradient_match_share": cmp.gradient_match_share})

    projection = SafetyProjection(mpc.A, mpc.B, C, mpc.U)
    cost = {}
    for label, s, g in COST_SETTINGS:
        nets = [partial(trained.predict, i) for i, (cs, cg, _) in enumerate(cells) if cs == s and cg == g]
        if nets:
            safe = [lambda x, net=net: projection(x, net(x)) for net in nets]
            cost[label] = {**_closed_loop(mpc, nets, x0_cost, config.sim_steps),
                           "with_projection": _closed_loop(mpc, safe, x0_cost, config.sim_steps)}
    cost["mpc"] = _closed_loop(mpc, [partition.evaluate], x0_cost, config.sim_steps)
    cost["mpc"]["left_feasible_set"] = int(np.isnan(cost["mpc"]["per_trajectory"]).sum())

    cfg = asdict(config)
    return {
        "config": cfg,
        "versions": {"empc": empc.__version__, "numpy": np.__version__, "python": platform.python_version(),
                     "torch": __import__("torch").__version__, "machine": platform.machine(),
                     "processor": platform.processor() or platform.machine()},
        "partition": {"regions": len(partition.regions), "laws": partition.n_laws,
                      "c_inf_area": float(C.volume())},
        "nmse_db": nmse_db,
        "table1": table1,
        "cost": cost,
        "training": training,
        "linear_regions": regions,
        "train_wall_time_s": trained.wall_time,
        "wall_time_s": time.perf_counter() - start,
        "paper": PAPER_RESULTS,
    }
