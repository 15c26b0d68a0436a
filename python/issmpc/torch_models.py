"""PyTorch networks in and out of issmpc (docs/python.md#pytorch).

``from_torch(rnn, linear, normalization)`` turns a ``torch.nn.LSTM`` (one layer: class ``lstm``; a
stack: ``deep_lstm``) or a ``torch.nn.GRU`` (``gru`` / ``deep_gru``) with its ``torch.nn.Linear``
output into an issmpc Model; ``to_torch(model)`` gives them back.

The maps (docs/python.md#pytorch has the equations):

- **LSTM.** PyTorch stacks the gates [i; f; g; o] in ``weight_ih_l{k}`` / ``weight_hh_l{k}`` and has
  two bias vectors; the paper's form (eq. model:lstm) has gates f, i, o, c with one bias each:
  W_f = W_if, U_f = W_hf, b_f = b_if + b_hf, and so on, with c ↔ g. The cell state is x, the hidden
  state ξ. This is exact: the two networks compute the same function.
- **GRU.** issmpc's update gate z has PyTorch's convention (x⁺ = z∘x + (1 − z)∘r), but the reset gate
  acts differently: PyTorch's candidate is tanh(W_in u + b_in + r∘(W_hn h + b_hn)), issmpc's
  tanh(W_r u + U_r (f∘x) + b_r). The two agree exactly when W_hn is diagonal and b_hn = 0 (then
  r∘(W_hn h) = W_hn (r∘h): f = r, U_r = W_hn), or when the reset gate is constant (W_ir = 0 and
  W_hr = 0, c = σ(b_r): f = σ(0) = ½ uniform, U_r = 2 diag(c) W_hn, b_r += c∘b_hn). Any
  other GRU is refused with the reason: there is no exact issmpc GRU for it.
- **Output and timing.** PyTorch's output at time t is Linear(h_t), after input t; issmpc reads
  y(k) = C ξ(k) before u(k) is applied (no feedthrough). So PyTorch's out[t] is issmpc's y[t + 1]
  from the same initial state.
- **Normalisation.** The network works on normalised data; the user says how it was normalised,
  as issmpc does it: u_n = 2 (u − u_min) / (u_max − u_min) − 1, the same for y.
"""

import json

import numpy as np

from ._issmpc import InputError, Model


def _torch():
    try:
        import torch
    except ImportError as e:  # pragma: no cover - depends on the machine
        raise ImportError("issmpc.from_torch/to_torch need PyTorch (apt-get install python3-torch)") from e
    return torch


def _rows(a):
    return np.asarray(a, dtype=float).tolist()


def _np(t):
    return t.detach().to(dtype=_torch().float64).cpu().numpy()


def _check_rnn(rnn, linear, torch):
    if not isinstance(rnn, (torch.nn.LSTM, torch.nn.GRU)):
        raise InputError("from_torch: the network must be a torch.nn.LSTM or torch.nn.GRU, got %s" % type(rnn).__name__)
    if not isinstance(linear, torch.nn.Linear):
        raise InputError("from_torch: the output layer must be a torch.nn.Linear, got %s" % type(linear).__name__)
    problems = []
    if rnn.bidirectional:
        problems.append("bidirectional=True (issmpc's networks are causal state-space models)")
    if getattr(rnn, "proj_size", 0):
        problems.append("proj_size=%d (an LSTM with projections has no issmpc form)" % rnn.proj_size)
    if linear.in_features != rnn.hidden_size:
        problems.append("the Linear layer takes %d features, the network's hidden size is %d"
                        % (linear.in_features, rnn.hidden_size))
    if problems:
        raise InputError("from_torch: " + "; ".join(problems))


def _bias(rnn, name, k, rows):
    b = getattr(rnn, "%s_l%d" % (name, k), None) if rnn.bias else None
    return np.zeros(rows) if b is None else _np(b)


def _lstm_layer(rnn, k):
    """One PyTorch LSTM layer's weights as the ``lstm`` class's weights object (its C, b_y zero)."""
    n = rnn.hidden_size
    w_ih, w_hh = _np(getattr(rnn, "weight_ih_l%d" % k)), _np(getattr(rnn, "weight_hh_l%d" % k))
    b = _bias(rnn, "bias_ih", k, 4 * n) + _bias(rnn, "bias_hh", k, 4 * n)
    blocks = {"i": slice(0, n), "f": slice(n, 2 * n), "c": slice(2 * n, 3 * n), "o": slice(3 * n, 4 * n)}
    w = {}
    for gate, rows in blocks.items():
        w["W_" + gate] = _rows(w_ih[rows])
        w["U_" + gate] = _rows(w_hh[rows])
        w["b_" + gate] = _rows(b[rows])
    return w


def _gru_layer(rnn, k):
    """One PyTorch GRU layer as the ``gru`` class's weights object, where an exact one exists."""
    n = rnn.hidden_size
    w_ih, w_hh = _np(getattr(rnn, "weight_ih_l%d" % k)), _np(getattr(rnn, "weight_hh_l%d" % k))
    b_ih, b_hh = _bias(rnn, "bias_ih", k, 3 * n), _bias(rnn, "bias_hh", k, 3 * n)
    r_, z_, c_ = slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n)
    w_hn, b_hn = w_hh[c_], b_hh[c_]
    w = {"W_z": _rows(w_ih[z_]), "U_z": _rows(w_hh[z_]), "b_z": _rows(b_ih[z_] + b_hh[z_])}
    b_r = b_ih[r_] + b_hh[r_]
    if not np.any(w_hn - np.diag(np.diag(w_hn))) and not np.any(b_hn):
        # r∘(W_hn h) = W_hn (r∘h) for a diagonal W_hn: the reset gate is issmpc's f.
        w.update({"W_f": _rows(w_ih[r_]), "U_f": _rows(w_hh[r_]), "b_f": _rows(b_r),
                  "W_r": _rows(w_ih[c_]), "U_r": _rows(w_hn), "b_r": _rows(b_ih[c_])})
    elif not np.any(w_ih[r_]) and not np.any(w_hh[r_]):
        # A constant reset gate c = σ(b_r): r∘(W_hn h + b_hn) = U_r (f∘h) + c∘b_hn with the uniform
        # f = σ(0) = ½ and U_r = 2 diag(c) W_hn. (A uniform f keeps σ̄_f and ‖U_r‖ as small as the
        # function allows, so the certificate is not made worse by the map.)
        c = 1.0 / (1.0 + np.exp(-b_r))
        w.update({"W_f": _rows(np.zeros((n, w_ih.shape[1]))), "U_f": _rows(np.zeros((n, n))),
                  "b_f": _rows(np.zeros(n)), "W_r": _rows(w_ih[c_]), "U_r": _rows(2.0 * c[:, None] * w_hn),
                  "b_r": _rows(b_ih[c_] + c * b_hn)})
    else:
        raise InputError(
            "from_torch: layer %d of this torch.nn.GRU has no exact issmpc GRU: PyTorch applies the reset gate "
            "after the recurrent product, r∘(W_hn h + b_hn), issmpc before it, U_r (f∘x) (docs/models.md#gru). "
            "They agree only when W_hn (weight_hh_l%d rows %d..%d) is diagonal and b_hn is zero, or when the "
            "reset gate is constant (its weight_ih and weight_hh rows zero)" % (k, k, 2 * n, 3 * n - 1))
    return w


def _normalization(normalization, nu, ny):
    if normalization is None:
        raise InputError("from_torch: normalization is required: a dict u_min, u_max (n_u each), y_min, y_max "
                         "(n_y each), physical units, with u_n = 2 (u - u_min) / (u_max - u_min) - 1 as used to "
                         "train the network")
    out = {}
    for key, n in (("u_min", nu), ("u_max", nu), ("y_min", ny), ("y_max", ny)):
        if key not in normalization:
            raise InputError("from_torch: normalization has no '%s' (needed: u_min, u_max, y_min, y_max)" % key)
        v = np.atleast_1d(np.asarray(normalization[key], dtype=float))
        if v.shape != (n,):
            raise InputError("from_torch: normalization['%s'] has %d entries, the network needs %d" % (key, v.size, n))
        out[key] = v.tolist()
    return out


def model_file_dict(rnn, linear, normalization, sample_time_s=10.0, input_names=None, output_names=None,
                    metadata=None):
    """The issmpc model file (a dict, format issmpc-model) of a PyTorch network; see from_torch."""
    torch = _torch()
    _check_rnn(rnn, linear, torch)
    is_lstm = isinstance(rnn, torch.nn.LSTM)
    layer = _lstm_layer if is_lstm else _gru_layer
    n, nu, ny = rnn.hidden_size, rnn.input_size, linear.out_features
    layers = [layer(rnn, k) for k in range(rnn.num_layers)]
    C, b_y = _np(linear.weight), (_np(linear.bias) if linear.bias is not None else np.zeros(ny))
    if rnn.num_layers == 1:
        weights = dict(layers[0], C=_rows(C), b_y=_rows(b_y))
        cls = "lstm" if is_lstm else "gru"
    else:
        for w in layers:  # a layer's own output map is not used by the stack (docs/models.md#deep-networks)
            w.update(C=[[0.0] * n], b_y=[0.0])
        weights = {"layers": layers, "C": _rows(C), "b_y": _rows(b_y)}
        cls = "deep_lstm" if is_lstm else "deep_gru"
    f = {"format": "issmpc-model", "version": 1, "class": cls, "layers": [n] * rnn.num_layers, "nu": nu, "ny": ny,
         "weights": weights, "normalization": _normalization(normalization, nu, ny),
         "sample_time_s": float(sample_time_s),
         "metadata": dict({"source": "issmpc.from_torch (torch %s)" % torch.__version__}, **(metadata or {}))}
    if input_names is not None:
        f["input_names"] = list(input_names)
    if output_names is not None:
        f["output_names"] = list(output_names)
    return f


def from_torch(rnn, linear, normalization, sample_time_s=10.0, input_names=None, output_names=None, path=None,
               metadata=None):
    """An issmpc :class:`Model` from a ``torch.nn.LSTM``/``torch.nn.GRU`` (batch_first either way) and its
    ``torch.nn.Linear`` output. ``normalization``: u_min, u_max, y_min, y_max in physical units, as the
    training data were normalised. ``path``: also write the model file there.
    """
    f = model_file_dict(rnn, linear, normalization, sample_time_s, input_names, output_names, metadata)
    model = Model.from_json(json.dumps(f), "from_torch(%s)" % type(rnn).__name__)
    if path is not None:
        model.save(str(path))
    return model


def to_torch(model, dtype=None):
    """(torch.nn.LSTM or torch.nn.GRU, torch.nn.Linear) computing the same function as ``model`` (normalised
    units; batch_first=True); float64 unless ``dtype``. A GRU whose reset gate has no PyTorch form is
    refused, as in from_torch."""
    torch = _torch()
    dtype = dtype or torch.float64
    cls = model.model_class
    if cls not in ("lstm", "deep_lstm", "gru", "deep_gru"):
        raise InputError("to_torch: class '%s' has no PyTorch counterpart (lstm, deep_lstm, gru, deep_gru do)" % cls)
    w = model.weights
    layers = w["layers"] if cls.startswith("deep_") else [w]
    sizes = model.layers
    if len(set(sizes)) != 1:
        raise InputError("to_torch: layers %s of different sizes: torch.nn.%s has one hidden size for all layers"
                         % (sizes, "LSTM" if "lstm" in cls else "GRU"))
    n = sizes[0]
    is_lstm = "lstm" in cls
    rnn = (torch.nn.LSTM if is_lstm else torch.nn.GRU)(model.nu, n, num_layers=len(layers), batch_first=True,
                                                       dtype=dtype)
    linear = torch.nn.Linear(n, model.ny, dtype=dtype)
    with torch.no_grad():
        for k, lw in enumerate(layers):
            ih, hh, b = (_lstm_back if is_lstm else _gru_back)(lw, k)
            getattr(rnn, "weight_ih_l%d" % k).copy_(torch.tensor(ih, dtype=dtype))
            getattr(rnn, "weight_hh_l%d" % k).copy_(torch.tensor(hh, dtype=dtype))
            getattr(rnn, "bias_ih_l%d" % k).copy_(torch.tensor(b[0], dtype=dtype))
            getattr(rnn, "bias_hh_l%d" % k).copy_(torch.tensor(b[1], dtype=dtype))
        linear.weight.copy_(torch.tensor(np.asarray(w["C"]), dtype=dtype))
        linear.bias.copy_(torch.tensor(np.asarray(w["b_y"]), dtype=dtype))
    return rnn, linear


def _lstm_back(w, k):
    g = lambda p: np.asarray(w[p], dtype=float)  # noqa: E731
    ih = np.vstack([g("W_i"), g("W_f"), g("W_c"), g("W_o")])
    hh = np.vstack([g("U_i"), g("U_f"), g("U_c"), g("U_o")])
    b = np.concatenate([g("b_i"), g("b_f"), g("b_c"), g("b_o")])
    return ih, hh, (b, np.zeros_like(b))


def _gru_back(w, k):
    g = lambda p: np.asarray(w[p], dtype=float)  # noqa: E731
    W_f, U_f, b_f, U_r = g("W_f"), g("U_f"), g("b_f"), g("U_r")
    n = U_r.shape[0]
    if not np.any(W_f) and not np.any(U_f):
        # A constant f = σ(b_f) = c: PyTorch's r = c with W_hn = diag(1/c) U_r diag(c), b_hn = 0.
        c = 1.0 / (1.0 + np.exp(-b_f))
        if np.min(c) < 1e-200:
            raise InputError("to_torch: layer %d's constant f gate is zero to machine precision (b_f < -460): "
                             "its reset-gate map would divide by it" % k)
        w_hn = (U_r / c[:, None]) * c[None, :]
    elif not np.any(U_r - np.diag(np.diag(U_r))):
        w_hn = U_r
    else:
        raise InputError("to_torch: layer %d's U_r is not diagonal and its f gate is not constant: PyTorch's GRU "
                         "applies the reset gate after the recurrent product, so no torch.nn.GRU computes this "
                         "network" % k)
    ih = np.vstack([W_f, g("W_z"), g("W_r")])
    hh = np.vstack([U_f, g("U_z"), w_hn])
    b_ih = np.concatenate([b_f, g("b_z"), g("b_r")])
    return ih, hh, (b_ih, np.zeros(3 * n))
