"""The Python module against the engine and the command line (run by ctest with PYTHONPATH set)."""
import json
import os
import subprocess

import numpy as np
import pytest

import lsm

SOURCE = os.environ.get("LSM_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
LSM_EXE = os.environ.get("LSM_EXE", os.path.join(SOURCE, "build", "lsm"))

SMALL = """
name = "small"
[lattice]
nx = 8
ny = 8
[boundary]
x = "periodic"
y = "periodic"
[initial]
velocity_rms = 0.01
[time]
steps = 400
[output]
energy_interval = 10
"""


def test_arrays_are_views_of_the_engine_state():
    sim = lsm.Simulation.from_toml(SMALL)
    assert sim.particles == 64
    x = sim.x
    assert x.shape == (64,) and x.dtype == np.float64
    sim.step(5)
    # The same memory: the view sees the engine's new positions without being fetched again.
    assert np.array_equal(x, sim.x)
    assert np.shares_memory(x, sim.x)
    speeds = np.hypot(sim.vx, sim.vy)
    assert speeds.max() > 0
    assert sim.id.dtype == np.int32 and list(sim.id[:3]) == [0, 1, 2]


def test_a_mass_edited_through_its_view_counts_after_refresh():
    # A uniform lattice's kicks take 1/m from the first particle alone; an edited mass, once
    # refreshed, is that particle's own: the bonds' internal forces then keep the momentum.
    sim = lsm.Simulation.from_toml(SMALL)
    mass, vx, vy = sim.mass, sim.vx, sim.vy  # (views taken before the steps that look at the masses)
    sim.step(3)
    mass[0] *= 2.0
    mass[5] *= 3.0
    sim.refresh()
    p0 = np.array([np.dot(mass, vx), np.dot(mass, vy)])
    sim.step(50)
    p1 = np.array([np.dot(mass, vx), np.dot(mass, vy)])
    assert np.abs(p1 - p0).max() < 1e-13


def test_energy_accounts_balance():
    sim = lsm.Simulation.from_toml(SMALL)
    sim.run()
    e = sim.energy()
    for key in ("kinetic", "elastic", "viscous", "fracture", "heat", "work", "balance_error"):
        assert key in e
    assert e["step"] == 400
    assert sim.summary()["energy_balance_error_max"] < 1e-3


# A block with breaking bonds and friction between a floor and a moving wall, adaptive step: the
# energy sampled between steps is an observer (its pass rewrote the forces the next kick reads,
# the moving wall's at a time a last bit apart: the run drifted by 1e-9 in 2,100 steps).
OBSERVED = """
name = "observed"
[lattice]
nx = 12
ny = 6
origin = [0.0, 0.5]
[bond]
eps_c = 0.03
[friction]
mu_s = 0.5
mu_d = 0.4
[gravity]
g = [0.0005, -0.001]
[initial]
velocity_rms = 0.05
[time]
dt = 0.1
adaptive = true
[[wall]]
name = "floor"
point = [0.0, 0.0]
normal = [0.0, 1.0]
[[wall]]
name = "press"
point = [0.0, 5.5]
normal = [0.0, -1.0]
velocity = [0.01, -0.002]
"""


def test_energy_between_steps_changes_no_later_bit():
    def run(sample):
        sim = lsm.Simulation.from_toml(OBSERVED)
        for _ in range(150):
            sim.step(7)
            if sample:
                sim.energy()
        return sim.x.copy(), sim.vx.copy(), sim.fx.copy(), sim.summary()["heat"]
    plain, observed = run(False), run(True)
    for a, b in zip(plain[:3], observed[:3]):
        assert np.array_equal(a, b)
    assert plain[3] == observed[3]


def test_callback_every_n_steps():
    sim = lsm.Simulation.from_toml(SMALL)
    seen = []
    sim.step(100, callback=lambda s: seen.append(s.step_count), every=25)
    assert seen == [25, 50, 75, 100]


def test_break_bond_books_its_energy_as_fracture():
    sim = lsm.Simulation.from_toml(SMALL)
    sim.step(50)
    bonds = sim.bonds
    before = sim.energy()
    assert sim.break_bond(0, 1)
    assert not sim.break_bond(0, 1)  # broken for ever
    after = sim.energy()
    assert sim.bonds == bonds - 1 and sim.broken_bonds == 1
    assert after["fracture"] > before["fracture"]
    sim.step(200)
    assert sim.summary()["energy_balance_error_max"] < 1e-3


def test_move_books_work_and_tag_sets_bits():
    sim = lsm.Simulation.from_toml(SMALL)
    w0 = sim.energy()["work"]
    sim.move([5], 0.01, 0.0)
    assert sim.energy()["work"] != w0
    sim.step(100)
    assert sim.summary()["energy_balance_error_max"] < 1e-3
    sim.tag([3, 4], 0b100)
    assert sim.tags[3] & 0b100 and sim.tags[4] & 0b100 and not sim.tags[5] & 0b100


def test_renumber_moves_rows_and_keeps_ids():
    sim = lsm.Simulation.from_toml(SMALL)
    sim.step(20)
    x, ids = sim.x, sim.id
    before = dict(zip(ids.tolist(), x.tolist()))
    e0 = sim.energy()
    order = np.arange(64)[::-1].copy()
    sim.renumber(order)
    assert list(ids[:2]) == [63, 62]  # the same views, rows moved
    assert all(before[i] == xi for i, xi in zip(ids.tolist(), x.tolist()))
    e1 = sim.energy()
    assert abs(e1["elastic"] - e0["elastic"]) < 1e-12 * abs(e0["elastic"])
    sim.step(100)
    assert sim.summary()["energy_balance_error_max"] < 1e-3
    with pytest.raises(ValueError, match="renumber"):
        sim.renumber([0] * 64)


def test_bad_scenario_raises_one_line():
    with pytest.raises(ValueError, match="time.dtt"):
        lsm.Simulation.from_toml("[lattice]\n[time]\ndtt = 1\n")


def test_bad_values_from_python_raise_and_nan_stops_the_run():
    sim = lsm.Simulation.from_toml(SMALL)
    for call, what in ((lambda: sim.set_viscosity(-5.0), "viscosity"), (lambda: sim.set_viscosity(float("nan")), "viscosity"),
                       (lambda: sim.step(-5), "n must be"), (lambda: sim.move([999999], 0.1, 0.0), "no particle has id 999999"),
                       (lambda: sim.tag([999999], 1), "no particle has id 999999"),
                       (lambda: sim.move([1], float("nan"), 0.0), "displacement")):
        with pytest.raises(ValueError, match=what):
            call()
    sim.step(5)
    sim.x[0] = float("nan")  # through the array: the next energy sample stops the run, naming the particle
    sim.refresh()
    with pytest.raises(RuntimeError, match="unstable at step .*, particle 0"):
        sim.run()


def test_same_summary_figures_as_lsm_run(tmp_path):
    # The Python example's driver against the command line on examples/tension.toml.
    overrides = ["time.steps=3000"]
    out = tmp_path / "run"
    subprocess.run([LSM_EXE, "run", os.path.join(SOURCE, "examples", "tension.toml"), "--out",
                    str(out)] + [a for o in overrides for a in ("--set", o)], check=True,
                   capture_output=True)
    cli = json.loads((out / "summary.json").read_text())
    sim = lsm.Simulation.from_file(os.path.join(SOURCE, "examples", "tension.toml"), overrides)
    sim.run()
    py = sim.summary()
    for key in ("particles", "steps", "simulated_time", "broken_bonds",
                "energy_balance_error_max", "energy_balance_error_final",
                "energy_balance_error_raw_max"):
        assert py[key] == cli[key], key
