"""The paper's experiment, on its double integrator or on any linear MPC problem.

Winqvist, Venkitaraman & Wahlberg, Section 6: the double integrator of
:func:`empc.examples.double_integrator` (N = 3, R = 10), states sampled from C∞ by
hit-and-run, three sets of ten nets trained on 25, 50 and 100 samples for each
γ ∈ {0, 0.1, 1, 10}, NMSE on 100 test states per set, and J over 100 closed-loop
trajectories of three steps for {S25, γ=1} and {S100, γ=0}.  That is what
``run_experiment()`` runs; ``run_experiment(config, mpc=...)`` runs the same protocol on
another problem, with the sample set, the labels and the linear-region comparison chosen
to suit its dimension (:class:`ExperimentConfig`).
"""

import platform
import time
from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np

import empc
from empc.validation import as_count, as_positive
from empc.exceptions import ArgumentError, DimensionError, InfeasibleError, InvalidValueError
from empc.simulate import SafetyProjection, normalized_cost, simulate

from .data import label_by_lookup, label_by_online_qp
from .metrics import nmse, to_db
from .regions import compare_with_partition, linear_regions
from .train import TrainConfig, train_ensemble

__all__ = ["ExperimentConfig", "LABELS", "PAPER_RESULTS", "SAMPLERS", "SAMPLE_SETS", "SYSTEMS", "gamma_key",
           "run_experiment"]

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

#: Named problems for the command line and the study script: the paper's, the 4-state
#: coupled masses (469 regions) and a random 6-state problem (4,527 regions, 2 inputs).
SYSTEMS = {"double_integrator": partial(empc.examples.double_integrator, N=3),
           "coupled_masses": partial(empc.examples.coupled_masses, N=5),
           "six_state": partial(empc.examples.random_mpc, 0, nx=6, N=3)}

#: The two closed-loop settings the paper compares: (label, set size, γ).
COST_SETTINGS = (("S25_gamma1", 25, 1.0), ("S100_gamma0", 100, 0.0))

#: Where states are drawn: C∞ (the paper), the mpQP's N-step feasible set, or ``"auto"``:
#: C∞ for nx ≤ 2 and the feasible set above (C∞ of the 4-state coupled masses did not
#: converge within 15 minutes, against 1-11 s for its whole partition; see ExperimentConfig).
SAMPLE_SETS = ("auto", "c_inf", "feasible")

#: How states are labelled: by the partition, by the online QP (DAQP + KKT), or ``"auto"``:
#: the partition when it is given or its solve completes within the configured limits.
LABELS = ("auto", "lookup", "online_qp")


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
    sample_set : str
        Where training, test and initial states are drawn, and the safe set of the safety
        projection: ``"c_inf"`` (the maximal control invariant set, as the paper), ``"feasible"``
        (the mpQP's feasible set: the partition's domain, or the projection
        :meth:`empc.MPQP.feasible_set` without a partition), or ``"auto"``: C∞ for nx ≤ 2, the
        feasible set above.  C∞ is an iteration of projections whose size grows with each
        step: for the 4-state :func:`empc.examples.coupled_masses` it had not converged after
        15 minutes (2 GB, a loaded 2-core machine), while the partition, and with it the
        feasible set, takes 1-11 s.  The feasible set need not be control invariant (without a
        terminal set even the exact law can leave it), so a projected policy can find no safe
        input; such a trajectory ends there and is counted (``projection_infeasible``).
    labels : str
        ``"lookup"`` (the explicit law; the partition is computed if not given),
        ``"online_qp"`` (:func:`learn.label_by_online_qp`) or ``"auto"``: the partition when it
        is given or its solve completes within ``explicit_time_limit`` and
        ``explicit_max_regions``, the online QP otherwise.
    explicit_time_limit : float
        Seconds allowed to the explicit solve under ``labels="auto"``.
    explicit_max_regions : int
        Regions allowed to the explicit solve under ``labels="auto"``.
    linear_regions : bool or None
        Compare each net's linear regions with the partition (exact, but its cost grows fast
        with nx); ``None`` means: when nx ≤ 2 and a partition is at hand.
    cost_settings : tuple of (str, int, float)
        The closed-loop settings ``(label, set size, γ)``; those whose cell was not trained
        are skipped.  The paper's two by default.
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
    sample_set: str = "auto"
    labels: str = "auto"
    explicit_time_limit: float = 120.0
    explicit_max_regions: int = 20_000
    linear_regions: bool | None = None
    cost_settings: tuple = COST_SETTINGS

    def __post_init__(self):
        if self.sampler not in SAMPLERS:
            raise InvalidValueError(f"sampler must be one of {sorted(SAMPLERS)}, got {self.sampler!r}")
        if self.sample_set not in SAMPLE_SETS:
            raise InvalidValueError(f"sample_set must be one of {SAMPLE_SETS}, got {self.sample_set!r}")
        if self.labels not in LABELS:
            raise InvalidValueError(f"labels must be one of {LABELS}, got {self.labels!r}")
        as_positive(self.explicit_time_limit, "explicit_time_limit")
        as_count(self.explicit_max_regions, "explicit_max_regions", minimum=1)
        if self.linear_regions is not None and not isinstance(self.linear_regions, (bool, np.bool_)):
            raise ArgumentError(f"linear_regions must be True, False or None, got {self.linear_regions!r}")
        for setting in self.cost_settings:
            if not (isinstance(setting, (tuple, list)) and len(setting) == 3 and isinstance(setting[0], str)):
                raise ArgumentError(f"cost_settings must hold (label, set size, gamma) triples, got {setting!r}")
            as_count(setting[1], "cost_settings set size", minimum=1)
            as_positive(setting[2], "cost_settings gamma", strict=False)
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


class _Projected:
    """``x ↦ Π(x, net(x))``; a state with no safe input gets NaN (its trajectory ends) and is counted."""

    def __init__(self, projection, net):
        self.projection, self.net, self.infeasible = projection, net, 0

    def __call__(self, X):
        U = self.net(X)
        try:
            return self.projection(X, U)
        except InfeasibleError:
            out = np.full_like(U, np.nan)
            for i in range(len(X)):
                try:
                    out[i] = self.projection(X[i:i + 1], U[i:i + 1])[0]
                except InfeasibleError:
                    self.infeasible += 1
            return out


def _setup(config, mpc, partition, executor):
    """The partition (or None), the sample set and its name, and the labelling function."""
    labels = config.labels
    if partition is None and labels in ("auto", "lookup"):
        limits = {} if labels == "lookup" else {"time_limit": config.explicit_time_limit,
                                                "max_regions": config.explicit_max_regions}
        partition = empc.solve_explicit(mpc.mpqp, **limits)
        if partition.status is not empc.EnumerationStatus.COMPLETE:
            if labels == "lookup":
                raise InvalidValueError(f"labels='lookup' needs a complete partition; the solve ended with "
                                        f"{partition.status.value}")
            partition = None
    if labels == "auto":
        labels = "online_qp" if partition is None else "lookup"
    sample_set = config.sample_set
    if sample_set == "auto":
        sample_set = "c_inf" if mpc.nx <= 2 else "feasible"
    if sample_set == "c_inf":
        S = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    else:
        S = partition.domain if partition is not None else mpc.mpqp.feasible_set()
    if labels == "lookup":
        label = partial(label_by_lookup, partition)
    else:
        label = partial(label_by_online_qp, mpc.mpqp, executor=executor)
    return partition, S, sample_set, labels, label


def run_experiment(config=ExperimentConfig(), *, mpc=None, partition=None, executor=None, callback=None):
    """Run the paper's experiment (or its protocol on ``mpc``) and return a JSON-ready dict.

    ``run_experiment()`` is the paper's experiment on its double integrator.  On another
    problem, e.g. ``run_experiment(ExperimentConfig(set_sizes=(25, 100, 1000)),
    mpc=empc.examples.coupled_masses(N=5))``, the same draws, training and metrics are made;
    :class:`ExperimentConfig` says where states are drawn (``sample_set``), how they are
    labelled (``labels``) and whether the linear regions are compared (``linear_regions``).

    Parameters
    ----------
    config : ExperimentConfig
    mpc : empc.LinearMPC, optional
        The problem; the paper's ``empc.examples.double_integrator(N=3)`` by default.
    partition : empc.Partition, optional
        The explicit solution of ``mpc.mpqp``, if already computed (it is then not solved
        again).
    executor : concurrent.futures.Executor, optional
        Spreads the online-QP labels over it (``labels="online_qp"``); the labels are the same.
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
        ``per_trajectory`` and constraint-violation counts, also ``with_projection`` (with
        ``projection_infeasible``, the states where no safe input existed);
        ``cost["mpc"]`` for the exact law; ``linear_regions[set_size][gamma]`` (when
        compared), per net, its activation regions and affine pieces on C∞, the exact
        worst-case error against the explicit law and the area share where its gradient
        matches; ``problem`` (dimensions, the sample set and labels used); the configuration,
        versions and wall times, with ``labels_per_second``.

    Raises
    ------
    ArgumentError
        If ``config``, ``mpc`` or ``partition`` has the wrong type.
    DimensionError
        If ``partition`` is not of ``mpc``'s dimension.
    InvalidValueError
        If ``labels="lookup"`` and the partition cannot be completed, or
        ``linear_regions=True`` without a partition.
    """
    start = time.perf_counter()
    if not isinstance(config, ExperimentConfig):
        raise ArgumentError(f"config must be an ExperimentConfig, got {type(config).__name__}")
    paper_problem = mpc is None
    mpc = empc.examples.double_integrator(N=3) if mpc is None else mpc
    if not isinstance(mpc, empc.LinearMPC):
        raise ArgumentError(f"mpc must be an empc.LinearMPC, got {type(mpc).__name__}")
    if partition is not None:
        if not isinstance(partition, empc.Partition):
            raise ArgumentError(f"partition must be an empc.Partition, got {type(partition).__name__}")
        if partition.nx != mpc.nx:
            raise DimensionError(f"partition has nx = {partition.nx}, but mpc has nx = {mpc.nx}")
    rng = np.random.default_rng(config.seed)
    partition, C, sample_set, labels, label = _setup(config, mpc, partition, executor)
    compare = config.linear_regions if config.linear_regions is not None else (mpc.nx <= 2 and partition is not None)
    if compare and partition is None:
        raise InvalidValueError("linear_regions=True needs a partition (labels='lookup')")
    setup_time = time.perf_counter() - start

    draws = {s: [_sample(C, s, rng, config.sampler) for _ in range(config.nets_per_set)] for s in config.set_sizes}
    test_draws = {s: _sample(C, config.test_size, rng, config.sampler) for s in config.set_sizes}
    x0_cost = _sample(C, config.n_trajectories, rng, config.sampler)
    t0 = time.perf_counter()
    train_sets = {s: [label(x) for x in xs] for s, xs in draws.items()}
    test_sets = {s: label(x) for s, x in test_draws.items()}
    label_time = time.perf_counter() - t0
    n_labels = sum(len(x) for xs in draws.values() for x in xs) + sum(len(x) for x in test_draws.values())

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
    for i, (s, g, _) in enumerate(cells if compare else ()):
        cmp = compare_with_partition(linear_regions(trained.net(i), C), partition, grad_tol=config.grad_tol)
        regions.setdefault(str(s), {}).setdefault(gamma_key(g), []).append(
            {"regions": cmp.n_regions, "pieces": cmp.n_pieces, "worst_case_error": cmp.worst_case_error,
             "gradient_match_share": cmp.gradient_match_share})

    projection = SafetyProjection(mpc.A, mpc.B, C, mpc.U)
    cost = {}
    for name, s, g in config.cost_settings:
        nets = [partial(trained.predict, i) for i, (cs, cg, _) in enumerate(cells) if cs == s and cg == g]
        if nets:
            safe = [_Projected(projection, net) for net in nets]
            cost[name] = {**_closed_loop(mpc, nets, x0_cost, config.sim_steps),
                          "with_projection": _closed_loop(mpc, safe, x0_cost, config.sim_steps)}
            cost[name]["with_projection"]["projection_infeasible"] = sum(p.infeasible for p in safe)
    law = partition.evaluate if partition is not None else mpc.mpqp.solve_many
    cost["mpc"] = _closed_loop(mpc, [law], x0_cost, config.sim_steps)
    cost["mpc"]["left_feasible_set"] = int(np.isnan(cost["mpc"]["per_trajectory"]).sum())

    cfg = asdict(config)
    return {
        "config": cfg,
        "versions": {"empc": empc.__version__, "numpy": np.__version__, "python": platform.python_version(),
                     "torch": __import__("torch").__version__, "machine": platform.machine(),
                     "processor": platform.processor() or platform.machine()},
        "problem": {"nx": mpc.nx, "nu": mpc.nu, "N": mpc.N, "sample_set": sample_set, "labels": labels,
                    "sample_set_constraints": C.n_constraints},
        "partition": None if partition is None else {
            "regions": len(partition.regions), "laws": partition.n_laws,
            **({"c_inf_area": float(C.volume())} if sample_set == "c_inf" and mpc.nx <= 2 else {})},
        "nmse_db": nmse_db,
        "table1": table1,
        "cost": cost,
        "training": training,
        "linear_regions": regions,
        "setup_wall_time_s": setup_time,
        "label_wall_time_s": label_time,
        "labels_per_second": n_labels / label_time if label_time > 0 else None,
        "train_wall_time_s": trained.wall_time,
        "wall_time_s": time.perf_counter() - start,
        # the paper's numbers are only comparable on the paper's problem
        "paper": PAPER_RESULTS if paper_problem else None,
    }
