"""The run's own figures: the energy budget of MODEL.md section 4 and the contact states."""
import numpy as np

from .figures import new_figure, save

ACCOUNTS = (("kinetic", "K kinetic"), ("elastic", "U elastic"), ("viscous", "D viscous loss"),
            ("fracture", "B fracture"), ("heat", "Q frictional heat"))


def energy_budget(run, written):
    """Stacked accounts K + U + D + B + Q against W + E0 (they match when the budget closes), and
    the relative balance errors on a log axis."""
    e = run.table("energy.csv")
    if e is None or e.rows == 0:
        return
    e.require("time", "work", "balance_error", *(c for c, _ in ACCOUNTS))
    t = e["time"]
    fig, ax = new_figure(2, 1, size=(9.0, 6.0), sharex=True, height_ratios=[2, 1])
    top, low = ax[0, 0], ax[1, 0]
    parts = [e[c] for c, _ in ACCOUNTS]
    top.stackplot(t, *parts, labels=[label for _, label in ACCOUNTS], alpha=0.85)
    # E0 = K + U + D + B + Q - W at the first sample (plain energies; the step correction is small).
    e0 = sum(p[0] for p in parts) - e["work"][0]
    top.plot(t, e["work"] + e0, "k--", lw=1.4, label="W + E0 (work done + initial energy)")
    top.set_ylabel(f"energy ({run.energy_unit})")
    top.set_title("Energy budget")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    floor = 1e-17  # log axis: an exact zero is drawn at the floor
    low.semilogy(t, np.maximum(np.abs(e["balance_error"]), floor), label="step-corrected")
    if e.has("balance_error_raw"):
        low.semilogy(t, np.maximum(np.abs(e["balance_error_raw"]), floor), alpha=0.7,
                     label="plain K + U")
    low.set_ylabel("|balance error|")
    low.set_xlabel(run.time_label)
    low.legend(loc="lower right", fontsize=8)
    low.grid(True, which="major", alpha=0.3)
    save(fig, run, "energy", written)


STATES = ("stick", "slip", "start", "stop", "bounce")


def contact_states(run, written):
    """How many contact-kicks ended in each friction state per interval, and the solver's effort."""
    c = run.table("contacts.csv")
    if c is None or c.rows == 0:
        return
    c.require("time", "contacts", *STATES)
    if not any(np.any(c[k] != 0) for k in ("contacts",) + STATES):
        return  # no frictional contact in the whole run: nothing to show
    t = c["time"]
    fig, ax = new_figure(2, 1, size=(9.0, 5.5), sharex=True, height_ratios=[2, 1])
    top, low = ax[0, 0], ax[1, 0]
    top.stackplot(t, *(c[s] for s in STATES), labels=STATES, alpha=0.85)
    top.plot(t, c["contacts"], "k-", lw=1, label="contacts (at the sample)")
    top.set_ylabel("contact-kicks per interval")
    top.set_title("Contact states")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    if c.has("sweeps_mean"):
        low.plot(t, c["sweeps_mean"], label="mean sweeps per solve")
    if c.has("unconverged") and np.any(c["unconverged"] > 0):
        bad = c["unconverged"] > 0
        low.plot(t[bad], c["unconverged"][bad], "r.", label="unconverged solves")
    low.set_xlabel(run.time_label)
    low.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    save(fig, run, "contacts", written)
