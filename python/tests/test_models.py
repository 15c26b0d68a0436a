"""Models from Python: files, the certificate, the free run, the step and its Jacobians."""
import json

import numpy as np
import pytest

import issmpc
from conftest import PAPER_MODEL


def test_certify_equals_the_cli(paper_model, cli):
    assert paper_model.certify() == json.loads(cli("certify", "--json", PAPER_MODEL))


def test_certificate_summary_of_the_paper_model(paper_model):
    s = paper_model.certificate_summary()
    # docs/paper-notes.md: the trained model sits on the training margin, r1 = -0.05.
    assert s["delta_iss"] and s["iss"]
    assert s["residuals"]["r1"] == pytest.approx(-0.05, abs=1e-8)


def test_free_run_matches_the_step(paper_model):
    rng = np.random.default_rng(1)
    u_n = rng.uniform(-1, 1, size=(50, 1))
    y_n = paper_model.simulate(u_n, normalized=True)
    chi = np.zeros(paper_model.state_dim)
    for k in range(50):
        assert paper_model.output(chi)[0] == pytest.approx(y_n[k, 0], abs=1e-14)
        chi = paper_model.step(chi, u_n[k])


def test_physical_free_run_is_the_normalised_one_mapped(paper_model):
    u = np.linspace(13, 16, 20)
    y = paper_model.simulate(u)
    y_n = paper_model.simulate(paper_model.normalize_u(u.reshape(-1, 1)), normalized=True)
    np.testing.assert_allclose(y, paper_model.denormalize_y(y_n), rtol=0, atol=1e-12)


def test_step_jacobians_by_central_differences(paper_model):
    rng = np.random.default_rng(2)
    chi = rng.uniform(-0.5, 0.5, paper_model.state_dim)
    u = np.array([0.3])
    nxt, a, b = paper_model.step_jacobians(chi, u)
    np.testing.assert_allclose(nxt, paper_model.step(chi, u), atol=1e-15)
    h = 1e-6
    for j in range(paper_model.state_dim):
        e = np.zeros_like(chi)
        e[j] = h
        fd = (paper_model.step(chi + e, u) - paper_model.step(chi - e, u)) / (2 * h)
        np.testing.assert_allclose(a[:, j], fd, atol=1e-8)
    fd = (paper_model.step(chi, u + h) - paper_model.step(chi, u - h)) / (2 * h)
    np.testing.assert_allclose(b[:, 0], fd, atol=1e-8)


def test_save_and_load_round_trip(paper_model, tmp_path):
    p = tmp_path / "m.json"
    paper_model.save(str(p))
    m2 = issmpc.load_model(p)
    assert m2.model_class == "lstm" and m2.format == "issmpc-model"
    np.testing.assert_array_equal(m2.params, paper_model.params)


def test_bad_arguments_raise_clear_errors(paper_model, tmp_path):
    with pytest.raises(issmpc.InputError, match="no such file"):
        issmpc.load_model(tmp_path / "missing.json")
    with pytest.raises(issmpc.InputError, match="chi has 3 entries; the model needs 14"):
        paper_model.step(np.zeros(3), np.zeros(1))
    with pytest.raises(issmpc.InputError, match="not finite"):
        paper_model.step(np.full(14, np.nan), np.zeros(1))
    with pytest.raises(issmpc.InputError, match="column"):
        paper_model.simulate(np.zeros((5, 2)))
    (tmp_path / "other.json").write_text('{"format": "something-else", "version": 1}')
    with pytest.raises(issmpc.InputError, match="format"):
        issmpc.load_model(tmp_path / "other.json")
    with pytest.raises(issmpc.InputError, match="u_max"):
        paper_model.certify(u_max=-1)
    with pytest.raises(issmpc.InputError, match="u_max"):
        paper_model.certificate_summary(u_max=float("nan"))
