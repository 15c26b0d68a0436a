"""Scenario runs from Python: issmpc.run, load_run, Ctrl-C, bad input."""
import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import issmpc
from conftest import CLI, SOURCE_DIR

DATASET = os.path.join(SOURCE_DIR, "scenarios", "ph_dataset.yaml")


def test_run_returns_the_summary_and_load_run_reads_the_folder(tmp_path):
    r = issmpc.run(DATASET, set={"seed": 7, "dataset.save": ["csv"]}, results_root=tmp_path, quiet=True)
    assert r.ok and r.kind == "run"
    assert os.path.isfile(os.path.join(r.dir, "summary.json"))
    with open(os.path.join(r.dir, "summary.json")) as f:
        assert r.summary == json.load(f)
    assert r.summary["seed"] == 7
    again = issmpc.load_run(r.dir)
    ds = again.dataset
    assert ds is not None and len(ds) > 0
    assert all(isinstance(v, np.ndarray) for v in ds.values())
    assert "seed: 7" in again.scenario_yaml


def test_run_with_a_bad_key_raises_before_anything_runs(tmp_path):
    with pytest.raises(issmpc.InputError, match="dataset.train_experimentz"):
        issmpc.run(DATASET, set={"dataset.train_experimentz": 3}, results_root=tmp_path, quiet=True)
    assert not os.path.exists(os.path.join(tmp_path, "ph_dataset"))
    with pytest.raises(issmpc.InputError):
        issmpc.run(tmp_path / "missing.yaml", results_root=tmp_path)
    with pytest.raises(issmpc.InputError, match="None"):
        issmpc.run(DATASET, set={"seed": None}, results_root=tmp_path)


def test_load_run_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(issmpc.InputError, match="not a run folder"):
        issmpc.load_run(tmp_path / "nothing")
    with pytest.raises(issmpc.InputError, match="not a run or sweep folder"):
        issmpc.load_run(tmp_path)


def test_ctrl_c_stops_a_long_run_cleanly(tmp_path):
    # The paper's pipeline trains for tens of seconds; a SIGINT once its folder is there must stop it.
    def interrupt_when_running():
        for _ in range(3000):  # up to 30 s for the child to create its folder with its RUNNING marker
            if any(f == "RUNNING" for _, _, files in os.walk(tmp_path) for f in files):
                break
            time.sleep(0.01)
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGINT)
    timer = threading.Thread(target=interrupt_when_running, daemon=True)
    t0 = time.monotonic()
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            issmpc.run(os.path.join(SOURCE_DIR, "scenarios", "paper_ph.yaml"), results_root=tmp_path, quiet=True)
    finally:
        timer.join()  # never leave a SIGINT pending for the next test
    assert time.monotonic() - t0 < 40
    # The run's folder is left unfinished (no summary.json, its process gone), as after a killed run.
    listing = json.loads(subprocess.run([CLI, "runs", "--json", "--results", str(tmp_path)], check=True,
                                        capture_output=True, text=True).stdout)
    assert [f["state"] for f in listing] == ["unfinished"]
