"""PyTorch networks in and out (issmpc.from_torch / to_torch, docs/python.md#pytorch)."""
import json

import numpy as np
import pytest

import issmpc

torch = pytest.importorskip("torch", reason="PyTorch is not installed (apt-get install python3-torch)")

NORM = {"u_min": [12.5], "u_max": [17.0], "y_min": [5.9], "y_max": [9.0]}


def torch_free_run(rnn, linear, u_n):
    """PyTorch's outputs out[t] = Linear(h_t) after input t, from a zero state (float64)."""
    with torch.no_grad():
        h, _ = rnn(torch.tensor(u_n[None, :, :], dtype=torch.float64))
        return linear(h)[0].numpy()


def make(cls, layers, hidden=5, seed=0, scale=0.4):
    torch.manual_seed(seed)
    rnn = cls(1, hidden, num_layers=layers, batch_first=True, dtype=torch.float64)
    linear = torch.nn.Linear(hidden, 1, dtype=torch.float64)
    with torch.no_grad():  # small weights: a network that is certified (and a varied one)
        for p in list(rnn.parameters()) + list(linear.parameters()):
            p.mul_(scale)
    return rnn, linear


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_lstm_free_run_agrees_to_1e12(layers):
    rnn, linear = make(torch.nn.LSTM, layers)
    model = issmpc.from_torch(rnn, linear, NORM)
    assert model.model_class == ("lstm" if layers == 1 else "deep_lstm")
    u_n = np.random.default_rng(3).uniform(-1, 1, size=(200, 1))
    y_issmpc = model.simulate(u_n, normalized=True)
    y_torch = torch_free_run(rnn, linear, u_n)
    # issmpc reads y(k) before u(k) is applied: PyTorch's out[t] is issmpc's y[t + 1].
    np.testing.assert_allclose(y_issmpc[1:, 0], y_torch[:-1, 0], rtol=0, atol=1e-12)


def gru_diagonal_reset(layers=1, seed=1):
    rnn, linear = make(torch.nn.GRU, layers, seed=seed)
    n = rnn.hidden_size
    with torch.no_grad():
        for k in range(layers):
            w_hh = getattr(rnn, "weight_hh_l%d" % k)
            w_hh[2 * n:] = torch.diag(torch.diagonal(w_hh[2 * n:]))
            getattr(rnn, "bias_hh_l%d" % k)[2 * n:] = 0
    return rnn, linear


def gru_constant_reset(seed=2):
    rnn, linear = make(torch.nn.GRU, 1, seed=seed)
    n = rnn.hidden_size
    with torch.no_grad():
        rnn.weight_ih_l0[:n] = 0
        rnn.weight_hh_l0[:n] = 0
    return rnn, linear


@pytest.mark.parametrize("build,cls", [(lambda: gru_diagonal_reset(1), "gru"), (lambda: gru_diagonal_reset(2), "deep_gru"),
                                       (gru_constant_reset, "gru")])
def test_gru_with_an_exact_map_agrees_to_1e12(build, cls):
    rnn, linear = build()
    model = issmpc.from_torch(rnn, linear, NORM)
    assert model.model_class == cls
    u_n = np.random.default_rng(4).uniform(-1, 1, size=(200, 1))
    np.testing.assert_allclose(model.simulate(u_n, normalized=True)[1:, 0], torch_free_run(rnn, linear, u_n)[:-1, 0],
                               rtol=0, atol=1e-12)


def test_the_constant_reset_map_does_not_spoil_the_certificate():
    # A GRU whose reset gate is constant but far from uniform (its bias spread over [-4, 4]): the map
    # with a uniform f keeps the δISS residual of the function (here certified).
    rnn, linear = make(torch.nn.GRU, 1, seed=7, scale=0.2)
    n = rnn.hidden_size
    with torch.no_grad():
        rnn.weight_ih_l0[:n] = 0
        rnn.weight_hh_l0[:n] = 0
        rnn.bias_ih_l0[:n] = torch.linspace(-4, 4, n, dtype=torch.float64)
        rnn.bias_hh_l0[:n] = 0
    model = issmpc.from_torch(rnn, linear, NORM)
    u_n = np.random.default_rng(8).uniform(-1, 1, size=(100, 1))
    np.testing.assert_allclose(model.simulate(u_n, normalized=True)[1:, 0], torch_free_run(rnn, linear, u_n)[:-1, 0],
                               rtol=0, atol=1e-12)
    assert model.certificate_summary()["delta_iss"], model.certificate_summary()


def test_a_general_gru_is_refused_with_the_reason():
    rnn, linear = make(torch.nn.GRU, 1, seed=5)
    with pytest.raises(issmpc.InputError, match="reset gate"):
        issmpc.from_torch(rnn, linear, NORM)


@pytest.mark.parametrize("build", [lambda: make(torch.nn.LSTM, 1), lambda: make(torch.nn.LSTM, 2),
                                   lambda: gru_diagonal_reset(1), gru_constant_reset])
def test_to_torch_gives_the_same_network_back(build):
    rnn, linear = build()
    model = issmpc.from_torch(rnn, linear, NORM)
    rnn2, linear2 = issmpc.to_torch(model)
    u_n = np.random.default_rng(6).uniform(-1, 1, size=(100, 1))
    np.testing.assert_allclose(torch_free_run(rnn2, linear2, u_n), torch_free_run(rnn, linear, u_n), rtol=0, atol=1e-12)


def test_imported_lstm_certificate_equals_the_cli(tmp_path, cli):
    rnn, linear = make(torch.nn.LSTM, 1, hidden=7, scale=0.3)
    path = tmp_path / "torch_lstm.json"
    model = issmpc.from_torch(rnn, linear, NORM, path=path)
    printed = json.loads(cli("certify", "--json", str(path)))
    assert model.certify() == printed
    assert issmpc.load_model(path).certify() == printed


def test_bad_torch_arguments():
    rnn, linear = make(torch.nn.LSTM, 1)
    with pytest.raises(issmpc.InputError, match="normalization is required"):
        issmpc.from_torch(rnn, linear, None)
    with pytest.raises(issmpc.InputError, match="y_max"):
        issmpc.from_torch(rnn, linear, {"u_min": [0], "u_max": [1], "y_min": [0]})
    with pytest.raises(issmpc.InputError, match="Linear"):
        issmpc.from_torch(rnn, rnn, NORM)
    with pytest.raises(issmpc.InputError, match="hidden size"):
        issmpc.from_torch(rnn, torch.nn.Linear(3, 1), NORM)
    bi = torch.nn.LSTM(1, 5, bidirectional=True)
    with pytest.raises(issmpc.InputError, match="bidirectional"):
        issmpc.from_torch(bi, torch.nn.Linear(5, 1), NORM)
