"""The quadruple-tank plant in closed loop, checked independently: a short offset-free closed loop on the
checked-in P- model, replayed by scripts/replay-quadruple-tank (Johansson's equations written from the
paper, its own integrator, not the plugin's code) as a command and in-process; a tampered input must
make the replay fail."""
import csv
import importlib.machinery
import importlib.util
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import issmpc
from conftest import SOURCE_DIR

MODEL = os.path.join(SOURCE_DIR, "scenarios", "models", "quadruple_tank_lstm_nx7.json")
REPLAY = os.path.join(SOURCE_DIR, "scripts", "replay-quadruple-tank")
PAIRS = ["lstm_observer/projected_newton", "ekf/ipopt"]

SCENARIO = """name: python_quadruple_tank
seed: 3
stages: [dataset, identification, control]
plant:
  name: quadruple_tank
  sample_time_s: 5
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 300
  save: []
identification:
  model_file: {model}
  washout_steps: 20
control:
  pairs: [lstm_observer/projected_newton, ekf/ipopt]
  start_time_s: 100
  setpoints: [7.0, 6.4, 6.2, 6.4]
  hold_time_s: [300]
  initial_input: [3.0, 3.0]
  initial_estimate: zero
  offset_free: true
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
output:
  figures: false
"""


def _load_replay_module():
    loader = importlib.machinery.SourceFileLoader("replay_quadruple_tank", REPLAY)
    spec = importlib.util.spec_from_loader("replay_quadruple_tank", loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def replay():
    return _load_replay_module()


@pytest.fixture(scope="module")
def qt_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("quadruple_tank")
    path = d / "s.yaml"
    path.write_text(SCENARIO.format(model=MODEL))
    run = issmpc.run(path, results_root=d / "results", quiet=True)
    assert run.ok, run.message
    return run


def _run_script(*args):
    return subprocess.run([sys.executable, REPLAY, *map(str, args)], capture_output=True, text=True, timeout=120)


def test_the_closed_loop_records_both_inputs_and_both_outputs(qt_run):
    loops = qt_run.closed_loop
    assert sorted(loops) == sorted(PAIRS)
    for pair, table in loops.items():
        for col in ["time_s", "setpoint_y1", "setpoint_y2", "v1", "v2", "y1", "y2", "y1_measured", "y2_measured",
                    "y1_hat", "y2_hat", "plant_failed", "d_hat_y1", "d_hat_y2", "target_clamped"]:
            assert col in table, (pair, col)
        assert len(table["time_s"]) == (100 + 2 * 300) // 5  # 140 samples
        assert not np.any(table["plant_failed"])
        # The controller moved both pumps and both levels once it was on (t >= 100 s).
        on = table["time_s"] >= 100
        assert np.ptp(table["v1"][on]) > 0.05 and np.ptp(table["v2"][on]) > 0.05, pair
        assert np.ptp(table["y1"]) > 0.2 and np.ptp(table["y2"]) > 0.05, pair
        # Before the controller starts, the plant rests at the steady state of the initial input.
        off = ~on
        assert np.all(table["v1"][off] == 3.0) and np.all(table["v2"][off] == 3.0)
        assert np.ptp(table["y1"][off]) < 1e-9 and np.ptp(table["y2"][off]) < 1e-9
    pairs = qt_run.summary["closed_loop"]["pairs"]
    assert sorted(p["pair"] for p in pairs) == sorted(PAIRS)
    for p in pairs:
        assert set(p["per_output"]) == {"y1", "y2"}, p["pair"]


def test_the_replay_script_reproduces_the_recorded_outputs(qt_run):
    out = _run_script(qt_run.dir)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "PASS" in out.stdout
    for pair in PAIRS:
        assert pair in out.stdout
    # The RK4 variant at Ts/500 agrees too (a second, independent integrator).
    out = _run_script(qt_run.dir, "--method", "rk4", "--tolerance", "1e-8")
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_replay_in_process(qt_run, replay):
    res = replay.replay_run(qt_run.dir, tolerance=1e-8)
    assert res["ok"]
    assert sorted(res["pairs"]) == sorted(PAIRS)
    assert res["plant"].operating_point == "minimum_phase"
    for pair, r in res["pairs"].items():
        assert r["samples"] == 140 and not r["problems"], pair
        assert max(r["max_abs"]) < 1e-8, (pair, r["max_abs"])
    # Independent of the recording: the replay's start is the closed-form rest at v = (3, 3) V, which is
    # `issmpc steady-state`'s (docs/plants.md: h = (12.263, 12.7832, 1.63394, 1.40904) cm).
    h = res["plant"].steady_state(3.0, 3.0)
    np.testing.assert_allclose(h, [12.263, 12.7832, 1.63394, 1.40904], atol=1e-3)
    plant = issmpc.Plant("quadruple_tank")
    np.testing.assert_allclose(plant.steady_state(np.array([3.0, 3.0])), h, rtol=1e-12)


def test_the_small_yaml_parser_reads_the_run_scenario_as_pyyaml(qt_run, replay):
    yaml = pytest.importorskip("yaml")
    with open(os.path.join(qt_run.dir, "scenario.yaml")) as f:
        text = f.read()
    ours, theirs = replay.parse_simple_yaml(text), yaml.safe_load(text)
    for key in ["plant", "control"]:
        for k, v in theirs[key].items():
            if isinstance(v, str):  # PyYAML's YAML 1.1 reads 1e-06 as a string
                try:
                    v = float(v)
                except ValueError:
                    pass
            assert ours[key][k] == v, (key, k)


def _copy_run(qt_run, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(qt_run.dir, dst)
    return dst


def test_a_tampered_input_fails_the_replay(qt_run, tmp_path, replay):
    dst = _copy_run(qt_run, tmp_path)
    path = dst / "closed_loop" / "ekf+ipopt.csv"
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    j = header.index("v1")
    k = 1 + 80  # row k = 80 (t = 400 s), in the middle of the controlled period
    rows[k][j] = repr(float(rows[k][j]) + 0.1)
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)

    out = _run_script(dst)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "FAIL" in out.stdout
    res = replay.replay_run(str(dst))
    assert not res["ok"]
    r = res["pairs"]["ekf/ipopt"]
    assert r["max_abs"][0] > 1e-3  # 0.1 V on pump 1 for 5 s: about 0.02 V on y1, then it decays
    assert r["argmax"][0] > 80
    assert res["pairs"]["lstm_observer/projected_newton"]["ok"]  # the untouched pair still passes


def test_bad_input_exits_2(qt_run, tmp_path):
    out = _run_script(tmp_path / "nothing")
    assert out.returncode == 2 and "not a folder" in out.stderr

    dst = _copy_run(qt_run, tmp_path)
    scen = (dst / "scenario.yaml").read_text()

    (dst / "scenario.yaml").write_text(scen.replace("name: quadruple_tank", "name: ph_reactor", 1))
    out = _run_script(dst)
    assert out.returncode == 2 and "not quadruple_tank" in out.stderr, out.stderr

    assert "  disturbances: []" in scen
    (dst / "scenario.yaml").write_text(scen.replace("  disturbances: []", "  disturbances: ['gamma1 = 0.6 at 300 s']"))
    out = _run_script(dst)
    assert out.returncode == 2 and "control.disturbances" in out.stderr, out.stderr

    (dst / "scenario.yaml").write_text(scen.replace("  plant_parameters: []", "  plant_parameters: ['a1_cm2 = 0.08']"))
    out = _run_script(dst)
    assert out.returncode == 2 and "control.plant_parameters" in out.stderr, out.stderr

    (dst / "scenario.yaml").write_text(scen)
    shutil.rmtree(dst / "closed_loop")
    out = _run_script(dst)
    assert out.returncode == 2 and "closed_loop" in out.stderr, out.stderr

    with open(os.path.join(qt_run.dir, "summary.json")) as f:
        json.load(f)  # the original run is untouched
