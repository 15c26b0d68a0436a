"""The worked example of docs/python.md runs end to end (a short training; the data set is external)."""
import os
import re
import sys

import pytest

from conftest import SOURCE_DIR

pytest.importorskip("torch", reason="PyTorch is not installed (apt-get install python3-torch)")
pytest.importorskip("matplotlib", reason="matplotlib is not installed (apt-get install python3-matplotlib)")
DATA = os.path.join(SOURCE_DIR, "..", "shared", "data", "Dataset_6000.mat")
sys.path.insert(0, os.path.join(SOURCE_DIR, "python", "examples"))


@pytest.mark.skipif(not os.path.exists(DATA), reason="../shared/data/Dataset_6000.mat is absent (external data)")
def test_the_example_runs_end_to_end(tmp_path, capsys):
    import torch_lstm_pipeline
    assert torch_lstm_pipeline.main(["--data", DATA, "--out", str(tmp_path), "--epochs", "3"]) == 0
    out = capsys.readouterr().out
    assert "delta_iss = True" in out
    assert re.search(r"closed loop lstm_observer/ipopt .*, 0 fallbacks", out), out
    assert os.path.getsize(tmp_path / "torch_lstm_closed_loop.png") > 10000
