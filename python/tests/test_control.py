"""Control from Python: a closed loop written in Python with Observer and Mpc reproduces the C++
closed loop of a scenario run (RunClosedLoop, framework/src/control/closed_loop.cpp) input by input."""
import math

import numpy as np
import pytest

import issmpc
from conftest import PAPER_MODEL

SCENARIO = """name: python_closed_loop
seed: 4
stages: [dataset, identification, control]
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
  setpoints: [7, 7.6]
  hold_time_s: [300]
  initial_input: [15.6]
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
output:
  figures: false
"""


@pytest.fixture(scope="module")
def cxx_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("closed_loop")
    path = d / "s.yaml"
    path.write_text(SCENARIO.format(model=PAPER_MODEL))
    run = issmpc.run(path, results_root=d / "results", quiet=True)
    assert run.ok, run.message
    return run


def python_closed_loop(model, observer_name, solver, table):
    """The C++ closed loop's steps, in Python; the measurement noise and set-points are the run's."""
    Ts = 10.0
    plant = issmpc.Plant("ph_reactor")
    u0 = np.array([15.6])
    plant.reset(plant.steady_state(u0))
    obs = issmpc.Observer(observer_name, model, chi0=np.zeros(model.state_dim))
    mpc = issmpc.Mpc(model, solver=solver, horizon_steps=10, q_diagonal=[1], r_diagonal=[5], u_min=plant.input_min,
                     u_max=plant.input_max)
    noise = table["pH_measured"] - table["pH"]
    u0_n = model.normalize_u(u0.reshape(1, 1))[0]
    inputs = []
    for k in range(len(table["time_s"])):
        y_m = plant.output() + noise[k]
        setpoint = table["setpoint_pH"][k]
        if not math.isnan(setpoint):
            u = mpc.step(obs.state, [setpoint])
            u_n = mpc.last["u_normalized"]
            assert not mpc.last["fallback"], mpc.last["message"]
        else:
            u_n = u0_n
            u = model.denormalize_u(u_n.reshape(1, 1))[0]
        clamped = np.clip(u, plant.input_min, plant.input_max)
        if np.any(clamped != u):  # the loop never applies an input outside the plant's range
            u, u_n = clamped, model.normalize_u(clamped.reshape(1, 1))[0]
        inputs.append(u[0])
        assert obs.update_normalized(u_n, model.normalize_y(y_m.reshape(1, 1))[0]) == "ok"
        assert plant.advance(u, Ts)["ok"]
    return np.array(inputs)


@pytest.mark.parametrize("pair", ["lstm_observer/projected_newton", "ekf/ipopt"])
def test_python_closed_loop_reproduces_the_cxx_inputs(cxx_run, pair):
    table = cxx_run.closed_loop[pair]
    observer_name, solver = pair.split("/")
    u_py = python_closed_loop(issmpc.load_model(PAPER_MODEL), observer_name, solver, table)
    assert len(u_py) == 70
    np.testing.assert_allclose(u_py, table["q3"], rtol=0, atol=1e-9)
    # The loop did something: the input moved with the set-point change.
    assert np.ptp(table["q3"]) > 0.3


def test_mpc_errors(paper_model):
    with pytest.raises(issmpc.InputError, match="did you mean"):
        issmpc.Mpc(paper_model, solver="ipopd")
    with pytest.raises(issmpc.InputError, match="horizon|N"):
        issmpc.Mpc(paper_model, horizon_steps=0).step(np.zeros(14), [7.0])
    mpc = issmpc.Mpc(paper_model, solver="projected_newton")
    with pytest.raises(issmpc.InputError, match="chi_hat has 3 entries"):
        mpc.step(np.zeros(3), [7.0])
    with pytest.raises(issmpc.InputError, match="reach"):
        mpc.step(np.zeros(14), [14.0])
    with pytest.raises(issmpc.InputError, match="constraint|general"):
        issmpc.Mpc(paper_model, solver="projected_newton", output_max=[7.8])
    with pytest.raises(issmpc.InputError, match="q_diagonal"):
        issmpc.Mpc(paper_model, q_diagonal=[1, 2])
    with pytest.raises(issmpc.InputError, match="horizon_steps"):
        issmpc.Mpc(paper_model, horizon_steps=10**9)
    with pytest.raises(issmpc.InputError, match="not finite"):
        mpc.step(np.zeros(14), [np.nan])
    with pytest.raises(issmpc.InputError, match="not finite"):
        mpc.step(np.full(14, np.nan), [7.0])


def test_a_refused_set_point_is_never_steered_to(paper_model):
    # After "out of reach" the controller has no target: a step toward the same set-point is refused
    # again, never solved toward the previous set-point's target.
    mpc = issmpc.Mpc(paper_model, solver="projected_newton")
    n = lambda v: paper_model.normalize_y(np.array([[v]]))[0]  # noqa: E731
    mpc.step_normalized(np.zeros(14), n(7.0))
    for _ in range(2):
        with pytest.raises(issmpc.InputError, match="reach"):
            mpc.step_normalized(np.zeros(14), n(14.0))
    with pytest.raises(issmpc.InputError, match="step once"):
        mpc.set_output_disturbance(np.zeros(1))
    mpc.step(np.zeros(14), [7.5])
    assert mpc.equilibrium["y"][0] == pytest.approx(n(7.5)[0], abs=1e-9)


def test_a_failing_solve_is_a_status_not_an_exception(paper_model):
    # One iteration cannot solve a set-point change: the step falls back and says so.
    mpc = issmpc.Mpc(paper_model, solver="projected_newton", max_iterations=1)
    u = mpc.step(np.zeros(14), [8.0])
    assert np.all(np.isfinite(u))
    assert mpc.last["status"] == "iteration_limit" and mpc.last["fallback"]
