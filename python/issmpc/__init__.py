"""issmpc from Python: models, plants, observers and the MPC of the C++ framework, scenario runs and
their results as NumPy arrays, and PyTorch networks in and out (docs/python.md).

The solvers, the plant and the training stay in C++; this package binds them (``_issmpc``, pybind11)
and adds what is easier in Python: reading a run's folder, converting a PyTorch network.

Units: ``Model.simulate``, ``Observer.update``, ``Mpc.step`` and ``Plant`` take and return physical
values (the model file's normalisation maps them); the ``*_normalized`` variants and the model's
state χ are in the network's normalised units, as in the C++ code.
"""

import csv as _csv
import json as _json
import os as _os

import numpy as _np

from ._issmpc import (  # noqa: F401  (the public API)
    InputError,
    Model,
    Mpc,
    Observer,
    Plant,
    __version__,
    plugin_load_problems,
    plugins,
    run_scenario as _run_scenario,
)

__all__ = [
    "InputError", "Model", "Mpc", "Observer", "Plant", "Run", "Table", "__version__", "from_torch", "load_model",
    "load_run", "plugins", "plugin_load_problems", "run", "to_torch",
]


# ---- models -------------------------------------------------------------------------------------

def load_model(path):
    """Reads a model file of any class (``issmpc-lstm`` or ``issmpc-model``)."""
    return Model.load(_os.fspath(path))


def _certify(self, u_max=1.0):
    """The certificate as a dict: exactly what ``issmpc certify --json`` prints for this model."""
    return _json.loads(self.certificate_json(u_max))


def _simulate(self, u, chi0=None, normalized=False):
    """Free run from χ0 (default: zero) over the inputs ``u`` (T × n_u, or T for one input).

    Returns y (T × n_y) with y(k) = g(χ(k)), read before u(k) is applied (no feedthrough). Physical
    units unless ``normalized``.
    """
    u = _as_matrix(u, self.nu, "u")
    if chi0 is None:
        chi0 = _np.zeros(self.state_dim)
    if normalized:
        return self.simulate_normalized(u, _np.asarray(chi0, dtype=float))
    y_n = self.simulate_normalized(self.normalize_u(u), _np.asarray(chi0, dtype=float))
    return self.denormalize_y(y_n)


def _weights(self):
    """The model file's "weights" object as a dict (the class's own layout, docs/models.md)."""
    return _json.loads(self.weights_json())


Model.certify = _certify
Model.simulate = _simulate
Model.weights = property(_weights)


def _as_matrix(a, cols, what):
    a = _np.asarray(a, dtype=float)
    if a.ndim == 1 and cols == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2:
        raise InputError("%s must be a (T, %d) array, got shape %s" % (what, cols, a.shape))
    return a


# ---- runs ---------------------------------------------------------------------------------------

def _yaml_value(v):
    """A --set value as the scenario loader reads it (YAML flow syntax)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple, _np.ndarray)):
        return "[" + ", ".join(_yaml_value(x) for x in list(v)) + "]"
    if isinstance(v, (float, _np.floating)):
        return repr(float(v))  # a NumPy scalar's repr may name its type; a float's round-trips
    return str(v)


def run(scenario, set=None, results_root="results", run_id="", jobs=0, quiet=False):
    """Runs a scenario file (or its sweep) as ``issmpc run`` does and returns the :class:`Run`.

    ``set`` overrides keys, e.g. ``{"seed": 3, "control.pairs": ["ekf/ipopt"]}`` (as ``--set``).
    Bad input raises :class:`InputError` before anything runs; a run that fails returns a Run with
    ``ok`` False and its message. The run happens in a child process: Ctrl-C stops it (the folder is
    left unfinished, ``issmpc runs --clean`` removes it) and raises KeyboardInterrupt.
    """
    sets = []
    for k, v in (set or {}).items():
        if v is None:
            raise InputError("run: set[%r] is None; give a value (a number, bool, string or list)" % k)
        sets.append("%s=%s" % (k, _yaml_value(v)))
    out = _run_scenario(_os.fspath(scenario), sets, _os.fspath(results_root), run_id, int(jobs), bool(quiet))
    r = load_run(out["dir"]) if out["ok"] and out["dir"] else Run(out["dir"])
    r.ok = bool(out["ok"])
    r.message = out["message"]
    r.kind = out["kind"]
    return r


class Table(dict):
    """A CSV file's columns as NumPy arrays (a dict: column name → array)."""

    def frame(self):
        """The table as a pandas DataFrame (needs pandas)."""
        try:
            import pandas
        except ImportError as e:  # pragma: no cover - depends on the machine
            raise ImportError("Table.frame() needs pandas (apt-get install python3-pandas)") from e
        return pandas.DataFrame(dict(self))


def read_csv(path):
    """A CSV file of a run (numbers; 'nan' where empty) as a :class:`Table`."""
    with open(path, newline="") as f:
        rows = list(_csv.reader(f))
    if not rows:
        raise InputError("%s: empty CSV file" % path)
    header, body = rows[0], rows[1:]
    t = Table()
    for j, name in enumerate(header):
        col = [r[j] if j < len(r) else "" for r in body]
        try:
            t[name] = _np.array([float(x) if x != "" else _np.nan for x in col])
        except ValueError:
            t[name] = _np.array(col, dtype=object)
    return t


class Run:
    """A run (or sweep) folder and what it holds, read lazily where it is large."""

    def __init__(self, path):
        self.dir = _os.fspath(path)
        self.ok = _os.path.exists(_os.path.join(self.dir, "summary.json")) or \
            _os.path.exists(_os.path.join(self.dir, "sweep.json"))
        self.message = ""
        self.kind = "sweep" if _os.path.exists(_os.path.join(self.dir, "sweep.json")) else "run"

    def _path(self, *parts):
        return _os.path.join(self.dir, *parts)

    @property
    def summary(self):
        """summary.json (a run) or sweep.json (a sweep) as a dict."""
        name = "sweep.json" if self.kind == "sweep" else "summary.json"
        with open(self._path(name)) as f:
            return _json.load(f)

    @property
    def scenario_yaml(self):
        """The scenario as run (every default filled in), as text."""
        with open(self._path("scenario.yaml" if self.kind == "run" else "sweep.yaml")) as f:
            return f.read()

    @property
    def model(self):
        """The run's model.json as a :class:`Model` (None when the run wrote none)."""
        p = self._path("model.json")
        return load_model(p) if _os.path.exists(p) else None

    @property
    def closed_loop(self):
        """The closed loops: pair name ('lstm_observer/ipopt') → :class:`Table` of closed_loop/<pair>.csv."""
        d = self._path("closed_loop")
        if not _os.path.isdir(d):
            return {}
        return {n[:-4].replace("+", "/"): read_csv(_os.path.join(d, n))
                for n in sorted(_os.listdir(d)) if n.endswith(".csv")}

    @property
    def training_log(self):
        p = self._path("training_log.csv")
        return read_csv(p) if _os.path.exists(p) else None

    @property
    def dataset(self):
        """dataset.csv as a :class:`Table` (None unless the scenario saved it: dataset.save: [csv])."""
        p = self._path("dataset.csv")
        return read_csv(p) if _os.path.exists(p) else None

    @property
    def aggregate(self):
        """A sweep's aggregate.csv as a :class:`Table` (None for a run)."""
        p = self._path("aggregate.csv")
        return read_csv(p) if _os.path.exists(p) else None

    def __repr__(self):
        return "issmpc.Run(%r, kind=%s, ok=%s)" % (self.dir, self.kind, self.ok)


def load_run(path):
    """Opens a run or sweep folder (results/<name>/<run id>)."""
    path = _os.fspath(path)
    if not _os.path.isdir(path):
        raise InputError("%s is not a run folder (results/<scenario name>/<run id>)" % path)
    if not any(_os.path.exists(_os.path.join(path, n)) for n in ("summary.json", "sweep.json", "scenario.yaml",
                                                                  "sweep.yaml")):
        raise InputError("%s holds no summary.json, sweep.json or scenario.yaml: not a run or sweep folder" % path)
    return Run(path)


# ---- PyTorch ------------------------------------------------------------------------------------

def from_torch(*args, **kwargs):
    """A PyTorch LSTM/GRU (with its nn.Linear output) as an issmpc Model; see issmpc.torch_models."""
    from . import torch_models
    return torch_models.from_torch(*args, **kwargs)


def to_torch(*args, **kwargs):
    """An issmpc Model as (torch.nn.LSTM or GRU, torch.nn.Linear); see issmpc.torch_models."""
    from . import torch_models
    return torch_models.to_torch(*args, **kwargs)
