"""Paths for the pytest suite: the source tree, the build (its CLI), a scratch results root.

Run by ctest (test `pytest`, which sets ISSMPC_SOURCE_DIR, ISSMPC_BUILD_DIR and PYTHONPATH), or by hand:
    PYTHONPATH=build/python /usr/bin/python3 -m pytest python/tests
"""
import os
import subprocess

import pytest

SOURCE_DIR = os.environ.get("ISSMPC_SOURCE_DIR", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
BUILD_DIR = os.environ.get("ISSMPC_BUILD_DIR", os.path.join(SOURCE_DIR, "build"))
CLI = os.path.join(BUILD_DIR, "bin", "issmpc")
PAPER_MODEL = os.path.join(SOURCE_DIR, "scenarios", "models", "ph_lstm_nx7.json")


@pytest.fixture
def cli():
    """Runs the build's command-line tool and returns its stdout."""
    def run(*args):
        return subprocess.run([CLI, *args], check=True, capture_output=True, text=True).stdout
    return run


@pytest.fixture
def paper_model():
    import issmpc
    return issmpc.load_model(PAPER_MODEL)
