"""``run_experiment`` on the paper's problem (numbers pinned) and on other linear MPC problems."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import empc
from learn import ExperimentConfig, TrainConfig, run_experiment


def small(**overrides):
    """A few tiny nets: the whole pipeline in a second or two."""
    settings = dict(set_sizes=(10, 20), nets_per_set=2, test_size=40, n_trajectories=8,
                    train=TrainConfig(max_epochs=40), cost_settings=(("S20_gamma1", 20, 1.0),))
    settings.update(overrides)
    return ExperimentConfig.quick(**settings)


def test_the_default_is_still_the_papers_experiment():
    # numbers of ExperimentConfig.quick() from the code before run_experiment took other
    # problems (same seeds, same draws); they hold on this machine's numpy and BLAS
    res = run_experiment(ExperimentConfig.quick())
    assert res["problem"]["sample_set"] == "c_inf" and res["problem"]["labels"] == "lookup"
    t1 = res["table1"]
    np.testing.assert_allclose([t1["25"]["gamma0_db"], t1["25"]["best_db"], t1["100"]["gamma0_db"],
                                t1["100"]["best_db"]],
                               [-14.919096074521239, -14.182501158132531, -24.800471740474705,
                                -22.708853330302347], rtol=1e-6)
    cost = res["cost"]["S25_gamma1"]
    np.testing.assert_allclose([cost["mean"], cost["with_projection"]["mean"]], [5.641716388216574, 5.66321205155509],
                               rtol=1e-6)
    assert set(res["linear_regions"]) == {"25", "100"} and res["paper"]["table1"]["25"]["best_db"] == -9.8901
    assert cost["with_projection"]["projection_infeasible"] == 0


def test_end_to_end_on_the_four_state_masses_with_lookup_labels():
    mpc = empc.examples.coupled_masses(N=3)
    res = run_experiment(small(), mpc=mpc)
    assert res["problem"] == {"nx": 4, "nu": 1, "N": 3, "sample_set": "feasible", "labels": "lookup",
                              "sample_set_constraints": res["problem"]["sample_set_constraints"]}
    assert res["partition"]["regions"] > 10 and res["linear_regions"] == {} and res["paper"] is None
    for size in ("10", "20"):
        for g in ("0", "1"):
            assert len(res["nmse_db"][size][g]["per_net"]) == 2 and np.isfinite(res["nmse_db"][size][g]["mean"])
    cost = res["cost"]["S20_gamma1"]
    assert len(cost["per_trajectory"]) == 8 and "projection_infeasible" in cost["with_projection"]
    assert set(res["cost"]) == {"S20_gamma1", "mpc"} and res["labels_per_second"] > 0


def test_online_labels_give_the_same_experiment_as_lookup_labels_serial_or_pooled():
    mpc = empc.examples.triple_integrator(N=3)
    part = empc.solve_explicit(mpc.mpqp)
    # the same sample set (the partition's domain) for both, so the draws are the same
    by_lookup = run_experiment(small(labels="lookup"), mpc=mpc, partition=part)
    by_qp = run_experiment(small(labels="online_qp"), mpc=mpc, partition=part)
    with ProcessPoolExecutor(2) as pool:
        pooled = run_experiment(small(labels="online_qp"), mpc=mpc, partition=part, executor=pool)
    assert by_qp["problem"]["labels"] == "online_qp" and by_lookup["problem"]["labels"] == "lookup"
    for size in ("10", "20"):
        for g in ("0", "1"):
            a, b, c = (r["nmse_db"][size][g]["per_net"] for r in (by_lookup, by_qp, pooled))
            np.testing.assert_allclose(b, a, atol=1e-6)
            assert b == c


def test_without_a_partition_the_online_qp_labels_and_the_feasible_set_is_projected():
    mpc = empc.examples.triple_integrator(N=3)
    res = run_experiment(small(labels="online_qp"), mpc=mpc)
    assert res["partition"] is None and res["problem"]["labels"] == "online_qp"
    assert res["problem"]["sample_set"] == "feasible" and np.isfinite(res["cost"]["mpc"]["mean"])


def test_bad_arguments_are_typed_errors(di_partition):
    with pytest.raises(empc.InvalidValueError, match="sample_set"):
        ExperimentConfig(sample_set="box")
    with pytest.raises(empc.InvalidValueError, match="labels"):
        ExperimentConfig(labels="clarabel")
    with pytest.raises(empc.ArgumentError, match="linear_regions"):
        ExperimentConfig(linear_regions="yes")
    with pytest.raises(empc.ArgumentError, match="cost_settings"):
        ExperimentConfig(cost_settings=((25, 1.0),))
    with pytest.raises(empc.InvalidValueError, match="explicit_time_limit"):
        ExperimentConfig(explicit_time_limit=0)
    with pytest.raises(empc.ArgumentError, match="config"):
        run_experiment({"set_sizes": (25,)})
    with pytest.raises(empc.ArgumentError, match="mpc"):
        run_experiment(small(), mpc=empc.examples.double_integrator().mpqp)
    with pytest.raises(empc.ArgumentError, match="partition"):
        run_experiment(small(), partition="partition.npz")
    with pytest.raises(empc.DimensionError, match="nx"):
        run_experiment(small(), mpc=empc.examples.triple_integrator(N=3), partition=di_partition[1])
    with pytest.raises(empc.InvalidValueError, match="linear_regions"):
        run_experiment(small(labels="online_qp", linear_regions=True), mpc=empc.examples.triple_integrator(N=3))
