"""`empc-reproduce --quick` end to end: every promised file and key."""

import json
from functools import partial

import empc
from learn.experiments import SYSTEMS
from learn.reproduce import main


def test_quick_reproduce_writes_everything(tmp_path, capsys):
    assert main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    for name in ("results.json", "tables.md", "nmse_vs_gamma.png", "nmse_vs_samples.png", "cost_per_trajectory.png"):
        assert (tmp_path / name).stat().st_size > 0
    res = json.loads((tmp_path / "results.json").read_text())
    for size in ("25", "100"):
        for gamma in ("0", "1"):
            cell = res["nmse_db"][size][gamma]
            assert set(cell) >= {"mean", "std"} and len(cell["per_net"]) == 3
    for label in ("S25_gamma1", "S100_gamma0", "mpc"):
        assert "mean" in res["cost"][label]
    assert res["config"]["train"]["max_epochs"] == 300 and res["config"]["train"]["keep_best"] is False
    assert res["config"]["train"]["polish"] is None and res["config"]["train"]["init"] == "torch"
    assert {"numpy", "torch", "python"} <= set(res["versions"]) and res["wall_time_s"] > 0
    tables = (tmp_path / "tables.md").read_text()
    assert "Table 1" in tables and "-9.89" in tables and "13.3483" in tables
    assert "Table 1" in capsys.readouterr().out


def test_training_options_reach_the_recorded_config(tmp_path):
    argv = ["--quick", "--out", str(tmp_path), "--no-progress", "--keep-best", "--lr-final", "1e-4",
            "--hidden", "8", "8", "--training", "improved", "--gradient-weights", "capped", "--weight-decay", "1e-3"]
    assert main(argv) == 0
    train = json.loads((tmp_path / "results.json").read_text())["config"]["train"]
    assert train["keep_best"] is True and train["lr_final"] == 1e-4 and train["hidden"] == [8, 8]
    assert train["polish"] == "lbfgs" and train["init"] == "data" and train["max_epochs"] == 300
    assert train["gradient_weights"] == "capped" and train["weight_decay"] == 1e-3


def test_system_option_runs_the_protocol_on_another_problem(tmp_path, monkeypatch):
    # the 4-state masses at N = 3 (31 regions) stand in for N = 5, to keep the test quick
    monkeypatch.setitem(SYSTEMS, "coupled_masses", partial(empc.examples.coupled_masses, N=3))
    assert main(["--quick", "--system", "coupled_masses", "--out", str(tmp_path), "--no-progress"]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["problem"] == {"nx": 4, "nu": 1, "N": 3, "sample_set": "feasible", "labels": "lookup",
                              "sample_set_constraints": res["problem"]["sample_set_constraints"]}
    assert res["paper"] is None and res["linear_regions"] == {}
    tables = (tmp_path / "tables.md").read_text()
    assert "-9.89" not in tables and "Linear regions" not in tables
    assert (tmp_path / "nmse_vs_samples.png").stat().st_size > 0
