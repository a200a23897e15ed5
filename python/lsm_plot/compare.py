"""dem-compare (issue 7): the lattice solid model and the calibrated DEM side by side in one figure
at the top of the run folder: both stress-strain curves on one axis, both fractured blocks
coloured by broken bonds, both gouges' friction against the time since the shearing began. Each
panel is drawn from the sub-runs' files (OUT/lsm/*, OUT/dem/*)."""
import os

import numpy as np

from .figures import new_figure, save
from .particles import Frame, discs_of, norm_for
from .run_files import Run
from .vtu import snapshot_files

MODELS = (("lsm", "lattice solid model", "C0"), ("dem", "DEM (Cundall-Strack)", "C3"))
SUB_RUNS = ("elastic", "fracture", "gouge")


def sub_runs(run):
    """The sub-run folders present, in the order the experiment makes them."""
    return [os.path.join(run.folder, m, e) for m, _, _ in MODELS for e in SUB_RUNS
            if os.path.isdir(os.path.join(run.folder, m, e))]


def _sub(run, model, experiment):
    folder = os.path.join(run.folder, model, experiment)
    return Run(folder) if os.path.isdir(folder) else None


def _row(run, model):
    row = run.summary.get(model)
    return row if isinstance(row, dict) else {}


def _stress_strain(run, a):
    for model, label, colour in MODELS:
        fr = _sub(run, model, "fracture")
        s = fr.table("series.csv") if fr else None
        if s is None or s.rows == 0:
            continue
        s.require("strain_axial", "stress_axial")
        n = _row(run, model).get("particles")
        a.plot(s["strain_axial"], s["stress_axial"], "-", color=colour, lw=1.2,
               label=f"{label} ({n} particles)" if n else label)
        peak, at = fr.figure("peak_stress"), fr.figure("strain_at_peak")
        if peak is not None and at is not None:
            a.plot([at], [peak], "*", color=colour, ms=11)
    a.set_xlabel("axial strain")
    a.set_ylabel("axial stress (compression positive)")
    a.set_title("Uniaxial compression: stress-strain (peaks starred)")
    a.legend(loc="lower right", fontsize=8)


def _gouge_friction(run, a):
    for model, label, colour in MODELS:
        go = _sub(run, model, "gouge")
        s = go.table("series.csv") if go else None
        if s is None or s.rows == 0 or not s.has("time", "friction", "plate_displacement"):
            continue
        t, mu, d = s["time"], s["friction"], s["plate_displacement"]
        moving = np.nonzero(np.diff(d) != 0)[0]
        first = int(moving[0]) if moving.size else 0
        a.plot(t[first:] - t[first], mu[first:], "-", color=colour, lw=0.7, alpha=0.8, label=label)
        steady = go.figure("friction_steady")
        if steady is not None:
            a.axhline(steady, color=colour, ls="--", lw=1.2, label=f"{label}: steady {steady:.3g}")
    a.set_xlabel("time since the shearing began (sqrt(m/k))")
    a.set_ylabel("friction (shear / normal stress)")
    a.set_title("Gouge: friction of the sheared layer")
    a.legend(loc="upper right", fontsize=8)


def _crack(run, model, label, a, norm_frames):
    fr = _sub(run, model, "fracture")
    files = snapshot_files(fr.folder) if fr else []
    if not files:
        a.set_axis_off()
        a.set_title(f"{label}: no snapshot")
        return None
    frame = Frame(files[-1], ("broken_bonds",))
    norm_frames.append(frame)
    row = _row(run, model)
    angle, share = row.get("crack_band_angle"), row.get("crack_band_fraction")
    note = (f"\nband {angle:.0f}° from the load axis holds {100 * share:.0f}% of the broken bonds"
            if isinstance(angle, (int, float)) and isinstance(share, (int, float)) else "")
    a.set_title(f"{label}: fractured block, {int(np.sum(frame.values['broken_bonds']) // 2)} "
                f"broken bonds{note}", fontsize=9)
    lo = np.min(frame.xy - frame.radius[:, None], axis=0)
    hi = np.max(frame.xy + frame.radius[:, None], axis=0)
    a.set_xlim(lo[0], hi[0])
    a.set_ylim(lo[1], hi[1])
    a.set_aspect("equal")
    a.set_xlabel("x (r0)")
    return frame


def side_by_side(run, written):
    """The one figure of a dem-compare folder: dem_compare.png (none before a sub-run exists)."""
    if not sub_runs(run):
        return
    fig, ax = new_figure(2, 2, size=(12.0, 10.0))
    _stress_strain(run, ax[0, 0])
    _gouge_friction(run, ax[0, 1])
    frames = []
    drawn = [(a, _crack(run, model, label, a, frames)) for (model, label, _), a in zip(MODELS, ax[1])]
    if frames:
        cmap, norm = norm_for("broken_bonds", frames)  # one colour scale for both blocks
        for a, frame in drawn:
            if frame is not None:
                discs = discs_of(frame, "broken_bonds", cmap, norm, a)
        bar = fig.colorbar(discs, ax=list(ax[1]), shrink=0.8)
        bar.set_label("broken bonds of the particle")
        bar.set_ticks(np.arange(0, norm.boundaries[-1]))
    ax[1, 0].set_ylabel("y (r0)")
    save(fig, run, "dem_compare", written)
