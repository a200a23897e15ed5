"""The other commands under mpirun (issue 9), and the scratch folders of ranks that die.

usage: cli_ranks.py LSM MPIEXEC WORKDIR calibrate NP SCENARIO [LSM ARGS ...]
       cli_ranks.py LSM MPIEXEC WORKDIR plot NP SCENARIO
       cli_ranks.py LSM MPIEXEC WORKDIR killed NP SCENARIO
       cli_ranks.py LSM MPIEXEC WORKDIR stopped NP SCENARIO
       cli_ranks.py LSM MPIEXEC WORKDIR split-one-rank NP SCENARIO
       cli_ranks.py LSM MPIEXEC WORKDIR held NP SCENARIO
calibrate: `mpirun -np NP lsm calibrate` prints exactly what the serial command prints (every
  probe's moduli, the parameters found), its probes run distributed, and no scratch folder is left.
plot: `mpirun -np NP lsm plot` of a run folder exits 0 and draws the figures the serial one draws
  (rank 0 draws, the others do nothing).
killed: a rank of `mpirun -np NP lsm run` killed by SIGKILL mid-run leaves no scratch folder (they
  live in the launcher's job session directory, which mpirun removes), and a serial calibration
  killed mid-run has its scratch folder removed by the next lsm that makes one.
stopped: SIGTERM to rank 1 alone stops every rank at the same step with a checkpoint; resumed, the
  run ends with an uninterrupted serial run's energy.csv and contacts.csv.
split-one-rank: LSM_MPI_SPLIT=always on rank 0 alone; the ranks agree to split a one-block model
  (no rank waits for the others for ever) and write the serial energy.csv.
held: a folder another process holds is refused by run --overwrite, resume and dem-compare on
  every rank in one line (none waits for rank 0 for ever); released, the resume goes on; a run
  into it without --overwrite is refused on every rank, not aborted, also as dem-compare's second run.
Every command runs with TMPDIR set to WORKDIR/tmp, so that what is left there is this test's.
"""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path


def scratch_folders(tmp):
    return sorted(p for p in tmp.rglob("lsm-scratch-*") if p.is_dir())


def run(cmd, env, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, **kw)
    if r.returncode != 0:
        sys.exit(f"FAILED ({r.returncode}): {' '.join(map(str, cmd))}\n{r.stdout}\n{r.stderr}")
    return r


def wait_for(what, test, seconds=60):
    end = time.time() + seconds
    while time.time() < end:
        found = test()
        if found:
            return found
        time.sleep(0.05)
    sys.exit(f"timed out waiting for {what}")


def main():
    lsm, mpiexec, work, mode, np, scenario = sys.argv[1:7]
    extra = sys.argv[7:]
    work = Path(work)
    shutil.rmtree(work, ignore_errors=True)
    tmp = work / "tmp"
    tmp.mkdir(parents=True)
    env = dict(os.environ, TMPDIR=str(tmp))
    mpirun = [mpiexec, "--oversubscribe", "-np", np]
    if mode == "calibrate":
        serial = run([lsm, "calibrate", scenario] + extra, env)
        ranks = run(mpirun + [lsm, "calibrate", scenario] + extra, env)
        assert serial.stdout == ranks.stdout, f"serial:\n{serial.stdout}\n{np} ranks:\n{ranks.stdout}"
        split = [l for l in ranks.stderr.splitlines() if l.startswith("lsm: mpi: ")]
        assert split, "the probes must run distributed (rank 0's split line)\n" + ranks.stderr
        left = scratch_folders(tmp)
        assert not left, f"scratch folders left: {left}"
        probes = sum(1 for l in serial.stdout.splitlines() if l.startswith("lsm: calibrate: ") and ": E " in l)
        print(f"[ figures ] lsm calibrate on {np} ranks: {len(serial.stdout.splitlines())} lines "
              f"({probes} probe runs) identical to the serial command's; no scratch folder left")
    elif mode == "plot":
        run([lsm, "run", scenario, "-o", work / "run", "--threads", "1"], env)
        run([lsm, "plot", work / "run"], env)
        serial = sorted(p.name for p in (work / "run" / "figures").iterdir())
        shutil.rmtree(work / "run" / "figures")
        r = run(mpirun + [lsm, "plot", work / "run"], env)
        ranks = sorted(p.name for p in (work / "run" / "figures").iterdir())
        assert serial and ranks == serial, (serial, ranks)
        print(f"[ figures ] lsm plot on {np} ranks: exit 0, the serial command's {len(serial)} figures")
    elif mode == "killed":
        # A run long enough to be killed in: rank 1 writes its copy of the run folder into a scratch folder.
        p = subprocess.Popen([str(c) for c in mpirun + [lsm, "run", scenario, "-o", work / "run", "--threads", "1",
                                                        "--set", "time.steps=100000000"]],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        try:
            found = wait_for("rank 1's scratch folder", lambda: [d for d in scratch_folders(tmp) if "-rank1-" in d.name])
            where = found[0]
            wait_for("rank 1's energy.csv", lambda: (where / "energy.csv").is_file())
            pid = int(where.name.split("-")[2])
            os.kill(pid, signal.SIGKILL)
            p.wait(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        assert p.returncode != 0, "a run with a killed rank must fail"
        left = scratch_folders(tmp)
        assert not left, f"scratch folders left after rank 1 was killed: {left}"
        print(f"[ figures ] rank 1 (pid {pid}) killed: mpirun exit {p.returncode}; its scratch folder "
              f"{where.relative_to(tmp)} removed with the job's session directory")
        # Alone: a calibration killed mid-run leaves its folder; the next lsm making one removes it.
        cal = [lsm, "calibrate", extra[0], "--target-E", "0.8", "--target-nu", "0.2"] + extra[1:]
        q = subprocess.Popen([str(c) for c in cal], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        try:
            stale = wait_for("the calibration's scratch folder", lambda: scratch_folders(tmp))[0]
        finally:
            q.kill()
            q.wait()
        assert stale.is_dir(), "a process killed by SIGKILL cannot remove its folder"
        run(cal, env)
        left = scratch_folders(tmp)
        assert not left, f"scratch folders left after the next calibration: {left}"
        print(f"[ figures ] serial calibration killed: {stale.name} removed by the next one")
    elif mode == "stopped":
        # SIGTERM to rank 1 alone mid-run: every rank stops at the same step with a checkpoint (they
        # agree on a stop every 16 steps; one rank stopping alone would leave the other waiting in
        # a collective), and the resumed run ends with the files of an uninterrupted serial one.
        steps = 20000
        sets = ["--set", f"time.steps={steps}", "--set", "output.checkpoint_interval=4000", "--threads", "1"]
        run([lsm, "run", scenario, "-o", work / "serial"] + sets, env)
        p = subprocess.Popen([str(c) for c in mpirun + [lsm, "run", scenario, "-o", work / "run"] + sets],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        try:
            found = wait_for("rank 1's scratch folder", lambda: [d for d in scratch_folders(tmp) if "-rank1-" in d.name],
                             seconds=150)
            energy = work / "run" / "energy.csv"
            wait_for("rows of energy.csv", lambda: energy.is_file() and energy.stat().st_size > 20000, seconds=150)
            pid = int(found[0].name.split("-")[2])
            os.kill(pid, signal.SIGTERM)
            _, err = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            p.kill()
            sys.exit("the ranks did not stop within 120 s of rank 1's SIGTERM (one waits for the other)")
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        stopped = [l for l in err.splitlines() if l.startswith("lsm: stopped at step ")]
        assert p.returncode != 0 and len(stopped) == 1, f"exit {p.returncode}\n{err}"
        at = int(stopped[0].split()[4])
        assert at < steps and at % 16 in (0, 1), stopped[0]
        left = scratch_folders(tmp)
        assert not left, f"scratch folders left after the stop: {left}"
        run(mpirun + [lsm, "resume", work / "run", "--threads", "1"], env)
        for f in ("energy.csv", "contacts.csv"):
            a, b = (work / "serial" / f).read_bytes(), (work / "run" / f).read_bytes()
            assert a == b, f"{f} differs from the uninterrupted serial run's"
        print(f"[ figures ] SIGTERM to rank 1 of {np}: both stopped at step {at} of {steps} with a "
              f"checkpoint (mpirun exit {p.returncode}); resumed on {np} ranks, energy.csv and "
              f"contacts.csv identical to the uninterrupted serial run's")
    elif mode == "split-one-rank":
        # LSM_MPI_SPLIT=always seen by rank 0 alone (mpirun need not hand the environment to every
        # node): the ranks agree, all split the one-block model, none waits for the others for ever.
        env.pop("LSM_MPI_SPLIT", None)
        sets = ["--threads", "1"]
        run([lsm, "run", scenario, "-o", work / "serial"] + sets, env)
        wrapped = ["/bin/sh", "-c", 'if [ "$OMPI_COMM_WORLD_RANK" = 0 ]; then export LSM_MPI_SPLIT=always; fi; exec "$@"',
                   "sh", lsm, "run", scenario, "-o", work / "run"] + sets
        try:
            r = run(mpirun + wrapped, env, timeout=120)
        except subprocess.TimeoutExpired:
            sys.exit("the ranks did not finish within 120 s: they disagreed on splitting the model")
        assert "passes," in r.stderr and "every rank ran the whole step" not in r.stderr, r.stderr
        a, b = (work / "serial" / "energy.csv").read_bytes(), (work / "run" / "energy.csv").read_bytes()
        assert a == b, "energy.csv differs from the serial run's"
        print(f"[ figures ] LSM_MPI_SPLIT=always on rank 0 of {np} alone: every rank split the model; "
              "energy.csv identical to the serial run's")
    elif mode == "held":
        # A folder another run holds (flock, as a running lsm does): a run into it with --overwrite,
        # a resume of it and a dem-compare into it stop every rank in one line (rank 1 waited in
        # a collective for ever while rank 0 had refused).
        import fcntl
        run([lsm, "run", scenario, "-o", work / "held", "--set", "output.checkpoint_interval=100"], env)
        fd = os.open(work / "held", os.O_RDONLY | os.O_DIRECTORY)
        fcntl.flock(fd, fcntl.LOCK_EX)
        dem = Path(scenario).parent.parent.parent / "examples" / "dem-compare.toml"
        for args in (["run", scenario, "-o", work / "held", "--overwrite"], ["resume", work / "held"],
                     ["run", dem, "-o", work / "held", "--overwrite"]):
            try:
                r = subprocess.run([str(c) for c in mpirun + [lsm] + args], capture_output=True, text=True, env=env,
                                   timeout=60)
            except subprocess.TimeoutExpired:
                sys.exit(f"lsm {args[0]} into a held folder: the ranks did not stop within 60 s")
            assert r.returncode == 2, (r.returncode, r.stderr)
            assert "is in use by another lsm run or resume" in r.stderr, r.stderr
        os.close(fd)
        run(mpirun + [lsm, "resume", work / "held", "--steps", "10"], env, timeout=120)
        # A folder with a run in it, without --overwrite: refused on every rank in one line, as a
        # serial run refuses it (rank 0 alone refused, after the run was distributed: MPI_Abort).
        r = subprocess.run([str(c) for c in mpirun + [lsm, "run", scenario, "-o", work / "held"]], capture_output=True,
                           text=True, env=env, timeout=60)
        assert r.returncode == 2, (r.returncode, r.stderr)
        # (every rank ends by itself, which mpirun reports as processes that "exited with non-zero
        # status"; after an abort it prints the abort's banner instead, or fails to under this TMPDIR)
        ended = "exited with non-zero status" in r.stderr and "MPI_ABORT" not in r.stderr
        assert "is not empty (use --overwrite" in r.stderr and ended, r.stderr
        # The same refusal of a later run of the invocation (dem-compare's second, after its first
        # was distributed) also ends every rank normally (it aborted the job).
        (work / "dc" / "lsm" / "fracture").mkdir(parents=True)
        (work / "dc" / "lsm" / "fracture" / "mine.txt").write_text("a user's file\n")
        r = subprocess.run([str(c) for c in mpirun + [lsm, "run", dem, "-o", work / "dc", "--set",
                                                       "packing.region=[0.0,0.0,16.0,20.0]"]],
                           capture_output=True, text=True, env=env, timeout=300)
        assert r.returncode == 2, (r.returncode, r.stderr)
        ended = "exited with non-zero status" in r.stderr and "MPI_ABORT" not in r.stderr
        assert "lsm/fracture' is not empty" in r.stderr and ended, r.stderr
        print(f"[ figures ] a held folder on {np} ranks: run --overwrite, resume and dem-compare refused, every rank "
              "stopped; released, the resume goes on; a folder with a run in it refused without an abort")
    else:
        sys.exit(f"unknown mode {mode}")


if __name__ == "__main__":
    main()
