"""Control from Python: a closed loop written in Python with Observer and Mpc reproduces the C++
closed loop of a scenario run (RunClosedLoop, framework/src/control/closed_loop.cpp) input by input, on the pH
reactor (one input, one output) and on the quadruple tank (two inputs, two outputs)."""
import os

import numpy as np
import pytest

import issmpc
from conftest import PAPER_MODEL, SOURCE_DIR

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


QT_MODEL = os.path.join(SOURCE_DIR, "scenarios", "models", "quadruple_tank_lstm_nx7.json")

# The same closed loop on the quadruple tank (two pumps v1, v2 [V], two levels y1, y2 [V]): two set-points
# of two values each (y1 up, then both), nominal MPC.
QT_SCENARIO = """name: python_closed_loop_quadruple_tank
seed: 4
stages: [dataset, identification, control]
plant:
  name: quadruple_tank
  sample_time_s: 5
  input_noise_std: [0.01]
  output_noise_std: [0.01]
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
  setpoints: [6.2, 6.4, 7.0, 7.2]
  hold_time_s: [300]
  initial_input: [3.0, 3.0]
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
output:
  figures: false
"""


def _run(tmp_path_factory, name, scenario, model):
    d = tmp_path_factory.mktemp(name)
    path = d / "s.yaml"
    path.write_text(scenario.format(model=model))
    run = issmpc.run(path, results_root=d / "results", quiet=True)
    assert run.ok, run.message
    return run


@pytest.fixture(scope="module")
def cxx_run(tmp_path_factory):
    return _run(tmp_path_factory, "closed_loop", SCENARIO, PAPER_MODEL)


@pytest.fixture(scope="module")
def qt_cxx_run(tmp_path_factory):
    return _run(tmp_path_factory, "closed_loop_quadruple_tank", QT_SCENARIO, QT_MODEL)


def columns(table, names):
    """The table's columns `names` as a T × len(names) array."""
    return np.column_stack([table[n] for n in names])


def python_closed_loop(model, observer_name, solver, table, plant_name="ph_reactor", initial_input=(15.6,),
                       sample_time_s=10.0, inputs=("q3",), outputs=("pH",)):
    """The C++ closed loop's steps, in Python, for any number of inputs and outputs; the measurement noise
    and set-points are the run's (`table`, columns setpoint_<y>, <y>, <y>_measured). Returns the inputs
    applied, T × n_u, in the order of `inputs`."""
    nu, ny = len(inputs), len(outputs)
    plant = issmpc.Plant(plant_name)
    assert list(plant.input_names) == list(inputs)
    assert (model.nu, model.ny) == (nu, ny)
    u0 = np.asarray(initial_input, dtype=float)
    assert u0.shape == (nu,)
    plant.reset(plant.steady_state(u0))
    obs = issmpc.Observer(observer_name, model, chi0=np.zeros(model.state_dim))
    mpc = issmpc.Mpc(model, solver=solver, horizon_steps=10, q_diagonal=[1], r_diagonal=[5], u_min=plant.input_min,
                     u_max=plant.input_max)
    noise = columns(table, [y + "_measured" for y in outputs]) - columns(table, outputs)
    setpoints = columns(table, ["setpoint_" + y for y in outputs])
    u0_n = model.normalize_u(u0.reshape(1, nu))[0]
    applied = []
    for k in range(len(table["time_s"])):
        y_m = plant.output() + noise[k]
        setpoint = setpoints[k]
        assert np.all(np.isnan(setpoint)) or np.all(np.isfinite(setpoint))  # all on or all off
        if np.all(np.isfinite(setpoint)):
            u = mpc.step(obs.state, setpoint)
            u_n = mpc.last["u_normalized"]
            assert not mpc.last["fallback"], mpc.last["message"]
        else:
            u_n = u0_n
            u = model.denormalize_u(u_n.reshape(1, nu))[0]
        clamped = np.clip(u, plant.input_min, plant.input_max)
        if np.any(clamped != u):  # the loop never applies an input outside the plant's range
            u, u_n = clamped, model.normalize_u(clamped.reshape(1, nu))[0]
        applied.append(np.array(u, dtype=float))
        assert obs.update_normalized(u_n, model.normalize_y(y_m.reshape(1, ny))[0]) == "ok"
        assert plant.advance(u, sample_time_s)["ok"]
    return np.array(applied).reshape(-1, nu)


@pytest.mark.parametrize("pair", ["lstm_observer/projected_newton", "ekf/ipopt"])
def test_python_closed_loop_reproduces_the_cxx_inputs(cxx_run, pair):
    table = cxx_run.closed_loop[pair]
    observer_name, solver = pair.split("/")
    u_py = python_closed_loop(issmpc.load_model(PAPER_MODEL), observer_name, solver, table)
    assert len(u_py) == 70
    np.testing.assert_allclose(u_py, columns(table, ["q3"]), rtol=0, atol=1e-9)
    # The loop did something: the input moved with the set-point change.
    assert np.ptp(table["q3"]) > 0.3


@pytest.mark.parametrize("pair", ["lstm_observer/projected_newton", "ekf/ipopt"])
def test_python_closed_loop_reproduces_the_cxx_inputs_on_the_quadruple_tank(qt_cxx_run, pair):
    table = qt_cxx_run.closed_loop[pair]
    observer_name, solver = pair.split("/")
    inputs, outputs = ("v1", "v2"), ("y1", "y2")
    u_py = python_closed_loop(issmpc.load_model(QT_MODEL), observer_name, solver, table,
                              plant_name="quadruple_tank", initial_input=(3.0, 3.0), sample_time_s=5.0,
                              inputs=inputs, outputs=outputs)
    assert u_py.shape == (len(table["time_s"]), 2)
    assert len(u_py) == 140  # 100 s off + 2 x 300 s of set-points, Ts = 5 s
    np.testing.assert_allclose(u_py, columns(table, inputs), rtol=0, atol=1e-9)
    # Both pumps moved with the set-points (each output's set-point changes).
    assert np.ptp(table["v1"]) > 0.05 and np.ptp(table["v2"]) > 0.05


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
