"""`lsm plot` (python/lsm_plot): the figures of a real run through the real `lsm`, the experiment
figures from synthesized files of the experiments' contract, the movie, and the one-line errors."""
import json
import os
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

SOURCE = os.environ.get("LSM_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
LSM_EXE = os.environ.get("LSM_EXE", os.path.join(SOURCE, "build", "lsm"))
sys.path.insert(0, os.path.join(SOURCE, "python"))

from lsm_plot import cli  # noqa: E402
from lsm_plot.particles import choose  # noqa: E402
from lsm_plot.run_files import PlotError, Run  # noqa: E402

# A block pulled apart (bonds break) whose broken faces touch with friction (contacts), with
# snapshots: every figure of a plain run has something to show.
BLOCK = """
name = "plotblock"
[lattice]
nx = 20
ny = 10
[bond]
eps_c = 0.02
[friction]
mu = 0.5
[viscosity]
nu = 0.02
[time]
dt = 0.2
steps = 3000
[[plate]]
name = "bottom"
region = [-1.0, -1.0, 25.0, 1.0]
velocity = [0.0, 0.0]
[[plate]]
name = "top"
region = [-1.0, 7.0, 25.0, 10.0]
velocity = [0.003, 0.006]
ramp_time = 50.0
[output]
energy_interval = 50
snapshot_interval = 500
"""

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def lsm(*args):
    return subprocess.run([LSM_EXE, *map(str, args)], capture_output=True, text=True, timeout=300)


def check_png(path):
    """A complete PNG: signature, an IHDR of non-zero size first, IEND last, and Pillow decodes it."""
    data = open(path, "rb").read()
    assert data[:8] == PNG_SIGNATURE, path
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13, path
    width, height = struct.unpack(">II", data[16:24])
    assert width > 100 and height > 100, (path, width, height)
    assert data[-8:-4] == b"IEND", path
    with Image.open(path) as im:
        im.load()
        assert im.size == (width, height)
        # not blank: a drawn figure has many colours
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or [0] * (1 << 20)) > 20, path
    return width, height


def written(stdout):
    return [line for line in stdout.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def block_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plot")
    scenario = folder / "block.toml"
    scenario.write_text(BLOCK)
    out = folder / "run"
    r = lsm("run", scenario, "--out", out)
    assert r.returncode == 0, r.stderr
    return out, r


def test_run_says_how_to_plot(block_run):
    out, r = block_run
    # the command as it was started (LSM_EXE is a path), so the line can be pasted as it is
    assert r.stdout.splitlines()[-1] == f"plot with: {LSM_EXE} plot {out}"


def test_plot_draws_the_budget_contacts_and_pictures(block_run):
    out, _ = block_run
    r = lsm("plot", out, "--color", "all")
    assert r.returncode == 0, r.stderr
    files = written(r.stdout)
    steps = [0, 3000]  # default snapshots: the first and the last (snapshot_interval 500)
    expected = {"energy.png", "contacts.png", "plates.png"} | {  # the block is held by plates
        f"particles_{s:09d}_{c}.png" for s in steps for c in ("broken_bonds", "speed", "heat")}
    assert {os.path.basename(f) for f in files} == expected
    assert all(os.path.dirname(f) == str(out / "figures") for f in files)
    for f in files:
        check_png(f)
    print(f"[ figures ] {len(files)} PNGs from a 20 x 10 block: {', '.join(sorted(expected))}")
    # the run broke bonds and made frictional contacts: both were drawn from real data
    energy = Run(str(out)).table("energy.csv")
    assert energy["fracture"][-1] > 0 and energy["heat"][-1] > 0


def test_snapshots_chosen_by_index(block_run):
    out, _ = block_run
    r = lsm("plot", out, "--snapshots=-2,1", "--color", "speed")  # a value may start with -
    assert r.returncode == 0, r.stderr
    pictures = sorted(os.path.basename(f) for f in written(r.stdout) if "particles_" in f)
    # seven snapshots at steps 0, 500, ..., 3000: index 1 is step 500, index -2 step 2500
    assert pictures == ["particles_000000500_speed.png", "particles_000002500_speed.png"]


def test_movie_has_one_frame_per_snapshot(block_run):
    out, _ = block_run
    r = lsm("plot", out, "--movie", "--movie-format", "gif", "--snapshots", "last")
    assert r.returncode == 0, r.stderr
    gif = out / "figures" / "particles_broken_bonds.gif"
    assert str(gif) in written(r.stdout)
    assert open(gif, "rb").read(6) == b"GIF89a"
    with Image.open(gif) as im:
        assert im.n_frames == 7
        print(f"[ figures ] movie {gif.name}: {im.n_frames} frames of {im.size[0]}x{im.size[1]}")


def test_movie_for_each_colour_asked(block_run):
    out, _ = block_run
    r = lsm("plot", out, "--movie", "--movie-format", "gif", "--movie-frames", "2", "--color", "speed,heat",
            "--snapshots", "last")
    assert r.returncode == 0, r.stderr
    for colour in ("speed", "heat"):
        gif = out / "figures" / f"particles_{colour}.gif"
        assert str(gif) in written(r.stdout)
        with Image.open(gif) as im:
            assert im.n_frames == 2


def test_movie_frames_are_capped(block_run):
    out, _ = block_run
    r = lsm("plot", out, "--movie", "--movie-format", "gif", "--movie-frames", "3",
            "--snapshots", "first")
    assert r.returncode == 0, r.stderr
    with Image.open(out / "figures" / "particles_broken_bonds.gif") as im:
        assert im.n_frames == 3  # first, middle and last of the seven


def test_run_with_plot_flag_plots_at_the_end(tmp_path):
    scenario = tmp_path / "small.toml"
    scenario.write_text(BLOCK.replace("steps = 3000", "steps = 200"))
    out = tmp_path / "run"
    r = lsm("run", scenario, "--out", out, "--plot")
    assert r.returncode == 0, r.stderr
    assert "plot with:" not in r.stdout
    assert written(r.stdout)[-1].startswith(str(out / "figures" / "particles_"))
    check_png(out / "figures" / "energy.png")


def test_waves_example_plots_its_seismograms(tmp_path):
    out = tmp_path / "waves"
    r = lsm("run", os.path.join(SOURCE, "examples", "waves.toml"), "--out", out, "--plot")
    assert r.returncode == 0, r.stderr
    # (and its first and last snapshots: the example writes them)
    assert {os.path.basename(f) for f in written(r.stdout) if "/figures/" in f} == {
        "energy.png", "seismograms.png", "particles_000000000_broken_bonds.png",
        "particles_000001300_broken_bonds.png"}
    check_png(out / "figures" / "seismograms.png")


@pytest.mark.parametrize("args,needle", [
    (["{tmp}/absent"], "run folder '{tmp}/absent' not found"),
    (["{tmp}/empty"], "no run files in '{tmp}/empty'"),
    (["{tmp}/plain-file"], "run folder '{tmp}/plain-file' is a file, not a folder"),
    (["{tmp}/bad-cell"], "bad-cell/energy.csv line 3, column 'kinetic': 'abc' is not a number"),
    (["{tmp}/binary"], "binary/energy.csv is not a CSV table (UnicodeDecodeError"),
    (["{run}", "--color", "pressure"], "--color: 'pressure' is not one of"),
    (["{run}", "--snapshots", "99"], "--snapshots: index 99 is outside the 7 snapshots"),
    (["{run}", "--snapshots", "middle"], "--snapshots: 'middle' is not first, last"),
    (["{run}", "--movie-format", "avi"], "invalid choice: 'avi'"),
])
def test_bad_input_is_one_line_and_exit_2(block_run, tmp_path, args, needle):
    out, _ = block_run
    (tmp_path / "empty").mkdir()
    (tmp_path / "plain-file").write_text("not a folder\n")
    (tmp_path / "bad-cell").mkdir()
    text = (out / "energy.csv").read_text().splitlines()
    row = text[2].split(",")
    row[text[0].split(",").index("kinetic")] = "abc"
    (tmp_path / "bad-cell" / "energy.csv").write_text("\n".join(text[:2] + [",".join(row)] + text[3:]) + "\n")
    (tmp_path / "binary").mkdir()
    (tmp_path / "binary" / "energy.csv").write_bytes(bytes(range(256)) * 8)  # (not UTF-8)
    fill = {"tmp": tmp_path, "run": out}
    r = lsm("plot", *[a.format(**fill) for a in args])
    assert r.returncode == 2
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(("lsm plot: error: ", "lsm: error: ")), lines[0]
    assert needle.format(**fill) in lines[0], lines[0]


def test_truncated_snapshot_is_one_line(block_run, tmp_path):
    out, _ = block_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    snap = sorted((copy / "snapshots").glob("*.vtu"))[-1]
    snap.write_bytes(snap.read_bytes()[:3000])
    r = lsm("plot", copy)
    assert r.returncode == 2
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr  # (VTK's own logger lines are silenced)
    assert lines[0].startswith("lsm plot: error: VTK rejected ") and snap.name in lines[0], lines[0]


# ---- experiment figures, from files written to the contract of notes/experiments.md ----

def write_csv(path, columns, rows):
    with open(path, "w") as f:
        f.write(",".join(columns) + "\n")
        for r in rows:
            f.write(",".join(f"{v:.17g}" if not isinstance(v, str) else v for v in r) + "\n")


def energy_file(folder, n=50):
    t = np.linspace(0.0, 100.0, n)
    work = 0.01 * t
    heat = 0.6 * work
    rows = [(k * 10, t[k], 0.2, 0.1 * work[k], 0.3 * work[k], 0.0, 0.0, heat[k], work[k],
             1e-6 * (k + 1), 1e-4, 0.0) for k in range(n)]
    write_csv(folder / "energy.csv", ["step", "time", "dt", "kinetic", "elastic", "viscous",
                                      "fracture", "heat", "work", "balance_error",
                                      "balance_error_raw", "correction"], rows)


def summary(folder, experiment, **figures):
    (folder / "summary.json").write_text(json.dumps({"experiment": experiment, **figures}))


def make_waves(folder):
    t = np.linspace(0.0, 60.0, 300)
    d = [10.0, 20.0, 30.0]
    cols, data = ["time"], [t]
    for k, dist in enumerate(d):
        cols += [f"r{k}_vx", f"r{k}_vy"]
        data += [np.exp(-((t - dist / 1.06) ** 2)), 0.5 * np.exp(-((t - dist / 0.61) ** 2))]
    write_csv(folder / "seismograms.csv", cols, zip(*data))
    summary(folder, "waves", receivers=[[x, 0.0] for x in d], receiver_distances=d,
            p_wave_speed=1.058, s_wave_speed=0.612, p_wave_speed_theory=1.0607,
            s_wave_speed_theory=0.6124, p_wave_ratio=0.998, s_wave_ratio=0.999)
    return {"seismograms.png"}


def make_elastic(folder):
    e = np.linspace(0.0, 1e-3, 20)
    write_csv(folder / "series.csv", ["step", "time", "strain_axial", "strain_lateral",
                                      "stress_axial"],
              [(k, float(k), e[k], -e[k] / 3, 1.1547 * e[k]) for k in range(20)])
    summary(folder, "elastic", youngs_modulus=1.1547, poisson_ratio=0.3333,
            youngs_modulus_theory=1.154701, poisson_ratio_theory=1 / 3)
    return {"stress_strain.png"}


def make_fracture(folder):
    e = np.linspace(0.0, 0.04, 40)
    s = np.where(e < 0.02, 1.15 * e, 0.023 * np.exp(-(e - 0.02) * 100))
    nb = np.where(e < 0.018, 0, (e - 0.018) * 5000).astype(int)
    write_csv(folder / "series.csv", ["step", "time", "strain_axial", "stress_axial",
                                      "broken_bonds"],
              [(k, float(k), e[k], s[k], nb[k]) for k in range(40)])
    summary(folder, "fracture", peak_stress=0.023, strain_at_peak=0.02,
            broken_bonds_before_peak=10, broken_bonds_after_peak=100)
    return {"stress_strain.png"}


def fault_files(folder, n=200):
    t = np.linspace(0.0, 1000.0, n)
    mu = 0.6 - 0.1 * ((t % 200.0) < 10.0)
    cols = ["step", "time", "plate_displacement", "slip", "shear_stress", "normal_stress",
            "friction", "broken_bonds", "kinetic", "elastic"]
    write_csv(folder / "series.csv", cols,
              [(k, t[k], 1e-3 * t[k], 9e-4 * t[k], 0.01 * mu[k], 0.01, mu[k], k // 10, 1e-5, 1e-3)
               for k in range(n)])
    write_csv(folder / "events.csv", ["start_time", "duration", "slip", "stress_drop",
                                      "energy_released", "size"],
              [(200.0 * k, 10.0, 0.1 * k, 1e-3 * k, 1e-4 * k, 0.5 * k ** 1.5) for k in range(1, 5)])
    rows = []
    for k in range(n):
        rows.append((k, t[k], "top", 0.0, 20.0, 0.0, 0.0, 0.01 * mu[k], -0.01))
        rows.append((k, t[k], "bottom", 1e-3 * t[k], 0.0, 1e-3, 0.0, -0.01 * mu[k], 0.01))
    write_csv(folder / "plates.csv", ["step", "time", "plate", "x", "y", "vx", "vy", "fx", "fy"],
              rows)


def make_stick_slip(folder):
    fault_files(folder)
    summary(folder, "stick-slip", events=4, size_exponent=0.67, size_exponent_error=0.1,
            friction_mean=0.59, loading_stiffness=0.01)
    return {"friction.png", "event_sizes.png", "plates.png"}


def make_gouge(folder):
    fault_files(folder)
    y = np.linspace(-5.0, 5.0, 21)
    write_csv(folder / "profile.csv", ["y", "vx", "count"],
              [(yy, 1e-3 * np.tanh(yy), 40) for yy in y])
    summary(folder, "gouge", friction_steady=0.45, friction_intrinsic=0.6,
            friction_bare_fault=0.55, heat_over_work=0.6, localisation_width=2.0,
            layer_thickness=10.0)
    return {"friction.png", "event_sizes.png", "plates.png", "profile.png", "heat_work.png"}


EXPERIMENTS = {"waves": make_waves, "elastic": make_elastic, "fracture": make_fracture,
               "stick-slip": make_stick_slip, "gouge": make_gouge}


def plot_in_process(folder, capsys):
    code = cli.main([str(folder)])
    out, err = capsys.readouterr()
    assert code == 0, err
    files = written(out)
    for f in files:
        check_png(f)
    return {os.path.basename(f) for f in files}


@pytest.mark.parametrize("experiment", sorted(EXPERIMENTS))
def test_experiment_figures(tmp_path, capsys, experiment):
    energy_file(tmp_path)
    figures = EXPERIMENTS[experiment](tmp_path)
    assert plot_in_process(tmp_path, capsys) == {"energy.png"} | figures
    print(f"[ figures ] {experiment}: {', '.join(sorted(figures))}")


def test_event_size_line_has_the_count_slope_of_the_density_exponent(tmp_path, monkeypatch):
    # size_exponent is alpha of the density p(s) ~ s^-alpha: the count of events of at least s
    # falls as s^-(alpha - 1), the slope the fitted line must have on the log-log axes.
    from lsm_plot import experiments
    fault_files(tmp_path)
    summary(tmp_path, "stick-slip", events=4, size_exponent=2.5, size_exponent_error=0.1)
    figures = []
    monkeypatch.setattr(experiments, "save", lambda fig, run, name, written: figures.append(fig))
    experiments.event_sizes(Run(str(tmp_path)), [])
    assert len(figures) == 1
    fitted = [line for line in figures[0].axes[0].get_lines() if line.get_color() == "r"]
    assert len(fitted) == 1
    x, y = fitted[0].get_xdata(), fitted[0].get_ydata()
    slope = np.log(y[1] / y[0]) / np.log(x[1] / x[0])
    assert abs(slope - (1.0 - 2.5)) < 1e-12
    print(f"[ figures ] event sizes: the fitted line's slope {slope:.6f} for alpha 2.5")


def test_plate_names_that_look_like_numbers_are_names(tmp_path, capsys):
    energy_file(tmp_path)
    figures = make_stick_slip(tmp_path)
    text = (tmp_path / "plates.csv").read_text().replace(",top,", ",1,")
    (tmp_path / "plates.csv").write_text(text)
    assert plot_in_process(tmp_path, capsys) == {"energy.png"} | figures
    assert list(Run(str(tmp_path)).table("plates.csv")["plate"][:2]) == ["1", "bottom"]


@pytest.mark.parametrize("experiment", sorted(EXPERIMENTS))
def test_experiment_known_from_its_files_without_summary(tmp_path, experiment):
    # a run still going has no summary.json yet: the files present say which experiment it is
    EXPERIMENTS[experiment](tmp_path)
    os.remove(tmp_path / "summary.json")
    assert Run(str(tmp_path)).experiment == experiment


def test_unknown_experiment_type_goes_by_the_files(tmp_path, capsys):
    make_elastic(tmp_path)
    summary(tmp_path, "an-experiment-of-the-future")
    assert plot_in_process(tmp_path, capsys) == {"stress_strain.png"}


def test_missing_column_names_the_file(tmp_path, capsys):
    write_csv(tmp_path / "series.csv", ["step", "time", "strain_axial"], [(0, 0.0, 0.0)])
    summary(tmp_path, "elastic")
    assert cli.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "series.csv has no column 'strain_lateral'" in err[0], err


def test_choose_snapshots():
    assert choose("first,last", 7) == [0, 6]
    assert choose("all", 3) == [0, 1, 2]
    assert choose("-1,0,-7,last", 7) == [0, 6]
    assert choose("first", 1) == [0]
    with pytest.raises(PlotError):
        choose("7", 7)


def test_dem_compare_side_by_side_figure(tmp_path):
    """`lsm run --plot` on a small dem-compare: the top folder's dem_compare.png (both models'
    curves in their colours, both cracked blocks) and each model's fractured block coloured by
    broken bonds in its own folder."""
    out = tmp_path / "cmp"
    r = lsm("run", os.path.join(SOURCE, "examples", "dem-compare.toml"), "--out", out, "--plot",
            "--set", "packing.region=[0.0,0.0,16.0,20.0]")
    assert r.returncode == 0, r.stderr
    files = written(r.stdout)
    top = out / "figures" / "dem_compare.png"
    assert str(top) in files
    w, h = check_png(top)
    with Image.open(top) as im:
        rgb = np.asarray(im.convert("RGB")).reshape(-1, 3).astype(int)
    # matplotlib's C0 and C3: the lattice solid model's and the DEM's lines are both drawn
    for name, colour in (("lsm", (31, 119, 180)), ("dem", (214, 39, 40))):
        n = int(np.sum(np.all(np.abs(rgb - colour) <= 8, axis=1)))
        assert n > 200, (name, n)
    cracks = []
    for model in ("lsm", "dem"):
        pictures = sorted(f for f in files if f.startswith(str(out / model / "fracture" / "figures"))
                          and f.endswith("_broken_bonds.png"))
        assert len(pictures) == 2, (model, pictures)  # the first and the last state
        check_png(pictures[-1])
        cracks.append(os.path.basename(pictures[-1]))
    summary = json.load(open(out / "summary.json"))
    print(f"[ figures ] dem-compare figure {w}x{h}, crack pictures {', '.join(cracks)}; "
          f"gouge friction lsm {summary['lsm']['gouge_friction']:.3f} "
          f"dem {summary['dem']['gouge_friction']:.3f}")
