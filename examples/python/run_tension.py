#!/usr/bin/python3
"""Runs examples/tension.toml from Python, as `lsm run` does, printing progress from a callback.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/run_tension.py
The summary figures it prints equal those of `./build/lsm run examples/tension.toml`.
"""
import os
import sys

import numpy as np

import lsm

here = os.path.dirname(os.path.abspath(__file__))
sim = lsm.Simulation.from_file(os.path.join(here, "..", "tension.toml"), sys.argv[1:])


def report(s):
    # Numpy views of the engine's arrays: no copy, always current.
    top = s.y > 25.0
    print(f"step {s.step_count:6d}  t = {s.time:8.1f}  broken bonds {s.broken_bonds:5d}  "
          f"mean height of the pulled rows {np.mean(s.y[top]):.4f}")


sim.run(callback=report, every=2000)
for key, value in sim.summary().items():
    print(f"{key}: {value}")
