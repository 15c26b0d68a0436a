"""Plants from Python: any plant plugin by name, its steady state and a simulation."""
import numpy as np
import pytest

import issmpc


def test_plugins_list_has_every_category():
    cats = {p["category"] for p in issmpc.plugins()}
    assert {"plant", "observer", "mpc_solver", "model", "trainer"} <= cats
    ph = [p for p in issmpc.plugins() if p["name"] == "ph_reactor"][0]
    assert any(o["name"] == "rtol" for o in ph["options"])


def test_steady_state_and_simulation_of_the_ph_reactor():
    p = issmpc.Plant("ph_reactor")
    assert p.input_names == ["q3"] and p.output_names == ["pH"]
    x = p.steady_state([15.6])
    assert p.reset(x)["ok"]
    run = p.simulate(np.full((30, 1), 15.6), 10.0)
    assert run["ok"] and run["samples_completed"] == 30
    # At its steady state the plant stays there (to the integrator's tolerance).
    np.testing.assert_allclose(run["y"][:, 0], run["y"][0, 0], atol=1e-6)


def test_a_step_in_q3_raises_the_ph():
    p = issmpc.Plant("ph_reactor")
    p.reset(p.steady_state([15.6]))
    y = p.simulate(np.full((100, 1), 16.0), 10.0)["y"][:, 0]
    assert y[-1] > y[0] + 0.1  # more base, higher pH (docs/paper-notes.md)


def test_plant_errors_are_input_errors():
    with pytest.raises(issmpc.InputError, match="did you mean 'ph_reactor'"):
        issmpc.Plant("ph_reactr")
    with pytest.raises(issmpc.InputError, match="rtol"):
        issmpc.Plant("ph_reactor", {"rtol": "x"})
    with pytest.raises(issmpc.InputError, match="unknown|known"):
        issmpc.Plant("ph_reactor", {"no_such_option": 1})
    p = issmpc.Plant("ph_reactor")
    with pytest.raises(issmpc.InputError, match="1 input"):
        p.steady_state([1.0, 2.0])
    with pytest.raises(issmpc.InputError, match="reset it first|no state"):
        p.simulate(np.zeros((3, 1)), 10.0)
    p.reset(p.steady_state([15.6]))
    r = p.advance(np.array([np.nan]), 10.0)
    assert not r["ok"] and r["status"] == "invalid_input"
