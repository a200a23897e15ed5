"""Each experiment's own figures (shared/EXPERIMENTS.md), from series.csv, seismograms.csv,
events.csv, profile.csv, plates.csv and grains.csv, with the measured figures of summary.json marked."""
import numpy as np

from . import compare
from .figures import new_figure, save


def seismograms(run, written):
    """waves: a record section, each receiver's trace offset by its distance from the source, with
    the arrival lines t = d / V of the measured and the theoretical P and S speeds."""
    s = run.table("seismograms.csv")
    if s is None or s.rows == 0:
        return
    t = s["time"]
    receivers = sorted({int(c[1:].split("_")[0]) for c in s.columns
                        if c.startswith("r") and c.endswith(("_vx", "_vy"))})
    if not receivers:
        return
    d = run.summary.get("receiver_distances")
    distances = ([float(x) for x in d] if isinstance(d, list) and len(d) == len(receivers)
                 else None)
    offsets = distances if distances is not None else [float(k) for k in receivers]
    spacing = (np.min(np.diff(sorted(offsets))) if len(offsets) > 1 else 1.0) or 1.0
    fig, ax = new_figure(1, 2, size=(10.0, 5.5))
    for a, comp in zip(ax[0], ("vx", "vy")):
        traces = [s[f"r{k}_{comp}"] for k in receivers]
        peak = max(np.max(np.abs(tr)) for tr in traces) or 1.0
        for off, tr in zip(offsets, traces):
            a.plot(t, off + 0.8 * spacing * tr / peak, "k-", lw=0.7)
        if distances is not None:
            arrival_lines(run, a, np.array(distances))
            a.set_xlim(t[0], t[-1])
            a.legend(loc="lower right", fontsize=8)
        a.set_xlabel(run.time_label)
        a.set_ylabel("distance from the source (r0)" if distances is not None else "receiver")
        a.set_title(f"Seismograms: {comp}")
    save(fig, run, "seismograms", written)


def arrival_lines(run, a, d):
    """The picked arrivals (summary.json's p_arrivals, s_arrivals) and the lines t = t0 + d / V of
    the measured and theoretical speeds, t0 the mean intercept of the picks at the measured speed
    (the pulse's start, 0 without picks)."""
    dd = np.array([0.0, float(np.max(d))])
    for wave, colour in (("p", "b"), ("s", "r")):
        picks = run.summary.get(f"{wave}_arrivals")
        picks = (np.array(picks, dtype=float) if isinstance(picks, list) and len(picks) == len(d)
                 else None)
        v = run.figure(f"{wave}_wave_speed")
        t0 = float(np.nanmean(picks - d / v)) if picks is not None and v else 0.0
        if picks is not None:
            a.plot(picks, d, colour + "o", ms=5, mfc="none", label=f"{wave.upper()} arrivals")
        for key, style, label in ((f"{wave}_wave_speed", "-", "measured"),
                                  (f"{wave}_wave_speed_theory", ":", "theory")):
            speed = run.figure(key)
            if speed:
                a.plot(t0 + dd / speed, dd, colour + style, lw=1, alpha=0.7,
                       label=f"{wave.upper()} {label} {speed:.4g}")


def elastic(run, written):
    """elastic: stress against axial strain (slope E) and lateral against axial strain (slope
    -nu), with the measured and theoretical lines of summary.json."""
    s = run.table("series.csv")
    if s is None or s.rows == 0:
        return
    s.require("strain_axial", "strain_lateral", "stress_axial")
    ea, el, sa = s["strain_axial"], s["strain_lateral"], s["stress_axial"]
    fig, ax = new_figure(1, 2, size=(10.0, 4.5))
    a, b = ax[0]
    a.plot(ea, sa, "k.", ms=3, label="series")
    b.plot(ea, el, "k.", ms=3, label="series")
    x = np.array([0.0, np.max(ea)])
    sign = -1.0 if np.sum(ea * el) < 0 else 1.0  # lateral strain has the opposite sign in a test
    steady = ea >= 0.5 * np.max(ea)  # the lines go through the upper half of the loading, where
    # the slopes are measured (the start has the plates' transient)

    def line(axes, y, slope, style, label):
        c = float(np.mean(y[steady] - slope * ea[steady])) if np.any(steady) else 0.0
        axes.plot(x, c + slope * x, style, label=label)

    for key, style, label in (("youngs_modulus", "b-", "measured"),
                              ("youngs_modulus_theory", "r:", "theory")):
        v = run.figure(key)
        if v:
            line(a, sa, v, style, f"E {label} {v:.5g}")
    for key, style, label in (("poisson_ratio", "b-", "measured"),
                              ("poisson_ratio_theory", "r:", "theory")):
        v = run.figure(key)
        if v:
            line(b, el, sign * v, style, f"nu {label} {v:.4g}")
    a.set_xlabel("axial strain (compression positive)")
    a.set_ylabel("axial stress")
    a.set_title("Stress-strain")
    b.set_xlabel("axial strain")
    b.set_ylabel("lateral strain")
    b.set_title("Lateral against axial strain")
    a.legend(fontsize=8)
    b.legend(fontsize=8)
    save(fig, run, "stress_strain", written)


def fracture(run, written):
    """fracture: stress-strain curve with the peak marked, and the broken bonds against strain and
    time."""
    s = run.table("series.csv")
    if s is None or s.rows == 0:
        return
    s.require("strain_axial", "stress_axial", "broken_bonds")
    ea, sa, nb = s["strain_axial"], s["stress_axial"], s["broken_bonds"]
    fig, ax = new_figure(1, 2, size=(10.0, 4.5))
    a, b = ax[0]
    a.plot(ea, sa, "k-", lw=1.2, label="stress")
    peak, at = run.figure("peak_stress"), run.figure("strain_at_peak")
    if peak is None or at is None:
        k = int(np.argmax(sa))
        peak, at = float(sa[k]), float(ea[k])
    a.plot([at], [peak], "r*", ms=12, label=f"peak {peak:.4g} at strain {at:.4g}")
    a.set_xlabel("axial strain")
    a.set_ylabel("axial stress")
    a.set_title("Stress-strain")
    a.legend(loc="lower right", fontsize=8)
    bonds = a.twinx()
    bonds.plot(ea, nb, "C1-", lw=1)
    bonds.set_ylabel("broken bonds", color="C1")
    if s.has("time"):
        b.plot(s["time"], nb, "C1-")
        b.set_xlabel(run.time_label)
    else:
        b.plot(ea, nb, "C1-")
        b.set_xlabel("axial strain")
    b.set_ylabel("broken bonds")
    before, after = run.figure("broken_bonds_before_peak"), run.figure("broken_bonds_after_peak")
    note = (f"\n{before:.0f} before the peak, {after:.0f} after"
            if before is not None and after is not None else "")
    b.set_title("Broken bonds" + note, fontsize=10)
    save(fig, run, "stress_strain", written)


def _events(run):
    ev = run.table("events.csv")
    if ev is None or ev.rows == 0:
        return None
    return ev.require("start_time", "duration", "size")


def friction(run, written):
    """stick-slip and gouge: friction (shear over normal stress on the fault) against time with the
    events marked, the stresses, and slip with the plate's displacement."""
    s = run.table("series.csv")
    if s is None or s.rows == 0:
        return
    s.require("time", "friction")
    t = s["time"]
    ev = _events(run)
    panels = 1 + s.has("shear_stress", "normal_stress") + (s.has("slip") or
                                                           s.has("plate_displacement"))
    fig, ax = new_figure(panels, 1, size=(9.0, 2.6 * panels + 0.8), sharex=True)
    axes = list(ax[:, 0])
    a = axes[0]
    a.plot(t, s["friction"], "k-", lw=0.8, label="shear / normal stress")
    for key, style in (("friction_mean", "b--"), ("friction_steady", "b--"),
                       ("friction_intrinsic", "g:"), ("friction_bare_fault", "m-.")):
        v = run.figure(key)
        if v is not None:
            a.axhline(v, ls=style[1:], color=style[0], lw=1, label=f"{key} {v:.3g}")
    windows = run.summary.get("friction_windows")
    if isinstance(windows, list) and len(windows) == 4 and s.has("plate_displacement"):
        # gouge: the shearing (from the sample before the plate moves) in four windows, each its
        # mean shear over mean normal stress; steady when the last two agree (summary.json steady).
        d = s["plate_displacement"]
        first = next((k for k in range(1, len(d)) if d[k] != d[k - 1]), len(d)) - 1
        n = len(d) - first
        steady = run.summary.get("steady")
        for q, w in enumerate(windows):
            a0, a1 = first + n * q // 4, min(first + n * (q + 1) // 4, len(d) - 1)
            if isinstance(w, (int, float)) and a1 > a0:
                a.plot([t[a0], t[a1]], [w, w], "c-", lw=2.5,
                       label=(f"window means (steady: {str(steady).lower()})" if q == 0 else None))
    mu = np.asarray(s["friction"], dtype=float)
    if mu.size > 10:  # a sample's ratio spikes when the blocks part: keep the bulk in view
        lo, hi = np.percentile(mu, [1, 99])
        span = hi - lo if hi > lo else 1.0
        a.set_ylim(min(0.0, lo - 0.1 * span), hi + 0.2 * span)
    if ev is not None:
        for k, (t0, dur) in enumerate(zip(ev["start_time"], ev["duration"])):
            for p in axes:
                p.axvspan(t0, t0 + max(dur, 0.0), color="r", alpha=0.25, lw=0,
                          label="events" if (k == 0 and p is a) else None)
    a.set_ylabel("friction")
    n = len(ev["size"]) if ev is not None else 0
    a.set_title(f"Friction on the fault ({n} events)")
    a.legend(loc="lower right", fontsize=8)
    k = 1
    if s.has("shear_stress", "normal_stress"):
        axes[k].plot(t, s["shear_stress"], label="shear stress")
        axes[k].plot(t, s["normal_stress"], label="normal stress")
        axes[k].set_ylabel("stress")
        axes[k].legend(loc="upper left", fontsize=8)
        k += 1
    if s.has("slip") or s.has("plate_displacement"):
        if s.has("plate_displacement"):
            axes[k].plot(t, s["plate_displacement"], label="plate displacement")
        if s.has("slip"):
            axes[k].plot(t, s["slip"], label="slip on the fault")
        axes[k].set_ylabel("displacement (r0)")
        axes[k].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel(run.time_label)
    save(fig, run, "friction", written)


def event_sizes(run, written):
    """stick-slip and gouge: the number of events of at least each size (log-log), and the
    catalogue's slip against stress drop."""
    ev = _events(run)
    if ev is None:
        return
    size = np.sort(ev["size"][ev["size"] > 0])[::-1]
    fig, ax = new_figure(1, 2, size=(10.0, 4.5))
    a, b = ax[0]
    if size.size:
        count = np.arange(1, size.size + 1)
        a.loglog(size, count, "ko", ms=4, label="events")
        bexp = run.figure("size_exponent")
        if bexp is not None and size.size > 1:
            # summary.json's size_exponent is alpha of the size density p(s) ~ s^-alpha, so the
            # count of events of at least s falls as s^-(alpha - 1): drawn through the middle event.
            mid = size.size // 2
            xs = np.array([size[-1], size[0]])
            err = run.figure("size_exponent_error")
            label = (f"density ~ s^-α, α = {bexp:.3g}" + (f" ± {err:.2g}" if err is not None else "")
                     + "; count ~ s^-(α-1)")
            a.loglog(xs, count[mid] * (xs / size[mid]) ** (1.0 - bexp), "r-", label=label)
        a.legend(fontsize=8)
    a.set_xlabel("event size")
    a.set_ylabel("number of events of at least this size")
    a.set_title("Event-size distribution")
    if ev.has("slip", "stress_drop"):
        b.plot(ev["slip"], ev["stress_drop"], "ko", ms=4)
        b.set_xlabel("slip (r0)")
        b.set_ylabel("stress drop")
        b.set_title("Events: stress drop against slip")
    else:
        b.set_axis_off()
    save(fig, run, "event_sizes", written)


def velocity_profile(run, written):
    """gouge: the time-averaged velocity across the layer; the shear localises where it is steep."""
    p = run.table("profile.csv")
    if p is None or p.rows == 0:
        return
    p.require("y", "vx")
    fig, ax = new_figure(1, 1, size=(5.5, 5.5))
    a = ax[0, 0]
    a.plot(p["vx"], p["y"], "ko-", ms=3)
    width, thick = run.figure("localisation_width"), run.figure("layer_thickness")
    note = []
    if width is not None:
        note.append(f"localisation width {width:.3g}")
    if thick is not None:
        note.append(f"layer thickness {thick:.3g}")
    a.set_xlabel("vx (time-averaged)")
    a.set_ylabel("y (r0)")
    a.set_title("Velocity profile across the layer" + ("\n" + ", ".join(note) if note else ""),
                fontsize=10)
    save(fig, run, "profile", written)


def heat_and_work(run, written):
    """gouge: frictional heat against the work done (the heat-flow paradox: how much of the work
    becomes heat on the fault)."""
    e = run.table("energy.csv")
    if e is None or e.rows == 0:
        return
    e.require("work", "heat")
    fig, ax = new_figure(1, 1, size=(5.5, 5.0))
    a = ax[0, 0]
    a.plot(e["work"], e["heat"], "k-", label="run")
    top = float(np.max(np.abs(e["work"]))) or 1.0
    a.plot([0, top], [0, top], "r:", label="heat = work")
    r = run.figure("heat_over_work")
    a.set_xlabel(f"work done W ({run.energy_unit})")
    a.set_ylabel(f"frictional heat Q ({run.energy_unit})")
    a.set_title("Heat against work" + (f" (Q/W = {r:.3g})" if r is not None else ""))
    a.legend(fontsize=8)
    save(fig, run, "heat_work", written)


def plates(run, written):
    """Every plate's displacement from its first sample and the force on it, against time."""
    p = run.table("plates.csv")
    if p is None or p.rows == 0:
        return
    p.require("time", "plate", "x", "y", "fx", "fy")
    fig, ax = new_figure(2, 1, size=(8.0, 6.0), sharex=True)
    a, b = ax[0, 0], ax[1, 0]
    names = list(dict.fromkeys(p["plate"].tolist()))
    for k, name in enumerate(names):
        m = p["plate"] == name
        t = p["time"][m]
        for comp, style in (("x", "-"), ("y", "--")):
            a.plot(t, p[comp][m] - p[comp][m][0], style, color=f"C{k}", label=f"{name} {comp}")
        for comp, style in (("fx", "-"), ("fy", "--")):
            b.plot(t, p[comp][m], style, color=f"C{k}", label=f"{name} {comp}")
    a.set_ylabel("displacement (r0)")
    a.set_title("Plates")
    a.legend(fontsize=8, ncol=2)
    b.set_ylabel("force on the plate")
    b.set_xlabel(run.time_label)
    b.legend(fontsize=8, ncol=2)
    save(fig, run, "plates", written)


def grains(run, written):
    """From grains.csv: the grain sizes, the rms and largest rotation and the rms angular velocity
    against time, and the number of grains broken apart (in more than one piece)."""
    g = run.table("grains.csv")
    if g is None or g.rows == 0:
        return
    g.require("time", "grain", "size", "angle", "angular_velocity", "pieces")
    times = np.unique(g["time"])
    first = g["time"] == times[0]
    rms, largest, spin, broken = [], [], [], []
    for t in times:
        m = g["time"] == t
        rms.append(np.sqrt(np.mean(g["angle"][m] ** 2)))
        largest.append(np.max(np.abs(g["angle"][m])))
        spin.append(np.sqrt(np.mean(g["angular_velocity"][m] ** 2)))
        broken.append(np.count_nonzero(g["pieces"][m] > 1))
    fig, ax = new_figure(2, 2, size=(10.0, 7.0))
    a = ax[0, 0]
    sizes = g["size"][first]
    a.hist(sizes, bins=min(40, max(5, len(np.unique(sizes)))), color="C0")
    a.set_xlabel("grain size (particles)")
    a.set_ylabel("grains")
    a.set_title(f"{len(sizes)} grains, mean size {np.mean(sizes):.3g}")
    b = ax[0, 1]
    b.plot(times, rms, label="rms")
    b.plot(times, largest, "--", label="largest |angle|")
    b.set_ylabel("rotation (rad)")
    b.set_xlabel(run.time_label)
    b.legend(fontsize=8)
    c = ax[1, 0]
    c.plot(times, spin, color="C2")
    c.set_ylabel("rms angular velocity")
    c.set_xlabel(run.time_label)
    d = ax[1, 1]
    d.plot(times, broken, color="C3")
    d.set_ylabel("grains broken apart")
    d.set_xlabel(run.time_label)
    save(fig, run, "grains", written)


# The figures of each experiment type, in the order they are drawn.
BY_EXPERIMENT = {
    "none": (),
    "waves": (seismograms,),
    "elastic": (elastic,),
    "fracture": (fracture,),
    "stick-slip": (friction, event_sizes),
    "gouge": (friction, event_sizes, velocity_profile, heat_and_work),
    "dem-compare": (compare.side_by_side,),
}


def experiment_figures(run, written):
    kind = run.experiment
    if kind not in BY_EXPERIMENT:  # a type this script does not know: go by the files present
        kind = run.experiment_from_files()
    for draw in BY_EXPERIMENT[kind]:
        draw(run, written)
    plates(run, written)
    grains(run, written)
