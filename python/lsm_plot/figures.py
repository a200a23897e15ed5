"""Where figures go and how they are saved: DIR/figures/NAME.png, one Agg figure at a time."""
import os

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or opened
from matplotlib.figure import Figure  # noqa: E402

DPI = 110


def new_figure(rows=1, cols=1, size=(8.0, 4.5), sharex=False, height_ratios=None):
    fig = Figure(figsize=size, layout="constrained")
    kw = {"height_ratios": height_ratios} if height_ratios else {}
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False, gridspec_kw=kw)
    return fig, axes


def figures_dir(run):
    d = os.path.join(run.folder, "figures")
    os.makedirs(d, exist_ok=True)
    return d


def save(fig, run, name, written):
    path = os.path.join(figures_dir(run), name + ".png")
    fig.savefig(path, dpi=DPI)
    written.append(path)
    return path
