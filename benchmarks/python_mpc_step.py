#!/usr/bin/env python3
"""The Python binding's overhead on one MPC step (docs/performance.md#python).

The same issmpc.Mpc (the paper's MPC, N = 10, on scenarios/models/ph_lstm_nx7.json) repeats one
warm-started step from a steady state of 7.5 pH, timed call by call from Python (time.perf_counter_ns
around mpc.step) and in a C++ loop inside the module (Mpc._cxx_step_times_ns, the same call without
Python); the difference of the medians is what a Python closed loop pays per step. Repetitions are
interleaved in blocks so that both see the same machine state.

    PYTHONPATH=build/python /usr/bin/python3 benchmarks/python_mpc_step.py [--solver projected_newton]
"""
import argparse
import os
import statistics
import sys
import time

import numpy as np

import issmpc

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def measure(solver, blocks=20, per_block=500):
    model = issmpc.load_model(os.path.join(ROOT, "scenarios", "models", "ph_lstm_nx7.json"))
    plant = issmpc.Plant("ph_reactor")
    mpc = issmpc.Mpc(model, solver=solver, u_min=plant.input_min, u_max=plant.input_max)
    setpoint = np.array([7.5])
    # The model's own steady state at the set-point: every step is the same warm solve.
    mpc.step(np.zeros(model.state_dim), setpoint)
    chi = np.array(mpc.equilibrium["chi"])
    for _ in range(50):
        mpc.step(chi, setpoint)
    py_times, cxx_times = [], []
    clock = time.perf_counter_ns
    step = mpc.step
    for _ in range(blocks):
        for _ in range(per_block):
            t0 = clock()
            step(chi, setpoint)
            py_times.append(clock() - t0)
        cxx_times.extend(mpc._cxx_step_times_ns(chi, setpoint, per_block).tolist())
    return statistics.median(py_times), statistics.median(cxx_times), mpc.last


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="projected_newton")
    ap.add_argument("--blocks", type=int, default=20)
    ap.add_argument("--per-block", type=int, default=500)
    a = ap.parse_args(argv)
    py, cxx, last = measure(a.solver, a.blocks, a.per_block)
    print("solver %s: median step from Python %.2f us, in C++ %.2f us: overhead %.2f us (%d iteration(s), %s)"
          % (a.solver, py / 1e3, cxx / 1e3, (py - cxx) / 1e3, last["iterations"], last["status"]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
