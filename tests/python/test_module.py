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


# A block with breaking bonds and friction between a floor and a moving wall, adaptive step
# (tests/data/moving_wall_block.toml, test_checkpoint.cpp's): the energy sampled between steps is an observer (its pass rewrote the forces the next kick reads,
# the moving wall's at a time a last bit apart: the run drifted by 1e-9 in 2,100 steps).
OBSERVED = open(os.path.join(SOURCE, "tests", "data", "moving_wall_block.toml")).read()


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
    # Through the arrays: refused at refresh() or at the next step(), naming the array and row (a
    # NaN ran until the next energy sample, and a negative mass ran on).
    sim.x[0] = float("nan")
    with pytest.raises(ValueError, match=r"^x\[0\] \(particle id 0\): must be finite$"):
        sim.refresh()
    sim.x[0] = 0.5
    sim.vx[3] = float("inf")
    with pytest.raises(ValueError, match=r"^vx\[3\] \(particle id 3\): must be finite$"):
        sim.step(1)
    sim.vx[3] = 0.0
    sim.mass[3] = -1.0
    with pytest.raises(ValueError, match=r"^mass\[3\] \(particle id 3\): must be finite and > 0$"):
        sim.refresh()
    sim.mass[3] = 1.0
    sim.radius[2] = float("nan")
    with pytest.raises(ValueError, match=r"^radius\[2\] \(particle id 2\): must be finite and > 0$"):
        sim.refresh()
    sim.radius[2] = 0.5
    sim.refresh()

    def negative_mass(s):
        s.mass[1] = -1.0
    with pytest.raises(ValueError, match=r"^mass\[1\]"):  # (written by a callback: checked after it)
        sim.step(3, callback=negative_mass, every=1)
    assert sim.step_count == 6
    sim.mass[1] = 1.0
    sim.refresh()
    for call, what in ((lambda: setattr(sim, "gravity", (float("nan"), 0.0)), "gravity: must be finite"),
                       (lambda: sim.break_bond(-1, 0), "no particle has id -1"),
                       (lambda: sim.break_bond(0, 10**6), "no particle has id 1000000"),
                       (lambda: sim.step(10, callback=lambda s: None), "every must be >= 1"),
                       (lambda: sim.id.__setitem__(3, 4), "read-only")):
        with pytest.raises((ValueError, RuntimeError), match=what):
            call()
    assert sim.break_bond(0, 27) is False  # (both exist, not bonded)
    sim.step(400)
    sim.run()  # past time.steps: nothing more
    assert sim.step_count == 406


def test_stages_and_experiments_are_run_by_run_file(tmp_path):
    # lsm.Simulation steps the model alone: a scenario of stages or an experiment is refused in one
    # line (they were dropped unsaid: a different run, other figures); lsm.run_file runs it as lsm run.
    default = os.path.join(SOURCE, "examples", "default.toml")
    overrides = ["stage[1].displacement=0.05"]
    with pytest.raises(ValueError, match=r"\[\[stage\]\] entries are run by lsm.run_file"):
        lsm.Simulation.from_file(default, overrides)
    with pytest.raises(ValueError, match='experiment.type = "fracture" is run by lsm.run_file'):
        lsm.Simulation.from_file(os.path.join(SOURCE, "examples", "fracture.toml"))
    py = lsm.run_file(default, overrides, out=str(tmp_path / "py"))
    subprocess.run([LSM_EXE, "run", default, "--out", str(tmp_path / "cli"), "--set", overrides[0]], check=True,
                   capture_output=True)
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for key in ("steps", "simulated_time", "events", "friction_mean", "energy_balance_error_max", "heat"):
        assert py[key] == cli[key], key
    assert (tmp_path / "py" / "energy.csv").read_bytes() == (tmp_path / "cli" / "energy.csv").read_bytes()


def test_ctrl_c_stops_a_long_step():
    # SIGINT raises KeyboardInterrupt at the end of a step (the loop ran on, unstoppable).
    import signal
    import sys
    import time
    code = ("import lsm, sys\nsim = lsm.Simulation.from_toml(sys.argv[1])\nprint('ready', flush=True)\n"
            "try:\n    sim.step(10**9)\nexcept KeyboardInterrupt:\n    print('stopped at', sim.step_count, flush=True)\n")
    p = subprocess.Popen([sys.executable, "-c", code, SMALL], stdout=subprocess.PIPE, text=True,
                         env=dict(os.environ))
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=20)
    finally:
        p.kill()  # (a step that never stops must not outlive the test)
    assert out.startswith("stopped at "), out
    assert int(out.split()[-1]) > 0


def test_pressure_on_a_plate_without_a_normal_is_refused():
    sim = lsm.Simulation.from_toml(SMALL.replace("[time]", '[[plate]]\nname = "top"\nregion = [-1.0, 5.0, 9.0, 8.0]\n[time]'))
    with pytest.raises(ValueError, match="plate 'top' has no normal"):
        sim.set_plate_pressure("top", 0.01)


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
