"""MPI equivalence of a whole run (issue 9): `mpirun -np N lsm run` must write the serial run's files
byte for byte (energy.csv, plates.csv, contacts.csv, the checkpoint with every particle's state),
and summary.json's figures must be the serial ones (all but the wall-clock ones and the rank count).
With --resume-ranks M, the N-rank run stops at a checkpoint halfway and M ranks resume it; the
files must be those of the same run and resume done serially.

usage: run_equivalence.py LSM MPIEXEC NP SCENARIO WORKDIR [--set KEY=VALUE ...] [--unbroken]
                         [--frictional] [--friction-plans shared|replicated|switch] [--resumed-friction-plans ...] [--chained] [--whole-step] [--max-syncs N]
                         [--resume-ranks M | --expect-refusal WORD [--out DIR] | --dem-compare]
--set changes the scenario for every run (e.g. an example's steps); --unbroken allows a scenario
that breaks no bond (an elastic one); --frictional requires friction to have done something (heat,
contacts held and slipping, friction solves); --chained requires the ranks to have chained steps
(Simulation::step's next_follows: the split's report counts its chained passes); --whole-step
requires the run to have been left unsplit (fewer sum blocks than ranks, LSM_MPI_SPLIT unset: each
rank ran the whole step, and the report says so). --max-syncs N: the split's report must count at
most N full-state syncs (energy samples, and series steps that read no particle, sum the ranks'
partials instead of gathering the state). --dem-compare:
the experiment's six run folders and its table (summary.json) must be the serial ones; its runs
write no checkpoint.
With --out, the refused run writes there (an unwritable folder: rank 0 alone fails, after the run
is distributed, and every rank must still stop, not wait for it in a collective).
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

# Wall-clock figures and the peak memory (at any depth of summary.json: dem-compare's rows hold its runs' costs; the
# friction path's parts, friction_seconds), and packing.seconds (the time to make a random packing).
TIMING = {"wall_seconds", "particle_steps_per_second", "fracture_wall_seconds", "wall_seconds_per_unit_time",
          "gouge_wall_seconds_per_unit_time", "friction_seconds", "contact_builds",
          "particle_sorts", "peak_memory_bytes"}
# The checkpoint's tail: ... the wall-clock phase times (4 doubles) and the specimen's making time
# (a packing's or an import's), 12 scalars of 8 bytes, 3 one-byte flags, the largest speed, the
# checksum. The clocks (and so the checksum) differ between any two runs; every other byte must match.
CHECKPOINT_CLOCKS = (8 + 8 + 3 + 96 + 40, 8 + 8 + 3 + 96)  # bytes from the end: [start, stop)


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"FAILED ({r.returncode}): {' '.join(map(str, cmd))}\n{r.stdout}\n{r.stderr}")
    return r


def without_timing(t):
    if not isinstance(t, dict):
        return t
    out = {k: without_timing(v) for k, v in t.items() if k not in TIMING}
    if isinstance(out.get("packing"), dict):
        out["packing"].pop("seconds", None)
    out.get("provenance", {}).pop("ranks", None)
    return out


def summary_figures(path):
    return without_timing(json.loads(path.read_text()))


def compare(serial, parallel, label, checkpoint=True):
    files = sorted(p.relative_to(serial) for p in serial.rglob("*") if p.is_file())
    assert files, f"no files in {serial}"
    assert not checkpoint or Path("checkpoint.lsmc") in files, "the scenario must write a checkpoint (the particle states)"
    bad = []
    for f in files:
        a, b = serial / f, parallel / f
        if not b.is_file():
            bad.append(f"{f}: missing")
        elif f.name == "summary.json":
            if summary_figures(a) != summary_figures(b):
                bad.append(f"{f}: figures differ")
        elif f.name == "checkpoint.lsmc":
            x, y = a.read_bytes(), b.read_bytes()
            n, (lo, hi) = len(x), CHECKPOINT_CLOCKS
            if len(y) != n or x[: n - lo] != y[: n - lo] or x[n - hi : n - 8] != y[n - hi : n - 8]:
                bad.append(f"{f}: state differs")
        elif a.read_bytes() != b.read_bytes():
            bad.append(f"{f}: bytes differ")
    extra = sorted(p.relative_to(parallel) for p in parallel.rglob("*") if p.is_file())
    bad += [f"{f}: not in the serial run" for f in extra if f not in files]
    if bad:
        sys.exit(f"{label}: differs from the serial run:\n  " + "\n  ".join(bad))
    size = sum((serial / f).stat().st_size for f in files)
    print(f"[ figures ] {label}: {len(files)} files ({size} bytes) identical to the serial run's")


def check_friction(a, s):
    """With --frictional: the run's contacts held and slipped, and friction turned work into heat."""
    if not a.frictional:
        return
    assert s["friction_solves"] > 0 and s["heat"] > 0, {k: s.get(k) for k in ("friction_solves", "heat")}
    with open(Path(a.work) / "serial" / "contacts.csv") as f:
        rows = [l.strip().split(",") for l in f][1:]
    assert sum(int(r[3]) for r in rows) > 0 and sum(int(r[4]) for r in rows) > 0, "no contact held and slipped"


def local_builds(a, stderr):
    """With --local-builds: the report line counts contact builds kept from the positions each rank
    holds (its own, its ghosts', its contacts' particles', the wall candidates'), and builds after a
    gather of every position; some of the first must have kept the contacts."""
    m = re.search(r"(\d+) of (\d+) contact builds tried from the positions the rank holds kept the contacts, "
                  r"(\d+) gathers of the pairs' positions", stderr)
    if not a.local_builds:
        return
    assert m, stderr
    kept, tried, gathered = int(m.group(1)), int(m.group(2)), int(m.group(3))
    assert kept > 0, m.group(0)
    print(f"[ figures ] shared contact builds: {kept} of {tried} tried from the positions each rank holds "
          f"kept the contacts; {gathered} gathers of the pairs' positions")


def friction_plans(a, stderr, want=None):
    """With --friction-plans: the ranks' friction plans (FrictionShare::plan) must be all shared
    (every contact solved by one rank, messages between the sweeps' phases), all replicated (each
    rank solves every contact: friction.mpi_replicate_at_most) or both in one run (switch)."""
    want = want or a.friction_plans
    if not want:
        return
    m = re.search(r"(\d+) plans \((\d+) replicated", stderr)
    assert m, stderr
    plans, replicated = int(m.group(1)), int(m.group(2))
    ok = {"shared": plans > 0 and replicated == 0, "replicated": plans > 0 and replicated == plans,
          "switch": 0 < replicated < plans}[want]
    assert ok, f"expected {want} plans: {m.group(0)}"
    print(f"[ figures ] friction plans on rank 0: {plans}, {replicated} of them replicated")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("lsm")
    ap.add_argument("mpiexec")
    ap.add_argument("np", type=int)
    ap.add_argument("scenario")
    ap.add_argument("work")
    ap.add_argument("--resume-ranks", type=int, default=0)
    ap.add_argument("--expect-refusal", default="", help="the run must stop at once naming this feature")
    ap.add_argument("--out", default="", help="the refused run's output folder (default WORKDIR/refused)")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE for every run")
    ap.add_argument("--unbroken", action="store_true", help="the scenario need not break bonds")
    ap.add_argument("--frictional", action="store_true", help="friction must make heat")
    ap.add_argument("--friction-plans", choices=["shared", "replicated", "switch"], default="",
                    help="the friction solve's plans must be shared, replicated, or both in the run")
    ap.add_argument("--resumed-friction-plans", choices=["shared", "replicated", "switch"], default="",
                    help="so must the resumed run's (on more than one rank)")
    ap.add_argument("--whole-step", action="store_true",
                    help="the model has fewer sum blocks than ranks and is left unsplit: each rank runs the whole step")
    ap.add_argument("--local-builds", action="store_true",
                    help="some shared contact builds must keep the contacts from the positions each rank holds")
    ap.add_argument("--chained", action="store_true",
                    help="the ranks must chain steps (Simulation::step's next_follows; the split's report line)")
    ap.add_argument("--max-syncs", type=int, default=-1,
                    help="at most this many full-state syncs (the split's report line)")
    ap.add_argument("--dem-compare", action="store_true",
                    help="the scenario is a dem-compare one: six run folders (lsm/ and dem/) and the table")
    a = ap.parse_args()
    work = Path(a.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    mpirun = [a.mpiexec, "--oversubscribe", "-np"]
    env_threads = ["--threads", "1"]
    sets = [x for kv in a.set for x in ("--set", kv)]  # for `lsm run` only
    if a.expect_refusal:
        out = Path(a.out) if a.out else work / "refused"
        tmp = work / "tmp"  # the ranks' scratch folders go under TMPDIR: none may be left
        tmp.mkdir()
        try:
            r = subprocess.run(mpirun + [str(a.np), a.lsm, "run", a.scenario, "-o", out],
                               capture_output=True, text=True, timeout=120, env=dict(os.environ, TMPDIR=str(tmp)))
        except subprocess.TimeoutExpired:
            sys.exit("the ranks did not stop within 120 s of the error (one waits for another)")
        lines = [l for l in r.stderr.splitlines() if l.startswith("lsm: error:")]
        assert r.returncode != 0, "the run must fail"
        assert len(lines) == 1 and a.expect_refusal in lines[0], r.stderr
        assert not (out / "energy.csv").exists(), "no output before the refusal"
        left = [p for p in tmp.rglob("lsm-scratch-*")]
        assert not left, f"scratch folders left by the stopped ranks: {left}"
        print(f"[ figures ] {a.np} ranks refuse: {lines[0]}")
        return
    if a.dem_compare:
        run([a.lsm, "run", a.scenario, "-o", work / "serial"] + sets + env_threads)
        out = work / f"np{a.np}"
        run(mpirun + [str(a.np), a.lsm, "run", a.scenario, "-o", out] + sets + env_threads)
        runs = [f"{m}/{e}" for m in ("lsm", "dem") for e in ("elastic", "fracture", "gouge")]
        for r in runs:
            s = json.loads((out / r / "summary.json").read_text())
            assert s["provenance"]["ranks"] == a.np, (r, s["provenance"])
        t = json.loads((out / "summary.json").read_text())
        assert t["lsm"]["broken_bonds"] > 0 and t["dem"]["broken_bonds"] > 0, "both fracture runs must break bonds"
        compare(work / "serial", out, f"dem-compare on {a.np} ranks ({len(runs)} runs, calibrated in "
                f"{t['calibration']['runs']} + {t['calibration']['strength_runs']} probe runs)", checkpoint=False)
        return
    if not a.resume_ranks:
        run([a.lsm, "run", a.scenario, "-o", work / "serial"] + sets + env_threads)
        out = work / f"np{a.np}"
        r = run(mpirun + [str(a.np), a.lsm, "run", a.scenario, "-o", out] + sets + env_threads)
        s = json.loads((out / "summary.json").read_text())
        for f in out.rglob("summary.json"):  # side runs (the gouge's bare fault) on the ranks too
            ranks = json.loads(f.read_text())["provenance"]["ranks"]
            assert ranks == a.np, f"{f.relative_to(out)} ran on {ranks} rank(s)"
        if a.whole_step:  # not split: the report says every rank ran the whole step
            whole = re.search(r"lsm: mpi: (\d+) ranks, but the model's \d+ particles make (\d+) sum block\(s\)"
                              r".*every rank ran the whole step", r.stderr)
            assert whole and int(whole.group(1)) == a.np and int(whole.group(2)) < a.np, r.stderr
            assert "passes," not in r.stderr, "the step was split: " + r.stderr
            chained = whole
        else:
            chained = re.search(r"(\d+) passes, (\d+) chained", r.stderr)
            assert chained, r.stderr
        assert not a.chained or int(chained.group(2)) > 0, f"no step was chained: {chained.group(0)}"
        if a.max_syncs >= 0:
            syncs = re.search(r"(\d+) full-state syncs", r.stderr)
            assert syncs and int(syncs.group(1)) <= a.max_syncs, (syncs and syncs.group(0)) or r.stderr
            print(f"[ figures ] {syncs.group(0)} on rank 0 (at most {a.max_syncs})")
        assert a.unbroken or s["broken_bonds"] > 0, "the scenario must break bonds"
        check_friction(a, s)
        local_builds(a, r.stderr)
        friction_plans(a, r.stderr)
        compare(work / "serial", out, f"{a.np} ranks, {s['steps']} steps ({chained.group(0)}), {s['broken_bonds']} bonds broken"
                + (f", {s['friction_solves']} friction solves, heat {s['heat']:.4g}" if a.frictional else ""))
        return
    # Checkpoint on N ranks at the halfway step (the run's last), resume on M ranks for the rest.
    with open(a.scenario) as f:
        steps = next(int(l.split("=")[1]) for l in f if l.strip().startswith("steps"))
    steps = next((int(kv.split("=")[1]) for kv in a.set if kv.startswith("time.steps=")), steps)
    half = [f"--set", f"time.steps={steps // 2}", "--set", f"output.checkpoint_interval={steps // 2}"]
    rest = ["--steps", str(steps - steps // 2)]
    run([a.lsm, "run", a.scenario, "-o", work / "serial"] + sets + half + env_threads)
    run([a.lsm, "resume", work / "serial"] + rest + env_threads)
    out = work / f"np{a.np}_then_np{a.resume_ranks}"
    r = run(mpirun + [str(a.np), a.lsm, "run", a.scenario, "-o", out] + sets + half + env_threads)
    local_builds(a, r.stderr)
    friction_plans(a, r.stderr)
    r = run(mpirun + [str(a.resume_ranks), a.lsm, "resume", out] + rest + env_threads)
    if a.resumed_friction_plans:
        friction_plans(a, r.stderr, a.resumed_friction_plans)
    check_friction(a, json.loads((out / "summary.json").read_text()))
    compare(work / "serial", out, f"checkpoint of {a.np} ranks resumed on {a.resume_ranks}")


if __name__ == "__main__":
    main()
